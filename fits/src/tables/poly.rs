//! `poly0`…`poly4`: opacity from the 2D `ρ̄` table and `1 − exp`, colour as a polynomial in
//! `l` with 2D coefficient tables (Guthe et al. 2002). PLACEHOLDER for the tables helper.

use super::{TableError, TableSpec};
use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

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
