//! `exact`: the reference integral of one segment (SPEC §1), by adaptive quadrature in f64.
//!
//! The segment is split at every `t` where `S(t)` crosses a knot of either function; on each
//! piece `ρ` and `κ` are linear in `t` (taken from the piece's own side of any step), so the
//! optical depth `τ(t)` is an exact quadratic and only the colour integral
//! `∫ exp(−τ) κ ρ dt` needs quadrature. Each piece is cut further into sub-pieces of optical
//! depth ≤ [`SUBPIECE_DEPTH`] (up to a local depth of [`TAIL_DEPTH`], beyond which the rest
//! is one sub-piece whose weight is below e^−60), so that the integrand on every sub-piece is
//! smooth and the quadrature cannot step over a narrow peak. Every sub-piece is integrated by
//! adaptive Gauss–Kronrod (7/15 points) to a relative tolerance of [`EXACT_REL_TOL`].
//!
//! **Architecture invariant:** this is the ground truth; it is never optimised at the cost
//! of accuracy. Use [`crate::analytic`] where speed matters.

use crate::segment::{Rgba, SegmentMethod};
use crate::tf::TransferFunction;

/// Relative tolerance of each adaptive Gauss–Kronrod sub-integral (per channel, against the
/// sub-integral's magnitude, with an absolute floor of 1e-300). Chosen two decades above f64
/// rounding so the bisection terminates; the golden values in `shared/golden/` agree to
/// ~1e-15 (see the `segment_exact` tests).
pub const EXACT_REL_TOL: f64 = 1e-14;

/// Largest optical depth of one quadrature sub-piece.
pub const SUBPIECE_DEPTH: f64 = 1.0;

/// Local optical depth after which the remainder of a piece is one sub-piece: its colour
/// contribution is at most `max κ · e^−60 ≈ 1e-26` of the transmittance at its start.
pub const TAIL_DEPTH: f64 = 60.0;

/// Deepest bisection of one sub-piece before the estimate is accepted as is.
const MAX_DEPTH: u32 = 30;

/// The reference integrator for one transfer function.
#[derive(Clone, Debug)]
pub struct Exact {
    tf: TransferFunction,
}

impl Exact {
    /// The reference for `tf`.
    pub fn new(tf: &TransferFunction) -> Self {
        Exact { tf: tf.clone() }
    }

    /// The transfer function.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }
}

impl SegmentMethod for Exact {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        integrate(&self.tf, sf, sb, l)
    }

    /// A plain loop: this code calls libm's `exp`, which must not run inside the AVX2 batch
    /// of [`crate::simd`] (measured 13× slower there, from AVX–SSE transitions).
    fn integrate_batch(&self, segs: &[crate::segment::Segment], out: &mut [[f32; 4]]) {
        assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
        for (s, o) in segs.iter().zip(out.iter_mut()) {
            *o = integrate(&self.tf, s.sf as f64, s.sb as f64, s.l as f64).to_f32();
        }
    }
}

/// The scalar positions along the segment where a piece ends, in ray order, starting with
/// `sf` and ending with `sb`; interior entries are the TF knots strictly between them.
/// Shared with [`crate::analytic`] so that both split a segment identically.
pub fn split_points(tf: &TransferFunction, sf: f64, sb: f64, out: &mut Vec<f64>) {
    out.clear();
    out.push(sf);
    let (lo, hi) = if sf <= sb { (sf, sb) } else { (sb, sf) };
    let k = tf.knots();
    let start = k.partition_point(|&x| x <= lo);
    let end = k.partition_point(|&x| x < hi);
    if start < end {
        if sf <= sb {
            out.extend_from_slice(&k[start..end]);
        } else {
            out.extend(k[start..end].iter().rev());
        }
    }
    out.push(sb);
}

/// `exact` for one segment (see the module documentation).
pub fn integrate(tf: &TransferFunction, sf: f64, sb: f64, l: f64) -> Rgba {
    if l.is_nan() || l <= 0.0 || !sf.is_finite() || !sb.is_finite() {
        return Rgba::ZERO;
    }
    let mut pts = Vec::with_capacity(8);
    split_points(tf, sf, sb, &mut pts);
    let ds = sb - sf;
    let mut tau = 0.0_f64; // optical depth so far
    let mut c = [0.0_f64; 3];
    for w in pts.windows(2) {
        let (s0, s1) = (w[0], w[1]);
        // Length of this piece along the ray.
        let dt = if ds == 0.0 { l } else { l * ((s1 - s0) / ds) };
        if dt.is_nan() || dt <= 0.0 {
            continue;
        }
        let p = tf.piece(s0, s1);
        let piece_c = integrate_piece(dt, p.rho, p.kappa);
        let trans = (-tau).exp();
        for (acc, v) in c.iter_mut().zip(piece_c) {
            *acc += trans * v;
        }
        tau += dt * 0.5 * (p.rho[0] + p.rho[1]);
    }
    Rgba::new(c[0], c[1], c[2], -(-tau).exp_m1())
}

/// `∫₀^dt exp(−τ(u)) κ(u) ρ(u) du` for linear `ρ`, `κ` on one piece, with `τ(0) = 0`.
fn integrate_piece(dt: f64, rho: [f64; 2], kappa: [[f64; 3]; 2]) -> [f64; 3] {
    // In x = u/dt ∈ [0, 1]: τ(x) = a x² + b x with b = dt ρ0, a = dt (ρ1 − ρ0)/2.
    let b = dt * rho[0];
    let a = dt * 0.5 * (rho[1] - rho[0]);
    let depth = a + b;
    let f = Integrand { a, b, rho, kappa };
    let mut out = [0.0; 3];
    // Sub-piece boundaries at local depths 1, 2, … up to TAIL_DEPTH.
    let mut x0 = 0.0;
    let mut j = SUBPIECE_DEPTH;
    loop {
        let x1 = if j < depth && j <= TAIL_DEPTH {
            depth_position(a, b, j).clamp(x0, 1.0)
        } else {
            1.0
        };
        if x1 > x0 {
            let tau0 = a * x0 * x0 + b * x0;
            let (k, g) = gk15(&f, x0, x1, x0);
            // Absolute floor per channel: 1e-17 of what this sub-piece and the piece so far
            // contribute (in this sub-piece's scale, i.e. divided by its start
            // transmittance), so that a deep tail or a channel that is tiny here (κ ≈ 0) does
            // not demand relative accuracy below rounding of the whole.
            let t0 = (-tau0).exp();
            let floor: [f64; 3] =
                std::array::from_fn(|ch| 1e-17 * (k[ch].abs() + out[ch] / t0.max(1e-300)) + 1e-300);
            let r = adaptive(&f, x0, x1, x0, (k, g), floor, 0);
            for (acc, v) in out.iter_mut().zip(r.val) {
                *acc += t0 * v;
            }
        }
        if x1 >= 1.0 {
            break;
        }
        x0 = x1;
        j += SUBPIECE_DEPTH;
    }
    [out[0] * dt, out[1] * dt, out[2] * dt]
}

/// The x ∈ [0, 1] where `a x² + b x = j` (τ is increasing in x because ρ ≥ 0).
fn depth_position(a: f64, b: f64, j: f64) -> f64 {
    let disc = (b * b + 4.0 * a * j).max(0.0);
    // Stable root: 2j / (b + √disc) (b ≥ 0, and b + √disc > 0 whenever j > 0 is reachable).
    let den = b + disc.sqrt();
    if den > 0.0 { 2.0 * j / den } else { 1.0 }
}

struct Integrand {
    a: f64,
    b: f64,
    rho: [f64; 2],
    kappa: [[f64; 3]; 2],
}

impl Integrand {
    /// exp(−(τ(x) − τ(x0))) κ(x) ρ(x), with the exponent formed as
    /// `(x − x0)·(a(x + x0) + b)`: no cancellation of large optical depths, whose rounding
    /// (1e-12 relative at τ ~ 1e4) would otherwise keep the quadrature from converging.
    #[inline]
    fn eval(&self, x: f64, x0: f64) -> [f64; 3] {
        let e = (-((x - x0) * (self.a * (x + x0) + self.b))).exp();
        let r = self.rho[0] + (self.rho[1] - self.rho[0]) * x;
        let w = e * r;
        let k = &self.kappa;
        [
            w * (k[0][0] + (k[1][0] - k[0][0]) * x),
            w * (k[0][1] + (k[1][1] - k[0][1]) * x),
            w * (k[0][2] + (k[1][2] - k[0][2]) * x),
        ]
    }
}

struct GkResult {
    val: [f64; 3],
}

/// Recursive adaptive Gauss–Kronrod 7/15 on [x0, x1] (`origin`: where the exponent is
/// zero; `est`: this interval's Kronrod and Gauss estimates; `floor`: absolute tolerance per
/// channel, halved with each bisection).
fn adaptive(
    f: &Integrand,
    x0: f64,
    x1: f64,
    origin: f64,
    est: ([f64; 3], [f64; 3]),
    floor: [f64; 3],
    depth: u32,
) -> GkResult {
    let (k, g) = est;
    let mut ok = true;
    for ch in 0..3 {
        let err = (k[ch] - g[ch]).abs();
        if err > EXACT_REL_TOL * k[ch].abs() + floor[ch] {
            ok = false;
        }
    }
    if ok || depth >= MAX_DEPTH {
        return GkResult { val: k };
    }
    let m = 0.5 * (x0 + x1);
    let half = floor.map(|v| 0.5 * v);
    let l = adaptive(f, x0, m, origin, gk15(f, x0, m, origin), half, depth + 1);
    let r = adaptive(f, m, x1, origin, gk15(f, m, x1, origin), half, depth + 1);
    GkResult {
        val: [
            l.val[0] + r.val[0],
            l.val[1] + r.val[1],
            l.val[2] + r.val[2],
        ],
    }
}

/// Kronrod-15 nodes (positive half, descending from 1) and weights; Gauss-7 weights on the
/// odd-indexed nodes (QUADPACK's `qk15`).
#[allow(clippy::excessive_precision)] // QUADPACK's published digits
const XGK: [f64; 8] = [
    0.991_455_371_120_812_639_206_854_697_526_329,
    0.949_107_912_342_758_524_526_189_684_047_851,
    0.864_864_423_359_769_072_789_712_788_640_926,
    0.741_531_185_599_394_439_863_864_773_280_788,
    0.586_087_235_467_691_130_294_144_845_693_013,
    0.405_845_151_377_397_166_906_606_412_076_961,
    0.207_784_955_007_898_467_600_689_403_773_245,
    0.0,
];
#[allow(clippy::excessive_precision)]
const WGK: [f64; 8] = [
    0.022_935_322_010_529_224_963_732_008_058_970,
    0.063_092_092_629_978_553_290_700_663_189_204,
    0.104_790_010_322_250_183_839_876_322_541_518,
    0.140_653_259_715_525_918_745_189_590_510_238,
    0.169_004_726_639_267_902_826_583_426_598_550,
    0.190_350_578_064_785_409_913_256_402_421_014,
    0.204_432_940_075_298_892_414_161_999_234_649,
    0.209_482_141_084_727_828_012_999_174_891_714,
];
#[allow(clippy::excessive_precision)]
const WG: [f64; 4] = [
    0.129_484_966_168_869_693_270_611_432_679_082,
    0.279_705_391_489_276_667_901_467_771_423_780,
    0.381_830_050_505_118_944_950_369_775_488_975,
    0.417_959_183_673_469_387_755_102_040_816_327,
];

fn gk15(f: &Integrand, x0: f64, x1: f64, origin: f64) -> ([f64; 3], [f64; 3]) {
    let c = 0.5 * (x0 + x1);
    let h = 0.5 * (x1 - x0);
    let fc = f.eval(c, origin);
    let mut k = [0.0; 3];
    let mut g = [0.0; 3];
    for ch in 0..3 {
        k[ch] = WGK[7] * fc[ch];
        g[ch] = WG[3] * fc[ch];
    }
    for i in 0..7 {
        let d = h * XGK[i];
        let fa = f.eval(c - d, origin);
        let fb = f.eval(c + d, origin);
        for ch in 0..3 {
            let s = fa[ch] + fb[ch];
            k[ch] += WGK[i] * s;
            if i % 2 == 1 {
                g[ch] += WG[i / 2] * s;
            }
        }
    }
    for ch in 0..3 {
        k[ch] *= h;
        g[ch] *= h;
    }
    (k, g)
}
