//! Pre-integration tables (SPEC §2): the 2D `ρ̄` table with its `1 − exp` lookup, the
//! polynomial colour coefficient tables of `poly0`…`poly4`, the 3D table of `preint3d`,
//! their precision emulation and their builds.
//! PLACEHOLDER being replaced by the tables helper.

mod spec;

pub use spec::{Build, Fit, LAxis, Precision, TableSpec};

use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

/// Entries of the 1D `1 − exp(−x)` table.
pub const EXP_TABLE_SIZE: usize = 4096;

/// Why a table could not be built.
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum TableError {
    /// An option is out of range.
    #[error("invalid table option: {0}")]
    BadOption(String),
}

/// `poly0`…`poly4`.
#[derive(Clone, Debug)]
pub struct PolyMethod {
    tf: TransferFunction,
}

impl PolyMethod {
    /// Builds the tables of `poly<order>`.
    pub fn build(
        tf: &TransferFunction,
        order: usize,
        spec: &TableSpec,
    ) -> Result<Self, TableError> {
        let _ = (order, spec);
        Ok(PolyMethod { tf: tf.clone() })
    }
    /// Bytes of table memory.
    pub fn memory_bytes(&self) -> usize {
        0
    }
}

impl SegmentMethod for PolyMethod {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        crate::exact::integrate(&self.tf, sf, sb, l)
    }
}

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
