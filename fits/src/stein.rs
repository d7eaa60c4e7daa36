//! `stein`: Stein, Becker & Max 1994 — the average of the end extinctions and colours:
//! `α = 1 − exp(−l·(ρ(Sf)+ρ(Sb))/2)`, `C = α·(κ(Sf)+κ(Sb))/2` (SPEC §2).
//!
//! The TF is sampled once into a 1D table of [`STEIN_SAMPLES`] texels (RGB + ρ, the layout of
//! a 1D RGBA texture) so the per-segment cost is two linear lookups and one `exp`.

use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

/// Texels of Stein's 1D lookup table (a power of two, so a masked index needs no bounds
/// check and the batch loop vectorises with gathers). With linear interpolation the table is
/// exact for a TF whose knots fall on texels and otherwise errs only within one texel
/// (1/4095 of the domain) of a knot.
pub const STEIN_SAMPLES: usize = 4096;

/// Values and slopes per texel of one channel: `v[i] + f·d[i]` for `x = i + f`.
type Lut = Box<[f32; STEIN_SAMPLES]>;

/// Stein's average-extinction method, tabulated.
#[derive(Clone, Debug)]
pub struct Stein {
    /// Values of r, g, b, ρ at the texels.
    v: [Lut; 4],
    /// Differences to the next texel (0 at the last).
    d: [Lut; 4],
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
        let sample = |i: usize| {
            let s = lo + span * i as f64 / (n - 1) as f64;
            let c = tf.color_at(s);
            [
                c[0] as f32,
                c[1] as f32,
                c[2] as f32,
                tf.extinction_at(s) as f32,
            ]
        };
        let texels: Vec<[f32; 4]> = (0..n).map(sample).collect();
        let lut = |f: &dyn Fn(usize) -> f32| -> Lut {
            let v: Vec<f32> = (0..n).map(f).collect();
            v.into_boxed_slice()
                .try_into()
                .expect("STEIN_SAMPLES entries")
        };
        let v = std::array::from_fn(|ch| lut(&|i| texels[i][ch]));
        let d = std::array::from_fn(|ch| {
            lut(&|i| {
                if i + 1 < n {
                    texels[i + 1][ch] - texels[i][ch]
                } else {
                    0.0
                }
            })
        });
        Stein {
            v,
            d,
            tf: tf.clone(),
            s0: lo as f32,
            inv_ds: ((n - 1) as f64 / span) as f32,
        }
    }

    #[inline(always)]
    fn fetch(&self, s: f32) -> [f32; 4] {
        let x = ((s - self.s0) * self.inv_ds)
            .max(0.0)
            .min((STEIN_SAMPLES - 1) as f32);
        let i = (x as u32 as usize) & (STEIN_SAMPLES - 1);
        let f = x - i as f32;
        std::array::from_fn(|ch| self.v[ch][i] + f * self.d[ch][i])
    }

    /// Bytes of table memory.
    pub fn memory_bytes(&self) -> usize {
        STEIN_SAMPLES * 8 * 4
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
        let a = crate::fastmath::one_minus_exp_neg(l * 0.5 * (f[3] + b[3]));
        let h = 0.5 * a;
        [h * (f[0] + b[0]), h * (f[1] + b[1]), h * (f[2] + b[2]), a]
    }
}
