//! Segments whose scalars leave the table's domain (issue 9, defect 1).
//!
//! Tables span the TF's knot range `[lo, hi]`; outside it the TF is constant (its end
//! values). A lookup that clamps `Sf` and `Sb` to the domain integrates a segment from 0
//! to 4 under a TF on `[0, 1]` as if it went from 0 to 1 over the whole length: the wrong
//! answer. Instead the segment is cut where its (linear) scalar crosses `lo` and `hi`;
//! the parts outside have constant `ρ` and `κ` and are integrated in closed form,
//! `α = 1 − exp(−ρ·l)`, `C = κ·α` (at f32, [`one_minus_exp_f32`]); the part inside is looked
//! up with its own length; the parts are composed front to back (SPEC §1).
//!
//! Only segments with an end outside the domain take this path (a `#[cold]` per-segment
//! function); the batch kernels flag them in their coordinate stage and redo the flagged
//! ones after the block, so the in-range path only gains a few vector compares. NaN
//! scalars are not "outside" (every comparison with NaN is false): they keep the table's
//! own NaN handling.

use super::rhobar::one_minus_exp_f32;
use crate::tf::TransferFunction;

/// The domain of a table and the TF's constant values beyond each end.
#[derive(Clone, Copy, Debug)]
pub struct Outside {
    lo: f32,
    hi: f32,
    /// `[r, g, b, ρ]` below `lo`.
    below: [f32; 4],
    /// `[r, g, b, ρ]` above `hi`.
    above: [f32; 4],
}

impl Outside {
    /// The domain `[lo, hi]` (the TF's, as the table spans it) and `tf`'s values beyond.
    pub fn new(tf: &TransferFunction, lo: f64, hi: f64) -> Self {
        let end = |c: [f64; 3], r: f64| [c[0] as f32, c[1] as f32, c[2] as f32, r as f32];
        let (cp, ep) = (tf.color_points(), tf.extinction_points());
        let (c0, cn) = (cp[0].1, cp[cp.len() - 1].1);
        let (e0, en) = (ep[0].1, ep[ep.len() - 1].1);
        Outside {
            lo: lo as f32,
            hi: hi as f32,
            below: end(c0, e0),
            above: end(cn, en),
        }
    }

    /// The domain `(lo, hi)` (f32, as the lookups compare with it).
    pub fn domain(&self) -> (f32, f32) {
        (self.lo, self.hi)
    }

    /// The TF's constant `[r, g, b, ρ]` below and above the domain (for a GPU twin).
    pub fn ends(&self) -> ([f32; 4], [f32; 4]) {
        (self.below, self.above)
    }

    /// True when `s` lies outside the domain (false for NaN).
    #[inline(always)]
    pub fn is_outside(&self, s: f32) -> bool {
        (s < self.lo) | (s > self.hi)
    }

    /// True when either end lies outside the domain.
    #[inline(always)]
    pub fn either_outside(&self, sf: f32, sb: f32) -> bool {
        self.is_outside(sf) | self.is_outside(sb)
    }

    /// True when any segment of `segs` has an end outside the domain: a branch-free OR
    /// reduction (vectorised), for the batch kernels' per-block test.
    #[inline(always)]
    pub fn any_outside(&self, segs: &[crate::segment::Segment]) -> bool {
        let mut any = 0u32;
        for s in segs {
            any |= u32::from(self.is_outside(s.sf)) | u32::from(self.is_outside(s.sb));
        }
        any != 0
    }

    /// The segment cut at the domain's ends: the constant parts in closed form, the part
    /// inside by `inside(sf, sb, l)` (called only with both ends in the domain and
    /// `l > 0`), composed front to back.
    #[cold]
    #[inline(never)]
    pub fn integrate(
        &self,
        sf: f32,
        sb: f32,
        l: f32,
        inside: impl Fn(f32, f32, f32) -> [f32; 4],
    ) -> [f32; 4] {
        if l.is_nan() || l <= 0.0 {
            return [0.0; 4]; // empty or NaN length, as the table paths treat it
        }
        let value = |s: f32| if s < self.lo { self.below } else { self.above };
        let cf = sf.clamp(self.lo, self.hi);
        let cb = sb.clamp(self.lo, self.hi);
        // Fractions of the length in f64 (the f32 difference of scalars near ±f32::MAX
        // overflows).
        let (f, b) = (sf as f64, sb as f64);
        let ds = (b - f).abs();
        let same_side = (sf < self.lo && sb < self.lo) || (sf > self.hi && sb > self.hi);
        let (lf, lm, lb) = if ds == 0.0 || same_side {
            (l as f64, 0.0, 0.0) // wholly on one side outside: one constant part
        } else {
            let part = |x: f32, y: f32| l as f64 * ((y as f64 - x as f64).abs() / ds);
            (part(sf, cf), part(cf, cb), part(cb, sb))
        };
        compose3([value(sf), value(sb)], [lf, lm, lb], || {
            inside(cf, cb, lm as f32)
        })
    }
}

/// Scalars of magnitude up to this go to the f32 lookups as they are; the f64 entry
/// ([`Outside::integrate_f64`]) cuts the parts of a segment beyond it, where the TF is
/// constant, in f64 first. A quarter of `f32::MAX`, so that no f32 difference of two such
/// scalars overflows.
pub const F32_SAFE: f64 = f32::MAX as f64 / 4.0;

impl Outside {
    /// The f64 entry of a table method (`SegmentMethod::integrate`): `lookup` on the f32
    /// segment where both scalars are within ±[`F32_SAFE`]; otherwise the parts beyond it
    /// (constant: the TF's end values) in closed form and the rest by `lookup`, composed
    /// front to back. (Found trying `integrate` on `1e200,-1e200,1`: the scalars became
    /// ±inf in f32, the cut's fractions inf/inf, and every table method returned
    /// transparent black against `analytic`'s α 0.878.)
    pub fn integrate_f64(
        &self,
        sf: f64,
        sb: f64,
        l: f64,
        lookup: impl Fn(f32, f32, f32) -> [f32; 4],
    ) -> [f32; 4] {
        if !(sf.abs() > F32_SAFE || sb.abs() > F32_SAFE) || l.is_nan() || l <= 0.0 {
            return lookup(sf as f32, sb as f32, l as f32);
        }
        let clip = |s: f64| s.clamp(-F32_SAFE, F32_SAFE);
        let (cf, cb) = (clip(sf), clip(sb));
        let ds = (sb - sf).abs();
        // Fractions of the length: beyond the bound in front, inside it, beyond it behind
        // (one part when the segment lies wholly beyond on one side, or has no extent).
        let same_side = (sf > F32_SAFE && sb > F32_SAFE) || (sf < -F32_SAFE && sb < -F32_SAFE);
        let (lf, lm, lb) = if ds == 0.0 || same_side {
            (l, 0.0, 0.0)
        } else {
            // |sb − sf| may overflow f64 (1e308 to −1e308): scale both by ½ first.
            let half = (sb * 0.5 - sf * 0.5).abs();
            let part = |x: f64, y: f64| l * ((y * 0.5 - x * 0.5).abs() / half);
            (part(sf, cf), part(cf, cb), part(cb, sb))
        };
        let value = |s: f64| if s < 0.0 { self.below } else { self.above };
        compose3([value(sf), value(sb)], [lf, lm, lb], || {
            lookup(cf as f32, cb as f32, lm as f32)
        })
    }
}

/// The thinnest `l_max` the tables take: 4096 (the most slices) times the smallest normal
/// f32, so that every slice's thickness `l_max / n` is a normal f32.
pub const F32_THINNEST: f64 = f32::MIN_POSITIVE as f64 * 4096.0;

/// Refuses an `l_max` beyond the f32 thicknesses the tables store and the lookups compute
/// with ([`F32_SAFE`]): at `l_max = 1e308` the slices' thicknesses became infinite and
/// `poly2` and `preint3d` returned black (found trying `integrate` on a row with
/// `l = 1e308`, to which it extends `l_max`).
///
/// And one below [`F32_THINNEST`]: at `l_max = 1e-300` the f32 thickness was 0, `preint3d`
/// returned α = 0 for every segment and `poly2` a colour of red alone (found trying
/// `integrate --l-max 1e-300` as a user would).
pub fn check_l_max(l_max: f64) -> Result<(), super::TableError> {
    if l_max < F32_THINNEST {
        return Err(super::TableError::BadOption(format!(
            "l_max {l_max:e} is below the f32 thicknesses the tables hold (at least \
             {F32_THINNEST:.1e}, so that the thinnest of 4096 slices is a normal f32); give a \
             larger l_max, or integrate such segments with analytic or partial"
        )));
    }
    if l_max > F32_SAFE {
        return Err(super::TableError::BadOption(format!(
            "l_max {l_max:e} is beyond the f32 thicknesses the tables hold (at most \
             {F32_SAFE:.1e}); integrate thicker segments with analytic or partial"
        )));
    }
    Ok(())
}

/// Front to back: a constant part of `ends[0]` over `lens[0]`, the middle part by `mid`
/// (called only when `lens[1]` is positive in f32), a constant part of `ends[1]` over
/// `lens[2]`; parts of zero length are skipped.
#[inline]
fn compose3(ends: [[f32; 4]; 2], lens: [f64; 3], mid: impl FnOnce() -> [f32; 4]) -> [f32; 4] {
    let mut acc = [0f32; 4];
    let mut add = |e: [f32; 4]| {
        let t = 1.0 - acc[3];
        for (a, v) in acc.iter_mut().zip(e) {
            *a += t * v;
        }
    };
    if lens[0] > 0.0 {
        add(constant(ends[0], lens[0] as f32));
    }
    if lens[1] > 0.0 && (lens[1] as f32) > 0.0 {
        add(mid());
    }
    if lens[2] > 0.0 {
        add(constant(ends[1], lens[2] as f32));
    }
    acc
}

/// A part of constant `[r, g, b, ρ]` over length `l`: `α = 1 − exp(−ρ·l)`, `C = κ·α`.
#[inline]
fn constant(v: [f32; 4], l: f32) -> [f32; 4] {
    let tau = if v[3] == 0.0 { 0.0 } else { v[3] * l };
    let a = one_minus_exp_f32(tau);
    [v[0] * a, v[1] * a, v[2] * a, a]
}
