//! Thickness slices of the exact 3D pre-integration function `(Sf, Sb, l) ↦ RGBA` on the
//! tables' scalar grid: what `preint3d` stores and what the polynomial fits are fitted to.
//! The `--build` option chooses how the slices are computed (SPEC §2).
//!
//! Scalar grid: `n` points per axis at `s_i = lo + i·(hi − lo)/(n − 1)` over the TF domain
//! (end points included, so a lookup at the domain's ends is exact); entry `(i, j)` has
//! `Sf = s_i`, `Sb = s_j`. Layout: `data[(k·n + j)·n + i]` for slice `k` — row-major with
//! `Sf` fastest, the layout of a 2D (or, stacked, 3D) texture.

use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::{Build, TableError};
use crate::segment::Rgba;
use crate::tf::TransferFunction;

/// Exact (or build-approximated) RGBA slices at given thicknesses.
#[derive(Clone, Debug)]
pub struct Slices {
    /// Points per scalar axis.
    pub n: usize,
    /// Scalar of grid point 0.
    pub s_lo: f64,
    /// Scalar of grid point `n − 1`.
    pub s_hi: f64,
    /// Thickness of each slice.
    pub ls: Vec<f64>,
    /// `data[(k·n + j)·n + i]`: slice `k`, `Sb = s_j`, `Sf = s_i`.
    pub data: Vec<Rgba>,
}

impl Slices {
    /// Scalar of grid point `i`.
    pub fn scalar(&self, i: usize) -> f64 {
        grid_scalar(self.s_lo, self.s_hi, self.n, i)
    }

    /// Entry of slice `k` at `(Sf = s_i, Sb = s_j)`.
    pub fn at(&self, k: usize, i: usize, j: usize) -> Rgba {
        self.data[(k * self.n + j) * self.n + i]
    }
}

/// What a build cost.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildReport {
    /// The build used.
    pub build: Build,
    /// Wall time of the build.
    pub time: Duration,
    /// Entries computed (`n² × slices`).
    pub entries: usize,
}

/// Grid point `i` of `n` over `[lo, hi]`.
#[inline]
pub fn grid_scalar(lo: f64, hi: f64, n: usize, i: usize) -> f64 {
    if n <= 1 {
        lo
    } else {
        lo + (hi - lo) * (i as f64 / (n - 1) as f64)
    }
}

/// Computes slices of thickness `ls` on an `n × n` grid over the TF domain with `build`.
pub fn build_slices(
    tf: &TransferFunction,
    n: usize,
    ls: &[f64],
    build: Build,
    blend_steps: usize,
) -> Result<(Slices, BuildReport), TableError> {
    if n < 2 {
        return Err(TableError::BadOption(format!(
            "table size {n} is too small; use at least 2 texels per axis"
        )));
    }
    let _ = blend_steps;
    let (s_lo, s_hi) = tf.domain();
    let t0 = Instant::now();
    let data = match build {
        Build::Direct => direct(tf, n, s_lo, s_hi, ls),
        other => {
            return Err(TableError::Unsupported(format!(
                "build '{other}' is not implemented yet"
            )));
        }
    };
    let report = BuildReport {
        build,
        time: t0.elapsed(),
        entries: data.len(),
    };
    Ok((
        Slices {
            n,
            s_lo,
            s_hi,
            ls: ls.to_vec(),
            data,
        },
        report,
    ))
}

/// Every entry by the reference quadrature ([`crate::exact`]), in parallel over rows.
fn direct(tf: &TransferFunction, n: usize, lo: f64, hi: f64, ls: &[f64]) -> Vec<Rgba> {
    let mut data = vec![Rgba::ZERO; n * n * ls.len()];
    data.par_chunks_mut(n).enumerate().for_each(|(row, out)| {
        let k = row / n;
        let j = row % n;
        let sb = grid_scalar(lo, hi, n, j);
        for (i, o) in out.iter_mut().enumerate() {
            *o = crate::exact::integrate(tf, grid_scalar(lo, hi, n, i), sb, ls[k]);
        }
    });
    data
}
