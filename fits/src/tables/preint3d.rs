//! `preint3d`: the RGBA 3D pre-integration table over `(Sf, Sb, l)` with trilinear lookup
//! (Röttger, Kraus & Ertl 2000; log thickness axis: Kraus, Qiao & Ebert 2004).
//! PLACEHOLDER for the tables helper.

use super::{TableError, TableSpec};
use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

/// `preint3d`.
#[derive(Clone, Debug)]
pub struct Preint3dMethod {
    tf: TransferFunction,
}

impl Preint3dMethod {
    /// Builds the 3D table.
    pub fn build(tf: &TransferFunction, spec: &TableSpec) -> Result<Self, TableError> {
        let _ = spec;
        Ok(Preint3dMethod { tf: tf.clone() })
    }
    /// Bytes of table memory.
    pub fn memory_bytes(&self) -> usize {
        0
    }
}

impl SegmentMethod for Preint3dMethod {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        crate::exact::integrate(&self.tf, sf, sb, l)
    }
}
