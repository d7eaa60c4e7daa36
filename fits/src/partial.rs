//! `partial`: partial pre-integration (Moreland & Angel 2004; SPEC §2).
//!
//! Per piece exactly as [`crate::analytic`] (same split at every knot, same linear cells,
//! same front-to-back composition), but `Ψ(p, q)` is looked up instead of evaluated: a
//! TF-independent 2D table over the piece's front and back optical depths `p = ρf·l`,
//! `q = ρb·l`, each axis mapped by `γ = x/(1+x) ∈ [0, 1)`, bilinear lookup. The table has
//! `spec.n_scalar` nodes per axis at `γ = i/(n−1)` (node `n−1` is `γ = 1`, infinite depth,
//! where `Ψ = 0`), is built with the closed form [`crate::special::psi`] in f64, rounded to
//! f32 and then quantised to `spec.precision` by
//! [`crate::tables::precision::quantize_channel`], as an `n × n` one-channel texture (front
//! depth fastest) would hold it.
//!
//! The piece's opacity `α = 1 − ζ = 1 − e^{−(p+q)/2}` is computed exactly, as Moreland &
//! Angel do; the front weight `1 − Ψ` from the table is clamped to `[0, α]` (where the true
//! value lies) and the back weight is `α − front` (`= Ψ − ζ`), so both stay non-negative and
//! `0 ≤ C ≤ α` holds under table and quantisation error. The opacity is therefore exact;
//! all of the method's error is in the colour.

use crate::analytic::Analytic;
use crate::methods::precision_bytes;
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::special::{PieceWeights, alpha_and_transmittance, psi};
use crate::tables::precision::quantize_channel;
use crate::tables::{Precision, TableError, TableSpec};
use crate::tf::TransferFunction;

/// The TF-independent `Ψ` table: `n × n` texels over `(γ(p), γ(q))`.
#[derive(Clone, Debug)]
pub struct PsiTable {
    n: usize,
    /// `n − 1` as f64: the scale from `γ` to texel coordinates.
    scale: f64,
    texels: Vec<f32>,
    precision: Precision,
}

impl PsiTable {
    /// Builds the table with `n ≥ 2` nodes per axis, stored at `precision` (normalised
    /// per `normalize`, which for `Ψ ∈ [0, 1]` changes nothing but the rounding of the
    /// scale).
    pub fn build(n: usize, precision: Precision, normalize: bool) -> Result<Self, TableError> {
        if n < 2 {
            return Err(TableError::BadOption(format!(
                "partial: n_scalar = {n}; the Ψ table needs at least 2 nodes per axis"
            )));
        }
        let depth = |i: usize| -> f64 {
            let g = i as f64 / (n - 1) as f64;
            if i == n - 1 {
                f64::INFINITY
            } else {
                g / (1.0 - g)
            }
        };
        let mut texels = Vec::with_capacity(n * n);
        for j in 0..n {
            let q = depth(j);
            for i in 0..n {
                let p = depth(i);
                let v = if p.is_infinite() || q.is_infinite() {
                    0.0
                } else {
                    psi(p, q)
                };
                texels.push(v as f32);
            }
        }
        quantize_channel(&mut texels, precision, normalize);
        Ok(PsiTable {
            n,
            scale: (n - 1) as f64,
            texels,
            precision,
        })
    }

    /// Nodes per axis.
    pub fn size(&self) -> usize {
        self.n
    }

    /// The stored texels, row-major with the front depth fastest.
    pub fn texels(&self) -> &[f32] {
        &self.texels
    }

    /// Bytes the table occupies as a one-channel texture of its precision.
    pub fn memory_bytes(&self) -> usize {
        self.n * self.n * precision_bytes(self.precision)
    }

    /// Bilinear lookup of `Ψ(p, q)` for depths `p, q ≥ 0`.
    #[inline(always)]
    pub fn lookup(&self, p: f64, q: f64) -> f64 {
        let x = p / (1.0 + p) * self.scale;
        let y = q / (1.0 + q) * self.scale;
        let last = self.n - 2;
        let i = (x as usize).min(last);
        let j = (y as usize).min(last);
        let (fx, fy) = (x - i as f64, y - j as f64);
        let t = &self.texels;
        let r0 = j * self.n + i;
        let r1 = r0 + self.n;
        let (a, b) = (t[r0] as f64, t[r0 + 1] as f64);
        let (c, d) = (t[r1] as f64, t[r1 + 1] as f64);
        let lo = a + (b - a) * fx;
        let hi = c + (d - c) * fx;
        lo + (hi - lo) * fy
    }

    /// The piece weights with `Ψ` from the table (see the module documentation).
    #[inline(always)]
    pub fn weights(&self, p: f64, q: f64) -> PieceWeights {
        let (alpha, zeta) = alpha_and_transmittance(0.5 * (p + q));
        let front = (1.0 - self.lookup(p, q)).clamp(0.0, alpha);
        PieceWeights {
            front,
            back: alpha - front,
            transmittance: zeta,
        }
    }
}

/// Partial pre-integration for one TF.
#[derive(Clone, Debug)]
pub struct Partial {
    pieces: Analytic,
    table: PsiTable,
}

impl Partial {
    /// For `tf`; the Ψ table's size (`spec.n_scalar` per axis) and precision
    /// (`spec.precision`, `spec.normalize`) come from `spec`.
    pub fn new(tf: &TransferFunction, spec: &TableSpec) -> Result<Self, TableError> {
        Ok(Partial {
            pieces: Analytic::new(tf),
            table: PsiTable::build(spec.n_scalar, spec.precision, spec.normalize)?,
        })
    }

    /// The Ψ table.
    pub fn table(&self) -> &PsiTable {
        &self.table
    }

    /// Bytes of table memory, as a texture of the table's precision (`n² ×` bytes per
    /// texel; 256 KiB at the default 256², f32).
    pub fn memory_bytes(&self) -> usize {
        self.table.memory_bytes()
    }

    #[inline(always)]
    fn eval(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        self.pieces
            .eval_with(sf, sb, l, |p, q| self.table.weights(p, q))
    }
}

impl SegmentMethod for Partial {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        self.eval(sf, sb, l)
    }

    #[inline]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.eval(sf as f64, sb as f64, l as f64).to_f32()
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
        for (s, o) in segs.iter().zip(out.iter_mut()) {
            *o = self.eval(s.sf as f64, s.sb as f64, s.l as f64).to_f32();
        }
    }
}
