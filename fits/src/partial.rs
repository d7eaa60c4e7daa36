//! `partial`: partial pre-integration (Moreland & Angel 2004).
//! PLACEHOLDER being replaced by the analytic helper.

use crate::segment::{Rgba, SegmentMethod};
use crate::tables::{TableError, TableSpec};
use crate::tf::TransferFunction;

/// Partial pre-integration.
#[derive(Clone, Debug)]
pub struct Partial {
    tf: TransferFunction,
}

impl Partial {
    /// For `tf`; the Ψ table's size and precision come from `spec`.
    pub fn new(tf: &TransferFunction, spec: &TableSpec) -> Result<Self, TableError> {
        let _ = spec;
        Ok(Partial { tf: tf.clone() })
    }

    /// Bytes of table memory.
    pub fn memory_bytes(&self) -> usize {
        0
    }
}

impl SegmentMethod for Partial {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        crate::exact::integrate(&self.tf, sf, sb, l)
    }
}
