//! Transfer functions: piecewise-linear chromaticity `κ(s)` and extinction `ρ(s)`
//! (SPEC §1), each with its own knots, in the data's own scalar units.
//!
//! Outside the knots both functions clamp to their end values. Two knots at the same `s`
//! make a step; at the step itself the function takes the value on the right (the later
//! knot), but integrals never see that choice because every integrator splits a segment at
//! every knot and evaluates each piece from its own side ([`TransferFunction::piece`]).

mod builtin;
mod io;

pub use builtin::{BUILTINS, BuiltinTf, builtin, builtin_names, load};
pub use io::{TfError, TfSource};

/// A piecewise-linear transfer function.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// Human-readable name (from the file or the built-in table).
    pub name: String,
    /// Colour knots `(s, [r, g, b])`, sorted by `s`, `r, g, b ∈ [0, 1]`.
    color: Vec<(f64, [f64; 3])>,
    /// Extinction knots `(s, ρ)`, sorted by `s`, `ρ ≥ 0` per world unit.
    extinction: Vec<(f64, f64)>,
    /// Every knot position of either function, sorted, deduplicated.
    knots: Vec<f64>,
}

/// The linear pieces of both functions on an interval `[s0, s1]` that contains no knot in
/// its interior: values at both ends, taken from inside the interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    /// Extinction at `s0` and `s1`.
    pub rho: [f64; 2],
    /// Colour at `s0` and `s1`.
    pub kappa: [[f64; 3]; 2],
}

/// Knots all at one scalar `s0` (a constant TF, or one step) get one more knot beside them
/// with the end values: the function is the same everywhere (it is constant beyond its
/// knots), and its tables get a range to span (with none, the `poly*` build indexed out
/// of bounds: found trying a one-knot TF as a user would).
fn widen_single_scalar(color: &mut Vec<(f64, [f64; 3])>, extinction: &mut Vec<(f64, f64)>) {
    let s0 = color[0].0;
    let all_at_s0 = color.iter().all(|k| k.0 == s0) && extinction.iter().all(|k| k.0 == s0);
    if all_at_s0 {
        let w = s0.abs().max(1.0);
        if (s0 + w).is_finite() {
            color.push((s0 + w, color[color.len() - 1].1));
            extinction.push((s0 + w, extinction[extinction.len() - 1].1));
        } else {
            color.insert(0, (s0 - w, color[0].1));
            extinction.insert(0, (s0 - w, extinction[0].1));
        }
    }
}

impl TransferFunction {
    /// Builds a TF from knots, validating them (see [`TfError`]); `source` names where the
    /// knots came from for the error message.
    pub fn new(
        name: impl Into<String>,
        mut color: Vec<(f64, [f64; 3])>,
        mut extinction: Vec<(f64, f64)>,
        source: &TfSource,
    ) -> Result<Self, TfError> {
        io::validate(&color, &extinction, source)?;
        widen_single_scalar(&mut color, &mut extinction);
        let mut knots: Vec<f64> = color
            .iter()
            .map(|k| k.0)
            .chain(extinction.iter().map(|k| k.0))
            .collect();
        knots.sort_by(f64::total_cmp);
        knots.dedup();
        Ok(TransferFunction {
            name: name.into(),
            color,
            extinction,
            knots,
        })
    }

    /// Colour knots.
    pub fn color_points(&self) -> &[(f64, [f64; 3])] {
        &self.color
    }

    /// Extinction knots.
    pub fn extinction_points(&self) -> &[(f64, f64)] {
        &self.extinction
    }

    /// True when colour and extinction are each the same at every knot: the TF is then one
    /// constant everywhere (beyond its knots too), as a one-knot TF is.
    pub fn is_constant(&self) -> bool {
        self.color.iter().all(|k| k.1 == self.color[0].1)
            && self.extinction.iter().all(|k| k.1 == self.extinction[0].1)
    }

    /// All knot positions of either function, sorted and deduplicated.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The scalar domain `[first knot, last knot]` over both functions.
    pub fn domain(&self) -> (f64, f64) {
        (
            self.knots[0],
            *self.knots.last().expect("validated: non-empty"),
        )
    }

    /// Largest extinction anywhere.
    pub fn max_extinction(&self) -> f64 {
        self.extinction.iter().map(|k| k.1).fold(0.0, f64::max)
    }

    /// `ρ(s)` (right-continuous at steps, clamped outside the knots).
    pub fn extinction_at(&self, s: f64) -> f64 {
        eval_right(&self.extinction, s)
    }

    /// `κ(s)` (right-continuous at steps, clamped outside the knots).
    pub fn color_at(&self, s: f64) -> [f64; 3] {
        eval_right(&self.color, s)
    }

    /// Both functions on `[s0, s1]` (either order), which must contain no knot strictly
    /// inside; the piece is identified by the interval's midpoint, so a step at either end
    /// is taken from the side the interval lies on. For `s0 == s1` this is the
    /// right-continuous value.
    pub fn piece(&self, s0: f64, s1: f64) -> Piece {
        let mid = 0.5 * (s0 + s1);
        Piece {
            rho: [
                eval_on_piece(&self.extinction, mid, s0),
                eval_on_piece(&self.extinction, mid, s1),
            ],
            kappa: [
                eval_on_piece(&self.color, mid, s0),
                eval_on_piece(&self.color, mid, s1),
            ],
        }
    }

    /// `R(s) = ∫_{s_min}^{s} ρ`, exact for the piecewise-linear `ρ` (clamped ends included).
    pub fn extinction_integral(&self, s: f64) -> f64 {
        let k = &self.extinction;
        let (s_lo, r_lo) = k[0];
        if s <= s_lo {
            return r_lo * (s - s_lo);
        }
        let mut acc = 0.0;
        for w in k.windows(2) {
            let (a, ra) = w[0];
            let (b, rb) = w[1];
            if s <= b {
                let t = s - a;
                let rs = if b > a {
                    ra + (rb - ra) * t / (b - a)
                } else {
                    rb
                };
                return acc + 0.5 * (ra + rs) * t;
            }
            acc += 0.5 * (ra + rb) * (b - a);
        }
        let (s_hi, r_hi) = *k.last().expect("non-empty");
        acc + r_hi * (s - s_hi)
    }

    /// Average extinction `ρ̄(Sf, Sb) = ∫₀¹ ρ(Sf + v(Sb − Sf)) dv`, exact, and accurate as
    /// `Sb → Sf` (piecewise trapezoid sums instead of the cancelling quotient of `R`).
    pub fn mean_extinction(&self, sf: f64, sb: f64) -> f64 {
        self.piece_sum(sf, sb, &MeanExtinction(self))
    }

    /// [`TransferFunction::mean_extinction`] at every pair of the ascending scalars `s`:
    /// entry `j·n + i` is `ρ̄(s_i, s_j)`, the same bits ([`TransferFunction::piece_sum_grid`]).
    pub fn mean_extinction_grid(&self, s: &[f64]) -> Vec<f64> {
        self.piece_sum_grid(s, &MeanExtinction(self))
    }

    /// A sum over the knot pieces of `[min(sf, sb), max(sf, sb)]`, in ascending order (see
    /// [`PieceSum`]).
    pub fn piece_sum<P: PieceSum>(&self, sf: f64, sb: f64, sum: &P) -> P::Out {
        let (lo, hi) = if sf <= sb { (sf, sb) } else { (sb, sf) };
        if hi == lo {
            return sum.point(lo);
        }
        let mut acc = P::Acc::default();
        let mut a = lo;
        for &k in self
            .knots
            .iter()
            .filter(|&&k| k > lo && k < hi)
            .chain(std::iter::once(&hi))
        {
            sum.add(&mut acc, &self.piece(a, k), a, k);
            a = k;
        }
        sum.finish(&acc, lo, hi)
    }

    /// [`TransferFunction::piece_sum`] at every pair of the ascending scalars `s` (entry
    /// `j·n + i` for `(s_i, s_j)`), with the same operations in the same order, so the same
    /// bits, in `O(n² + n·knots)` piece evaluations instead of `O(n²·knots)`: for each lower
    /// end, one sweep over the upper ends keeps the sum over the whole pieces below the next
    /// upper end and adds only the last, partial piece per entry. In parallel over the lower
    /// ends. (The 2D `ρ̄` and chromaticity tables of the `poly*` builds spent most of a TF
    /// change here.)
    pub fn piece_sum_grid<P: PieceSum + Sync>(&self, s: &[f64], sum: &P) -> Vec<P::Out>
    where
        P::Out: Send + Default,
    {
        use rayon::prelude::*;
        let n = s.len();
        if !s.windows(2).all(|w| w[0] <= w[1]) {
            // Not ascending (or NaN): entry by entry.
            return (0..n * n)
                .map(|e| self.piece_sum(s[e % n], s[e / n], sum))
                .collect();
        }
        // Row `a`: the entries (s_a, s_b) for b ≥ a.
        let upper: Vec<Vec<P::Out>> = (0..n)
            .into_par_iter()
            .map(|a| {
                let lo = s[a];
                let mut row = Vec::with_capacity(n - a);
                let mut p = self.knots.partition_point(|&k| k <= lo);
                let mut acc = P::Acc::default();
                let mut from = lo;
                for &hi in &s[a..] {
                    if hi == lo {
                        row.push(sum.point(lo));
                        continue;
                    }
                    while p < self.knots.len() && self.knots[p] < hi {
                        let k = self.knots[p];
                        sum.add(&mut acc, &self.piece(from, k), from, k);
                        from = k;
                        p += 1;
                    }
                    let mut last = acc;
                    sum.add(&mut last, &self.piece(from, hi), from, hi);
                    row.push(sum.finish(&last, lo, hi));
                }
                row
            })
            .collect();
        let mut out: Vec<P::Out> = Vec::with_capacity(n * n);
        out.resize_with(n * n, P::Out::default);
        for (a, row) in upper.into_iter().enumerate() {
            for (d, v) in row.into_iter().enumerate() {
                let b = a + d;
                out[a * n + b] = v;
                out[b * n + a] = v;
            }
        }
        out
    }
}

/// A sum over the knot pieces of a segment's scalar interval `[lo, hi]` (`lo < hi`), in
/// ascending order, for [`TransferFunction::piece_sum`] and its grid form.
pub trait PieceSum {
    /// The running sum.
    type Acc: Copy + Default;
    /// The result.
    type Out: Copy;
    /// Adds the piece on `[a, b]` (no knot inside).
    fn add(&self, acc: &mut Self::Acc, p: &Piece, a: f64, b: f64);
    /// The result from the sum over all pieces.
    fn finish(&self, acc: &Self::Acc, lo: f64, hi: f64) -> Self::Out;
    /// The result where `lo == hi`.
    fn point(&self, s: f64) -> Self::Out;
}

/// [`TransferFunction::mean_extinction`]'s sum: a trapezoid per piece, over the width.
struct MeanExtinction<'a>(&'a TransferFunction);

impl PieceSum for MeanExtinction<'_> {
    type Acc = f64;
    type Out = f64;
    #[inline]
    fn add(&self, acc: &mut f64, p: &Piece, a: f64, b: f64) {
        *acc += 0.5 * (p.rho[0] + p.rho[1]) * (b - a);
    }
    #[inline]
    fn finish(&self, acc: &f64, lo: f64, hi: f64) -> f64 {
        acc / (hi - lo)
    }
    fn point(&self, s: f64) -> f64 {
        self.0.extinction_at(s)
    }
}

/// Linear interpolation in sorted knots, right-continuous at steps, clamped outside.
fn eval_right<const N: usize, V: Lerp<N>>(k: &[(f64, V)], s: f64) -> V {
    // Index of the first knot with position > s.
    let i = k.partition_point(|p| p.0 <= s);
    if i == 0 {
        return k[0].1;
    }
    if i == k.len() {
        return k[k.len() - 1].1;
    }
    let (a, va) = k[i - 1];
    let (b, vb) = k[i];
    V::lerp(va, vb, (s - a) / (b - a))
}

/// The linear function of the knot interval containing `mid` (clamped outside), evaluated
/// at `s` (which may lie at the interval's ends).
fn eval_on_piece<const N: usize, V: Lerp<N>>(k: &[(f64, V)], mid: f64, s: f64) -> V {
    let i = k.partition_point(|p| p.0 <= mid);
    if i == 0 {
        return k[0].1;
    }
    if i == k.len() {
        return k[k.len() - 1].1;
    }
    let (a, va) = k[i - 1];
    let (b, vb) = k[i];
    V::lerp(va, vb, (s - a) / (b - a))
}

/// Values that can be interpolated (scalars and colours).
trait Lerp<const N: usize>: Copy {
    fn lerp(a: Self, b: Self, t: f64) -> Self;
}

impl Lerp<1> for f64 {
    #[inline]
    fn lerp(a: f64, b: f64, t: f64) -> f64 {
        a + (b - a) * t
    }
}

impl Lerp<3> for [f64; 3] {
    #[inline]
    fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
        [
            a[0] + (b[0] - a[0]) * t,
            a[1] + (b[1] - a[1]) * t,
            a[2] + (b[2] - a[2]) * t,
        ]
    }
}
