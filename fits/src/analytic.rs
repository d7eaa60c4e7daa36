//! `analytic`: the closed form for piecewise-linear TFs (Williams, Max & Stein 1998).
//! PLACEHOLDER being replaced by the analytic helper: currently delegates to `exact`.

use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

/// The closed-form integrator.
#[derive(Clone, Debug)]
pub struct Analytic {
    tf: TransferFunction,
}

impl Analytic {
    /// For `tf`.
    pub fn new(tf: &TransferFunction) -> Self {
        Analytic { tf: tf.clone() }
    }
}

impl SegmentMethod for Analytic {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        crate::exact::integrate(&self.tf, sf, sb, l)
    }
}
