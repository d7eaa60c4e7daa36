//! `stein`: Stein, Becker & Max 1994 — the average of the end extinctions and colours:
//! `α = 1 − exp(−l·(ρ(Sf)+ρ(Sb))/2)`, `C = α·(κ(Sf)+κ(Sb))/2` (SPEC §2).
//!
//! The TF is sampled once into a 1D table of [`STEIN_SAMPLES`] texels (RGB + ρ, the layout of
//! a 1D RGBA texture) so the per-segment cost is two linear lookups and one `exp`.

use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

/// Texels of Stein's 1D lookup table. The built-in TFs have ≤ 12 knots, so 4096 samples put
/// the interpolation error of the table below 1e-6 of the knot spacing's curvature (zero for
/// a knot-aligned linear TF).
pub const STEIN_SAMPLES: usize = 4096;

/// Stein's average-extinction method, tabulated.
#[derive(Clone, Debug)]
pub struct Stein {
    /// `[r, g, b, ρ]` per texel over the TF domain.
    lut: Vec<[f32; 4]>,
    tf: TransferFunction,
    s0: f32,
    inv_ds: f32,
}

impl Stein {
    /// Samples `tf` into the 1D table.
    pub fn new(tf: &TransferFunction) -> Self {
        let (lo, hi) = tf.domain();
        let span = if hi > lo { hi - lo } else { 1.0 };
        let n = STEIN_SAMPLES;
        let lut = (0..n)
            .map(|i| {
                let s = lo + span * i as f64 / (n - 1) as f64;
                let c = tf.color_at(s);
                [
                    c[0] as f32,
                    c[1] as f32,
                    c[2] as f32,
                    tf.extinction_at(s) as f32,
                ]
            })
            .collect();
        Stein {
            lut,
            tf: tf.clone(),
            s0: lo as f32,
            inv_ds: ((n - 1) as f64 / span) as f32,
        }
    }

    #[inline(always)]
    fn fetch(&self, s: f32) -> [f32; 4] {
        let x = ((s - self.s0) * self.inv_ds).clamp(0.0, (self.lut.len() - 1) as f32);
        let i = (x as usize).min(self.lut.len() - 2);
        let f = x - i as f32;
        let a = self.lut[i];
        let b = self.lut[i + 1];
        [
            a[0] + (b[0] - a[0]) * f,
            a[1] + (b[1] - a[1]) * f,
            a[2] + (b[2] - a[2]) * f,
            a[3] + (b[3] - a[3]) * f,
        ]
    }

    /// Bytes of table memory.
    pub fn memory_bytes(&self) -> usize {
        self.lut.len() * 16
    }
}

impl SegmentMethod for Stein {
    /// The definition in f64, straight from the TF (no table): what the f32 table path
    /// approximates.
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        let (cf, cb) = (self.tf.color_at(sf), self.tf.color_at(sb));
        let a = -(-(l * 0.5 * (self.tf.extinction_at(sf) + self.tf.extinction_at(sb)))).exp_m1();
        let h = 0.5 * a;
        Rgba::new(
            h * (cf[0] + cb[0]),
            h * (cf[1] + cb[1]),
            h * (cf[2] + cb[2]),
            a,
        )
    }

    #[inline(always)]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        let f = self.fetch(sf);
        let b = self.fetch(sb);
        let a = -(-(l * 0.5 * (f[3] + b[3]))).exp_m1();
        let h = 0.5 * a;
        [h * (f[0] + b[0]), h * (f[1] + b[1]), h * (f[2] + b[2]), a]
    }
}
