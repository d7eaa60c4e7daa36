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

/// Deepest bisection of one sub-piece before the estimate is accepted as is (and counted
/// in [`Convergence`]).
pub const MAX_DEPTH: u32 = 30;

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

impl Exact {
    /// [`integrate_checked`] with this TF.
    pub fn integrate_checked(&self, sf: f64, sb: f64, l: f64) -> (Rgba, Convergence) {
        integrate_checked(&self.tf, sf, sb, l)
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

/// Whether [`integrate_checked`] met its tolerance everywhere.
///
/// A sub-interval that still misses [`EXACT_REL_TOL`] after [`MAX_DEPTH`] bisections is
/// accepted with its Kronrod estimate and counted here, with the Kronrod–Gauss difference
/// of that estimate (scaled to the segment's colour, so comparable with its channels) as
/// the error bound it carries.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Convergence {
    /// Sub-intervals accepted at the bisection limit without meeting the tolerance.
    pub unconverged: u32,
    /// Largest `|Kronrod − Gauss|` of those, in units of the segment's colour channels
    /// (0 when converged).
    pub max_error_estimate: f64,
}

impl Convergence {
    /// True when every sub-integral met the tolerance.
    pub fn converged(&self) -> bool {
        self.unconverged == 0
    }

    fn note(&mut self, err: f64) {
        self.unconverged += 1;
        self.max_error_estimate = self.max_error_estimate.max(err);
    }
}

/// `exact` for one segment (see the module documentation); [`integrate_checked`] also says
/// whether the quadrature converged.
pub fn integrate(tf: &TransferFunction, sf: f64, sb: f64, l: f64) -> Rgba {
    integrate_checked(tf, sf, sb, l).0
}

/// `exact` for one segment and whether its quadrature met the tolerance everywhere.
///
/// Valid over the whole f64 range: optical depths up to `f64::MAX` (and beyond, `l·ρ`
/// overflowing to ∞: the piece is cut where its local depth reaches [`TAIL_DEPTH`]),
/// lengths down to subnormals, scalars anywhere (outside the knots the TF is constant).
/// Non-finite scalars, NaN and non-positive lengths are empty segments.
pub fn integrate_checked(tf: &TransferFunction, sf: f64, sb: f64, l: f64) -> (Rgba, Convergence) {
    integrate_with(tf, sf, sb, l, MAX_DEPTH)
}

/// [`integrate_checked`] with bisection limit `max_depth`.
fn integrate_with(
    tf: &TransferFunction,
    sf: f64,
    sb: f64,
    l: f64,
    max_depth: u32,
) -> (Rgba, Convergence) {
    let mut conv = Convergence::default();
    if l.is_nan() || l <= 0.0 || !sf.is_finite() || !sb.is_finite() {
        return (Rgba::ZERO, conv);
    }
    let mut pts = Vec::with_capacity(8);
    split_points(tf, sf, sb, &mut pts);
    // Scalars near ±f64::MAX: the difference overflows, the halves' does not (and the
    // fraction of each piece is the same).
    let half = !(sb - sf).is_finite();
    let scale = if half { 0.5 } else { 1.0 };
    let ds = sb * scale - sf * scale;
    let mut tau = 0.0_f64; // optical depth so far
    let mut c = [0.0_f64; 3];
    for w in pts.windows(2) {
        let (s0, s1) = (w[0], w[1]);
        // Length of this piece along the ray.
        let dt = if ds == 0.0 {
            l
        } else {
            l * ((s1 * scale - s0 * scale) / ds)
        };
        if dt.is_nan() || dt <= 0.0 {
            continue;
        }
        let p = tf.piece(s0, s1);
        let trans = (-tau).exp();
        if trans == 0.0 {
            break; // nothing behind an infinite optical depth shows
        }
        let mut pc = Convergence::default();
        let (piece_c, piece_tau) = integrate_piece(dt, p.rho, p.kappa, max_depth, &mut pc);
        for (acc, v) in c.iter_mut().zip(piece_c) {
            *acc += trans * v;
        }
        tau += piece_tau;
        if !pc.converged() {
            conv.unconverged += pc.unconverged;
            conv.max_error_estimate = conv.max_error_estimate.max(trans * pc.max_error_estimate);
        }
    }
    let a = -(-tau).exp_m1();
    // C ≤ α·max κ ≤ α holds exactly; rounding of the two separate computations can break
    // it by an ulp, and clamping moves C only towards the true value.
    // (Not `f64::min`, which would turn a NaN into α.)
    let clamp = |v: f64| if v > a { a } else { v };
    (Rgba::new(clamp(c[0]), clamp(c[1]), clamp(c[2]), a), conv)
}

/// Extinctions outside `[RHO_SCALE_LO, RHO_SCALE_HI]` are scaled by a power of two inside
/// the quadrature (exact, undone at the end): near `f64::MAX` a Kronrod sum of fifteen
/// values overflows, and near subnormals the absolute floor of the tolerance would swamp
/// the integrand. Inside the range nothing is scaled, so results there are unchanged.
const RHO_SCALE_LO: f64 = 1e-100;
/// See [`RHO_SCALE_LO`].
const RHO_SCALE_HI: f64 = 1e100;

/// `2^−e` with `2^e ≈ m` (an exact power of two), for `m > 0` finite.
fn pow2_scale(m: f64) -> f64 {
    // Clamped so that the scale itself is a finite normal number (ρ near the subnormals
    // would otherwise ask for 2^1074).
    2f64.powi((-(m.log2().round() as i32)).clamp(-1022, 1022))
}

/// `∫₀^dt exp(−τ(u)) κ(u) ρ(u) du` for linear `ρ`, `κ` on one piece, with `τ(0) = 0`, and
/// the piece's optical depth `τ(dt)`.
fn integrate_piece(
    dt: f64,
    rho: [f64; 2],
    kappa: [[f64; 3]; 2],
    max_depth: u32,
    conv: &mut Convergence,
) -> ([f64; 3], f64) {
    if rho[0] == 0.0 && rho[1] == 0.0 {
        return ([0.0; 3], 0.0); // (also for dt = ∞)
    }
    // The optical depth (halved before the product, so a subnormal dt does not underflow;
    // the same bits otherwise); where ρ0 + ρ1 overflows, from the halves (∞ only beyond
    // f64::MAX, never NaN: ρ ≥ 0, one of them > 0, dt > 0).
    let mut piece_tau = dt * (0.5 * (rho[0] + rho[1]));
    if !piece_tau.is_finite() {
        let half = |r: f64| if r == 0.0 { 0.0 } else { dt * (0.5 * r) };
        piece_tau = half(rho[0]) + half(rho[1]);
    }
    // In x = u/dt ∈ [0, 1]: τ(x) = a x² + b x with b = dt ρ0, a = dt (ρ1 − ρ0)/2.
    let b = dt * rho[0];
    let a = dt * (0.5 * (rho[1] - rho[0]));
    if !(a.is_finite() && b.is_finite() && (a + b).is_finite()) {
        return (deep_piece(dt, rho, kappa, max_depth, conv), piece_tau);
    }
    let depth = a + b;
    let rho_max = rho[0].max(rho[1]);
    let rs = if (RHO_SCALE_LO..=RHO_SCALE_HI).contains(&rho_max) {
        1.0
    } else {
        pow2_scale(rho_max)
    };
    let f = Integrand {
        a,
        b,
        rho: [rho[0] * rs, rho[1] * rs],
        kappa,
        max_depth,
    };
    let mut out = [0.0; 3];
    // Bisection estimates of error in the integrand's units, converted at the end.
    let mut local = Convergence::default();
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
            let mut sub = Convergence::default();
            let r = adaptive(&f, [x0, x1], x0, (k, g), floor, 0, &mut sub);
            if !sub.converged() {
                local.unconverged += sub.unconverged;
                local.max_error_estimate =
                    local.max_error_estimate.max(t0 * sub.max_error_estimate);
            }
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
    if !local.converged() {
        conv.unconverged += local.unconverged;
        conv.max_error_estimate = conv
            .max_error_estimate
            .max(local.max_error_estimate / rs * dt);
    }
    // (out / rs) is at most max ρ (an integral over [0, 1] of ρκ e^−τ), so it is finite.
    let unscale = |v: f64| if rs == 1.0 { v * dt } else { (v / rs) * dt };
    (
        [unscale(out[0]), unscale(out[1]), unscale(out[2])],
        piece_tau,
    )
}

/// A piece whose optical depth `dt·ρ` overflows f64: only its start shows (beyond a local
/// depth of [`TAIL_DEPTH`] its weight is below e^−60), so it is cut in world units where
/// the depth reaches `TAIL_DEPTH` (or shortly after, where that is closer), with `ρ` and
/// `κ` interpolated there, and that finite piece is integrated.
fn deep_piece(
    dt: f64,
    rho: [f64; 2],
    kappa: [[f64; 3]; 2],
    max_depth: u32,
    conv: &mut Convergence,
) -> [f64; 3] {
    // Slope of ρ per world unit (0 for dt = ∞: the scalar then changes infinitely slowly).
    let g = (rho[1] - rho[0]) / dt;
    // The u where ρ0 u + g u²/2 = TAIL_DEPTH, stably; scaled so that nothing overflows.
    let (p, q) = (rho[0], 0.5 * g);
    let m = p.max(q.abs()).max(TAIL_DEPTH);
    let s = pow2_scale(m);
    let mut u = if q == 0.0 {
        if p > 0.0 { TAIL_DEPTH / p } else { dt }
    } else {
        2.0 * TAIL_DEPTH * s
            / (p * s
                + ((p * s) * (p * s) + 4.0 * (q * s) * (TAIL_DEPTH * s))
                    .max(0.0)
                    .sqrt())
    };
    if !(u.is_finite() && u > 0.0) || u > dt {
        u = dt;
    }
    let x = u / dt;
    let lerp = |a: f64, b: f64| a + (b - a) * x;
    let rho_u = [rho[0], lerp(rho[0], rho[1])];
    let kappa_u = [
        kappa[0],
        std::array::from_fn(|ch| lerp(kappa[0][ch], kappa[1][ch])),
    ];
    let (c, tau_u) = integrate_piece(u, rho_u, kappa_u, max_depth, conv);
    debug_assert!(tau_u.is_finite());
    c
}

/// The x ∈ [0, 1] where `a x² + b x = j` (τ is increasing in x because ρ ≥ 0).
fn depth_position(a: f64, b: f64, j: f64) -> f64 {
    // The root is a function of (a, b, j) of degree 0: scale all three by a power of two
    // where `b²` would overflow (nothing is scaled otherwise, so results there are as before).
    let m = b.max(a.abs());
    let (a, b, j) = if m > 1e150 {
        let s = pow2_scale(m);
        (a * s, b * s, j * s)
    } else {
        (a, b, j)
    };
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
    /// Bisection limit ([`MAX_DEPTH`] but in tests).
    max_depth: u32,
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

/// Recursive adaptive Gauss–Kronrod 7/15 on `[x0, x1]` (`origin`: where the exponent is
/// zero; `est`: this interval's Kronrod and Gauss estimates; `floor`: absolute tolerance per
/// channel, halved with each bisection; unconverged intervals at `f.max_depth` are noted in
/// `conv`).
fn adaptive(
    f: &Integrand,
    [x0, x1]: [f64; 2],
    origin: f64,
    est: ([f64; 3], [f64; 3]),
    floor: [f64; 3],
    depth: u32,
    conv: &mut Convergence,
) -> GkResult {
    let (k, g) = est;
    let mut ok = true;
    let mut worst = 0.0_f64;
    for ch in 0..3 {
        let err = (k[ch] - g[ch]).abs();
        if err > EXACT_REL_TOL * k[ch].abs() + floor[ch] {
            ok = false;
            worst = worst.max(err);
        }
    }
    if ok {
        return GkResult { val: k };
    }
    if depth >= f.max_depth {
        conv.note(worst);
        return GkResult { val: k };
    }
    let m = 0.5 * (x0 + x1);
    let half = floor.map(|v| 0.5 * v);
    let l = adaptive(
        f,
        [x0, m],
        origin,
        gk15(f, x0, m, origin),
        half,
        depth + 1,
        conv,
    );
    let r = adaptive(
        f,
        [m, x1],
        origin,
        gk15(f, m, x1, origin),
        half,
        depth + 1,
        conv,
    );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// With the bisection cut short, a deep spike cannot converge: the shortfall is
    /// counted, and the error estimate carried bounds the actual error (against the full
    /// bisection) summed over the unconverged intervals.
    #[test]
    fn unconverged_quadrature_is_reported_with_a_bound() {
        let tf = crate::tf::builtin("spiky").unwrap();
        let mut tried = 0;
        for (sf, sb, l) in [(0.0, 1.0, 3.0), (0.2, 0.9, 0.4), (1.0, 0.0, 10.0)] {
            let (full, conv) = integrate_checked(&tf, sf, sb, l);
            assert!(conv.converged(), "({sf}, {sb}, {l}): {conv:?}");
            let (cut, c0) = integrate_with(&tf, sf, sb, l, 0);
            assert!(
                !c0.converged(),
                "({sf}, {sb}, {l}): depth 0 claims convergence"
            );
            assert!(c0.max_error_estimate > 0.0);
            let err = full.max_abs_diff(cut);
            let bound = c0.max_error_estimate * c0.unconverged as f64;
            assert!(
                err <= bound,
                "({sf}, {sb}, {l}): error {err:e} > bound {bound:e}"
            );
            tried += 1;
        }
        assert_eq!(tried, 3);
    }
}
