//! Thickness slices of the exact 3D pre-integration function `(Sf, Sb, l) ↦ RGBA` on the
//! tables' scalar grid: what `preint3d` stores and what the polynomial fits are fitted to.
//! The `--build` option chooses how the slices are computed (SPEC §2).
//!
//! Scalar grid: `n` points per axis at `s_i = lo + i·(hi − lo)/(n − 1)` over the TF domain
//! (end points included, so a lookup at the domain's ends is exact); entry `(i, j)` has
//! `Sf = s_i`, `Sb = s_j`. Layout: `data[(k·n + j)·n + i]` for slice `k` — row-major with
//! `Sf` fastest, the layout of a 2D (or, stacked, 3D) texture.
//!
//! # Parallelism and memory
//!
//! Every build computes row `j` (`Sb = s_j`) of every slice in one task
//! (`rows_by_sb`): in each recurrence below, row `j` of a slice needs row `j` of the
//! slice before and whole planes built earlier (the base slice, the doubling powers), so
//! tasks never wait for each other, and each entry is computed by one thread with the
//! same arithmetic whatever the thread count. The row loops run in the AVX2 version
//! ([`crate::simd::dispatch_fn`]). Table buffers come from [`recycle`]d ones where
//! possible (`table_vec`): a 128² × 256 table is 134 MB and the page faults of fresh
//! memory cost more than the composition builds' arithmetic.
//!
//! # The builds and their recurrences
//!
//! Write `E(sf, sb, l)` for the exact RGBA of a segment and `A ⊕ B` for "A in front of B"
//! ([`Rgba::over`], SPEC §1). Every composition build uses the *generalised composition
//! rule*: a segment of length `la + lb` from `sf` to `sb` is its front part of length `la`
//! from `sf` to `sm = sf + (la/(la+lb))·(sb − sf)` followed by its back part of length `lb`
//! from `sm` to `sb`. This is exact for the integral; the builds' only approximations are
//! that `sm` generally falls between grid points, where the two parts are *linearly
//! interpolated* in the grid ([`compose`]), and what each build does for its first slice.
//!
//! - [`Build::Direct`]: every entry by the closed form ([`crate::analytic::Analytic`],
//!   diagonal by diagonal of the grid: [`Analytic::grid_diagonal`]), which
//!   agrees with the quadrature of [`crate::exact::integrate`] to ~1e-15
//!   ([`quadrature_slices`], the builds' reference in the tests; test
//!   `direct_is_the_quadrature_to_rounding_on_hard_tfs`). Until issue 10 this was the
//!   quadrature itself: 5–7 s at 128² × 256 on a hard TF, 0.35 s on 2 cores with the
//!   closed form per entry, and 27–50 % fewer instructions since (one diagonal's interior
//!   pieces weighed once; `analytic::grid`).
//! - [`Build::Incremental`]: the running composition of Weiler et al. 2003, which VTK's
//!   `vtkUnstructuredGridPreIntegration` uses as its "incremental pre-integration" (the
//!   SPEC's "Engel et al. 2001 style": the table is built from sums over the TF along the
//!   scalar axis rather than a quadrature per entry). On a uniform thickness ladder
//!   `l_k = k·δ` (`δ` as for doubling below; requested thicknesses between ladder slices
//!   are interpolated linearly in `l`): `E_1` is computed directly (`n²` quadratures), then
//!   `E_k(sf, sb) = E_1(sf, sm) ⊕ E_{k−1}(sm, sb)` with `sm = sf + (sb − sf)/k`, i.e. each
//!   entry is the entry of a shorter scalar interval plus one more thin sub-step: `O(n²)`
//!   per slice. Approximation: the interpolation of `E_1` and `E_{k−1}` at the off-grid
//!   `sm`, applied `k − 1` times in a chain, so its error grows with `k` (VTK rounds `sm` to
//!   the nearest grid point instead; we interpolate, which is more accurate). Engel et al.'s
//!   own 2001 formula (integral functions, self-attenuation neglected in the colour) is not
//!   used: it lets `C` exceed `α` for thick segments.
//! - [`Build::Doubling`]: the paper's recurrence, slice `2l` from two slices of `l`:
//!   `E_{2l}(sf, sb) = E_l(sf, sm) ⊕ E_l(sm, sb)` with the midpoint `sm = (sf + sb)/2`
//!   (on the grid when `i + j` is even, interpolated otherwise). The first slice `δ` (the
//!   thinnest positive requested thickness, halved until it is at most
//!   `max(ls)/MIN_LADDER_STEPS`) is computed directly; the powers
//!   `P_m = E_{2^m δ}` are built by doubling, and a requested thickness `l = q·δ` is
//!   composed from the powers of the binary digits of `⌊q⌋` (unequal parts, generalised
//!   rule, largest power in front); a fractional remainder `f·δ` (`0 < f < 1`, only where
//!   the requested thicknesses are not multiples of `δ`) is the base slice rescaled with the
//!   exact opacity `1 − (1 − α_δ)^f` and the colour scaled by the same factor (first order
//!   in the colour; see [`thin_fraction`]). Interpolation depth: `log₂ q` levels.
//! - [`Build::HwU8`], [`Build::HwU12`]: the paper's hardware build emulated ([`hw_blend`]):
//!   each slice of constant `l` is composed back to front from `N = blend_steps` thin slabs
//!   of length `l/N` by framebuffer blending, `dst ← src + (1 − α_src)·dst`, every blend
//!   result (and every slab's source value) rounded to 8 or 12 bits as the framebuffer
//!   would. Slab `m` (0 = front) takes the TF at the midpoint scalar of its sub-interval,
//!   `s = sf + ((m + ½)/N)·(sb − sf)`: `α = 1 − exp(−ρ(s)·l/N)`, `C = α·κ(s)` (a midpoint
//!   rule, what a 1D TF texture lookup per slab gives). Its errors are the midpoint rule's
//!   (few blends) and the rounding (8 bits).

use std::sync::Arc;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::{Build, Precision, TableError, precision::round_value};
use crate::analytic::Analytic;
use crate::analytic::grid::GridScratch;
use crate::segment::Rgba;
use crate::tf::TransferFunction;

/// Most ladder steps the incremental build runs; where the thinnest requested thickness
/// would need more, the ladder step grows to `max(ls) / INCREMENTAL_MAX_STEPS` and thinner
/// slices are the first ladder slice rescaled ([`thin_fraction`]).
pub const INCREMENTAL_MAX_STEPS: usize = 4096;

/// Most blending operations per slice of the `hw-*` builds.
pub const MAX_BLEND_STEPS: usize = 1 << 16;

/// Most TF samples of the `hw-*` builds (`2·N·(n − 1) + 1` for `N` blends per slice and
/// `n` texels per axis; 48 bytes each): bounds their memory to about 400 MB.
pub const MAX_HW_SAMPLES: usize = 1 << 23;

/// Why [`build_slices`] refuses [`Build::Gpu`]: wgpu stays out of `fits`, so the GPU build
/// is made by `renderers::gpu` and reaches the table methods through
/// [`crate::Method::build_with_slices`].
pub const GPU_BUILD_NEEDS_DEVICE: &str = "--build gpu needs the GPU: use --device gpu \
     (ptbench render); elsewhere use a CPU build (direct, incremental, doubling, hw-u8, hw-u12)";

/// Relative slack when deciding that a thickness is an integer multiple of the ladder step.
const MULTIPLE_EPS: f64 = 1e-9;

/// Buffers of finished tables kept for the next build ([`recycle`], `table_vec`).
static POOL: std::sync::Mutex<Vec<Vec<Rgba>>> = std::sync::Mutex::new(Vec::new());

/// Most buffers [`POOL`] keeps.
const POOL_BUFFERS: usize = 2;

/// Most bytes [`POOL`] keeps in all: two 128² × 256 tables (134 MB each), the largest
/// build that gains from reuse here; the memory this costs is held whether or not
/// another build comes.
const POOL_MAX_BYTES: usize = 288 << 20;

/// Smallest buffer worth keeping (bytes): below this, fresh pages cost little.
const POOL_MIN_BYTES: usize = 1 << 20;

/// A table of `len` entries for a build that writes every entry: a recycled buffer
/// ([`recycle`]) of about that size where one is kept (its old contents stay until
/// overwritten), else a fresh zeroed one. A 128² × 256 table is 134 MB, and the 33k page
/// faults of fresh memory took longer than the composition builds' arithmetic (measured
/// here: about 50 ms of a 72 ms `incremental` build on 2 cores; transparent huge pages
/// are not available on these machines).
pub(crate) fn table_vec(len: usize) -> Vec<Rgba> {
    let reused = {
        let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
        pool.iter()
            .position(|v| v.capacity() >= len && v.capacity() <= 2 * len)
            .map(|k| pool.swap_remove(k))
    };
    match reused {
        Some(mut v) => {
            v.truncate(len);
            v.resize(len, Rgba::ZERO);
            v
        }
        None => vec![Rgba::ZERO; len],
    }
}

/// Hands a table that is no longer needed (the slices a `preint3d` or `poly*` build has
/// converted, or an evicted cache entry) back for reuse by the next build, so that a TF
/// change rewrites warm memory instead of faulting in fresh pages. Keeps at most
/// `POOL_BUFFERS` buffers and `POOL_MAX_BYTES` in all (the oldest are freed); small and
/// larger ones are freed at once.
pub fn recycle(data: Vec<Rgba>) {
    let size = |v: &Vec<Rgba>| v.capacity() * std::mem::size_of::<Rgba>();
    if !(POOL_MIN_BYTES..=POOL_MAX_BYTES).contains(&size(&data)) {
        return;
    }
    let mut freed = Vec::new();
    {
        let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
        pool.push(data);
        while pool.len() > POOL_BUFFERS || pool.iter().map(size).sum::<usize>() > POOL_MAX_BYTES {
            freed.push(pool.remove(0));
        }
    }
    drop(freed);
}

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
    /// Other entries (`data`, the same layout) on this grid and these thicknesses: what
    /// another build of the same slices gives, to compare with these (no copy of the
    /// entries replaced).
    pub fn with_data(&self, data: Vec<Rgba>) -> Slices {
        Slices {
            n: self.n,
            s_lo: self.s_lo,
            s_hi: self.s_hi,
            ls: self.ls.clone(),
            data,
        }
    }

    /// Scalar of grid point `i`.
    pub fn scalar(&self, i: usize) -> f64 {
        grid_scalar(self.s_lo, self.s_hi, self.n, i)
    }

    /// Entry of slice `k` at `(Sf = s_i, Sb = s_j)`.
    pub fn at(&self, k: usize, i: usize, j: usize) -> Rgba {
        self.data[(k * self.n + j) * self.n + i]
    }

    /// Bytes of the entries.
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<Rgba>()
    }

    /// Slice `k` as one `n × n` plane (`Sf` fastest).
    pub fn plane(&self, k: usize) -> &[Rgba] {
        let n2 = self.n * self.n;
        &self.data[k * n2..(k + 1) * n2]
    }
}

/// Error of a set of slices against a reference on the same grid, per channel `[r, g, b, a]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SliceError {
    /// Root-mean-square absolute error per channel.
    pub rms: [f64; 4],
    /// Largest absolute error per channel.
    pub max: [f64; 4],
    /// Entries compared.
    pub entries: usize,
}

impl SliceError {
    /// RMS over all four channels together.
    pub fn rms_rgba(&self) -> f64 {
        (self.rms.iter().map(|r| r * r).sum::<f64>() / 4.0).sqrt()
    }

    /// RMS over the three colour channels together.
    pub fn rms_color(&self) -> f64 {
        ((self.rms[0].powi(2) + self.rms[1].powi(2) + self.rms[2].powi(2)) / 3.0).sqrt()
    }

    /// Largest colour-channel error.
    pub fn max_color(&self) -> f64 {
        self.max[0].max(self.max[1]).max(self.max[2])
    }

    /// Largest error of any channel.
    pub fn max_any(&self) -> f64 {
        self.max_color().max(self.max[3])
    }
}

/// What a build cost (and, once [`compare_to_direct`] has been run, how wrong it is).
#[derive(Clone, Debug, PartialEq)]
pub struct BuildReport {
    /// The build used.
    pub build: Build,
    /// Wall time of the build.
    pub time: Duration,
    /// Entries computed (`n² × slices`).
    pub entries: usize,
    /// Entries the build computed by the exact integral (the closed form, `analytic`,
    /// since issue 10; the field keeps its name).
    pub exact_calls: usize,
    /// Entry compositions (composition builds) or blends (`hw-*`) the build made.
    pub blends: usize,
    /// Blending operations per slice (`hw-*` builds only, else 0).
    pub blend_steps: usize,
    /// Error against [`Build::Direct`] on the same grid, where measured
    /// ([`compare_to_direct`]); `None` from [`build_slices`] itself.
    pub error_vs_direct: Option<SliceError>,
    /// True when [`build_slices`] returned a cached copy (then `time` is the original
    /// build's time, and nothing was recomputed).
    pub cached: bool,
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

/// Computes slices of thickness `ls` on an `n × n` grid over the TF domain with `build`
/// (see the module documentation for each build's recurrence). `blend_steps` is the number
/// of blending operations per slice of the `hw-*` builds and is ignored by the others.
///
/// Results are cached in memory (keyed by the TF's knots, the grid, the thicknesses, the
/// build and the blend steps; at most [`CACHE_BYTES`] in all, oldest evicted first), so
/// that methods sharing slices — several precisions or fits of one table — build them once.
/// The slices are shared with the cache (`Arc`), never copied: a copy of a 128² × 256
/// table (134 MB, its page faults included) cost about 100 ms, more than the composition
/// builds themselves; a caller that is done with them hands the buffer back with
/// [`recycle_shared`].
pub fn build_slices(
    tf: &TransferFunction,
    n: usize,
    ls: &[f64],
    build: Build,
    blend_steps: usize,
) -> Result<(Arc<Slices>, BuildReport), TableError> {
    let key = cache_key(tf, n, ls, build, blend_steps);
    let cold = COLD.with(|c| c.get());
    if !cold {
        let cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, hit)) = cache.iter().find(|(k, _)| *k == key) {
            let (s, r) = hit;
            COUNTERS.with(|c| c.set(c.get().hit()));
            return Ok((
                Arc::clone(s),
                BuildReport {
                    cached: true,
                    ..r.clone()
                },
            ));
        }
    }
    COUNTERS.with(|c| c.set(c.get().miss(cold)));
    // Room in the cache first, so that the evicted tables' buffers are recycled before the
    // build asks for one (`table_vec`): after the build, a fresh buffer's page faults had
    // already been paid.
    let bytes = n
        .saturating_mul(n)
        .saturating_mul(ls.len())
        .saturating_mul(std::mem::size_of::<Rgba>());
    let cacheable = bytes <= CACHE_BYTES;
    if cacheable {
        let evicted = evict(&mut CACHE.lock().unwrap_or_else(|e| e.into_inner()), bytes);
        recycle_evicted(evicted);
    }
    let (s, r) = build_slices_uncached(tf, n, ls, build, blend_steps)?;
    let s = Arc::new(s);
    if cacheable {
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        // (Another thread may have filled the cache meanwhile.)
        let evicted = evict(&mut cache, s.bytes());
        cache.push((key, (Arc::clone(&s), r.clone())));
        drop(cache);
        recycle_evicted(evicted);
    }
    Ok((s, r))
}

/// Removes the oldest entries of `cache` until `bytes` more fit in [`CACHE_BYTES`] (or it
/// is empty), and returns them, to be recycled outside the lock.
fn evict(cache: &mut Vec<CacheEntry>, bytes: usize) -> Vec<CacheEntry> {
    let mut total: usize = cache.iter().map(|(_, e)| e.0.bytes()).sum();
    let mut evicted = Vec::new();
    while total + bytes > CACHE_BYTES && !cache.is_empty() {
        let old = cache.remove(0);
        total -= old.1.0.bytes();
        evicted.push(old);
    }
    evicted
}

/// [`recycle_shared`]s the slices of evicted cache entries.
fn recycle_evicted(evicted: Vec<CacheEntry>) {
    for (_, (s, _)) in evicted {
        recycle_shared(s);
    }
}

/// [`recycle`]s the buffer of shared slices if no one else holds them (the cache or
/// another method); otherwise only drops this reference.
pub fn recycle_shared(s: Arc<Slices>) {
    if let Ok(s) = Arc::try_unwrap(s) {
        recycle(s.data);
    }
}

/// Largest total size of the cached slices (bytes).
pub const CACHE_BYTES: usize = 512 << 20;

type CacheEntry = (u64, (Arc<Slices>, BuildReport));
static CACHE: std::sync::Mutex<Vec<CacheEntry>> = std::sync::Mutex::new(Vec::new());

/// Empties the slice cache (for timing a build from scratch).
pub fn clear_slice_cache() {
    CACHE.lock().unwrap_or_else(|e| e.into_inner()).clear();
}

/// What the slice cache did for the calling thread: lookups answered from the cache, slices
/// computed, and of those how many inside [`cold`] (the cache was not consulted).
///
/// The counters are per thread, so that a build timed on one thread is checked by its own
/// counts while other threads (parallel tests, other sweeps) use the cache.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SliceCacheCounters {
    /// `build_slices` calls answered from the cache.
    pub hits: u64,
    /// `build_slices` calls that computed their slices.
    pub misses: u64,
    /// Of the misses, those made inside [`cold`].
    pub cold_misses: u64,
}

impl SliceCacheCounters {
    fn hit(self) -> Self {
        SliceCacheCounters {
            hits: self.hits + 1,
            ..self
        }
    }

    fn miss(self, cold: bool) -> Self {
        SliceCacheCounters {
            misses: self.misses + 1,
            cold_misses: self.cold_misses + u64::from(cold),
            ..self
        }
    }

    /// The counts since `earlier` (a value read before).
    pub fn since(self, earlier: SliceCacheCounters) -> SliceCacheCounters {
        SliceCacheCounters {
            hits: self.hits - earlier.hits,
            misses: self.misses - earlier.misses,
            cold_misses: self.cold_misses - earlier.cold_misses,
        }
    }
}

thread_local! {
    static COLD: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static COUNTERS: std::cell::Cell<SliceCacheCounters> =
        const { std::cell::Cell::new(SliceCacheCounters { hits: 0, misses: 0, cold_misses: 0 }) };
}

/// The calling thread's slice-cache counters.
pub fn slice_cache_counters() -> SliceCacheCounters {
    COUNTERS.with(|c| c.get())
}

/// Runs `f` with the slice cache bypassed on this thread: every [`build_slices`] inside
/// computes its slices (they are still stored, so a later warm build finds them). This is
/// how a build is timed **cold**, as a TF change would cost it, without emptying the cache
/// under other threads. Returns `f`'s value and the counters of the calls made inside.
pub fn cold<T>(f: impl FnOnce() -> T) -> (T, SliceCacheCounters) {
    let before = slice_cache_counters();
    let was = COLD.with(|c| c.replace(true));
    let v = f();
    COLD.with(|c| c.set(was));
    (v, slice_cache_counters().since(before))
}

fn cache_key(tf: &TransferFunction, n: usize, ls: &[f64], build: Build, blend_steps: usize) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for (s, c) in tf.color_points() {
        s.to_bits().hash(&mut h);
        c.map(f64::to_bits).hash(&mut h);
    }
    0xfeed_u32.hash(&mut h);
    for (s, r) in tf.extinction_points() {
        (s.to_bits(), r.to_bits()).hash(&mut h);
    }
    n.hash(&mut h);
    ls.iter()
        .map(|l| l.to_bits())
        .collect::<Vec<_>>()
        .hash(&mut h);
    build.name().hash(&mut h);
    blend_steps.hash(&mut h);
    h.finish()
}

fn build_slices_uncached(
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
    if let Some((k, &l)) = ls
        .iter()
        .enumerate()
        .find(|(_, l)| !(l.is_finite() && **l >= 0.0))
    {
        return Err(TableError::BadOption(format!(
            "slice thickness {l} (slice {k}) must be finite and ≥ 0"
        )));
    }
    let (s_lo, s_hi) = tf.domain();
    let g = Grid {
        n,
        lo: s_lo,
        hi: s_hi,
    };
    let t0 = Instant::now();
    let mut counts = Counts::default();
    let data = match build {
        Build::Direct => {
            counts.exact_calls = n * n * ls.len();
            direct(tf, g, ls)
        }
        Build::Incremental => incremental(tf, g, ls, &mut counts),
        Build::Doubling => doubling(tf, g, ls, &mut counts),
        Build::Gpu => return Err(TableError::Unsupported(GPU_BUILD_NEEDS_DEVICE.to_string())),
        Build::HwU8 | Build::HwU12 => {
            let p = if build == Build::HwU8 {
                Precision::U8
            } else {
                Precision::U12
            };
            let d = hw_blend(tf, n, ls, blend_steps, p)?;
            counts.blends = n * n * ls.len() * blend_steps;
            d
        }
    };
    let report = BuildReport {
        build,
        time: t0.elapsed(),
        entries: data.len(),
        exact_calls: counts.exact_calls,
        blends: counts.blends,
        blend_steps: if matches!(build, Build::HwU8 | Build::HwU12) {
            blend_steps
        } else {
            0
        },
        error_vs_direct: None,
        cached: false,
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

/// Error of `slices` against `reference` (same grid and thicknesses required).
pub fn compare_slices(slices: &Slices, reference: &Slices) -> Result<SliceError, TableError> {
    if slices.n != reference.n
        || slices.ls.len() != reference.ls.len()
        || slices.s_lo != reference.s_lo
        || slices.s_hi != reference.s_hi
        || slices
            .ls
            .iter()
            .zip(&reference.ls)
            .any(|(a, b)| (a - b).abs() > MULTIPLE_EPS * a.abs().max(b.abs()))
    {
        return Err(TableError::BadOption(
            "compared slices must share the grid and the thicknesses".to_string(),
        ));
    }
    let mut sum = [0.0_f64; 4];
    let mut max = [0.0_f64; 4];
    for (a, b) in slices.data.iter().zip(&reference.data) {
        let (a, b) = (a.to_array(), b.to_array());
        for ch in 0..4 {
            let e = (a[ch] - b[ch]).abs();
            sum[ch] += e * e;
            // NaN must show as an error, not vanish in max().
            max[ch] = if e.is_nan() { f64::NAN } else { max[ch].max(e) };
        }
    }
    let m = slices.data.len().max(1) as f64;
    Ok(SliceError {
        rms: sum.map(|s| (s / m).sqrt()),
        max,
        entries: slices.data.len(),
    })
}

/// Error of `slices` (built from `tf`) against a [`Build::Direct`] build of the same grid
/// and thicknesses, which this computes (`n² × slices` quadratures: as slow as a direct
/// build). The sweep stores the result in [`BuildReport::error_vs_direct`].
pub fn compare_to_direct(tf: &TransferFunction, slices: &Slices) -> Result<SliceError, TableError> {
    let (reference, _) = build_slices(tf, slices.n, &slices.ls, Build::Direct, 0)?;
    compare_slices(slices, &reference)
}

/// The scalar grid of a build.
#[derive(Clone, Copy, Debug)]
struct Grid {
    n: usize,
    lo: f64,
    hi: f64,
}

#[derive(Default)]
struct Counts {
    exact_calls: usize,
    blends: usize,
}

/// Every entry by the reference quadrature ([`crate::exact`]), in parallel over rows: what
/// [`quadrature_slices`] returns, the reference of the builds' errors.
fn quadrature(tf: &TransferFunction, g: Grid, ls: &[f64]) -> Vec<Rgba> {
    let n = g.n;
    let mut data = vec![Rgba::ZERO; n * n * ls.len()];
    data.par_chunks_mut(n).enumerate().for_each(|(row, out)| {
        let k = row / n;
        let j = row % n;
        let sb = grid_scalar(g.lo, g.hi, n, j);
        for (i, o) in out.iter_mut().enumerate() {
            *o = crate::exact::integrate(tf, grid_scalar(g.lo, g.hi, n, i), sb, ls[k]);
        }
    });
    data
}

/// Slices of thickness `ls` on an `n × n` grid over the TF domain with every entry by
/// the adaptive quadrature of [`crate::exact::integrate`] (in parallel over rows, not
/// cached): the reference that the builds' errors are measured against.
pub fn quadrature_slices(tf: &TransferFunction, n: usize, ls: &[f64]) -> Slices {
    let (lo, hi) = tf.domain();
    Slices {
        n,
        s_lo: lo,
        s_hi: hi,
        ls: ls.to_vec(),
        data: quadrature(tf, Grid { n, lo, hi }, ls),
    }
}

/// The rows of `data` (`data.len() / n²` slices of `n × n`, layout of [`Slices::data`])
/// grouped by `Sb`: `rows[j][k]` is row `j` (`Sb = s_j`) of slice `k`. The builds hand
/// each group to one task, which computes that row of every slice: rows are independent
/// in every build's recurrence, so no task waits for another, and each entry is computed
/// by one thread with the same arithmetic whatever the thread count.
fn rows_by_sb(data: &mut [Rgba], n: usize) -> Vec<Vec<&mut [Rgba]>> {
    let mut rows: Vec<Vec<&mut [Rgba]>> = (0..n)
        .map(|_| Vec::with_capacity(data.len() / (n * n)))
        .collect();
    for (r, row) in data.chunks_mut(n).enumerate() {
        rows[r % n].push(row);
    }
    rows
}

/// [`Build::Direct`]: every entry by the closed form ([`Analytic`], which agrees with the
/// quadrature to ~1e-14), in parallel over the diagonals `j − i` of the `(Sf, Sb)` grid:
/// per diagonal the interior cells' weights once for all its entries, per entry its two
/// end pieces and the composition across thicknesses ([`Analytic::grid_diagonal`]; its
/// module documentation says where its bits are `integrate`'s).
fn direct(tf: &TransferFunction, g: Grid, ls: &[f64]) -> Vec<Rgba> {
    let n = g.n;
    let a = Analytic::new(tf);
    let s: Vec<f64> = (0..n).map(|i| grid_scalar(g.lo, g.hi, n, i)).collect();
    let mut data = table_vec(n * n * ls.len());
    let out = Disjoint::new(&mut data);
    // Bands of adjacent diagonals, written row by row (see `Analytic::grid_diagonals`).
    let d_max = n as isize - 1;
    let bands = ((2 * d_max + 1) as usize).div_ceil(DIAGONAL_BAND) as isize;
    (0..bands)
        .into_par_iter()
        .for_each_init(GridScratch::default, |sc, b| {
            let d0 = -d_max + b * DIAGONAL_BAND as isize;
            let d1 = (d0 + DIAGONAL_BAND as isize - 1).min(d_max);
            crate::simd::dispatch_fn(
                #[inline(always)]
                || {
                    a.grid_diagonals(&s, d0..=d1, ls, sc, |k, i, j, v| {
                        out.write((k * n + j) * n + i, v)
                    })
                },
            )
        });
    data
}

/// Diagonals per task of [`direct`]: a task writes this many adjacent entries of a row of
/// each slice at a time (8 cache lines of 32-byte entries; 8, 16 and 32 measured within
/// 10 % of each other, 16 best on the three hard TFs).
const DIAGONAL_BAND: usize = 16;

/// A table that parallel tasks write at disjoint indices (each entry `(k, i, j)` of
/// [`direct`] belongs to exactly one diagonal `j − i`, hence to one task).
struct Disjoint<'a> {
    ptr: *mut Rgba,
    len: usize,
    _data: std::marker::PhantomData<&'a mut [Rgba]>,
}

// SAFETY: `Disjoint` is only written through `write`, at indices that no two tasks share
// (see the type's documentation), so sharing it between threads is sharing disjoint
// `&mut` elements of one slice, which the borrow it holds keeps alive and exclusive.
#[allow(unsafe_code)]
unsafe impl Sync for Disjoint<'_> {}

impl<'a> Disjoint<'a> {
    fn new(data: &'a mut [Rgba]) -> Self {
        Disjoint {
            ptr: data.as_mut_ptr(),
            len: data.len(),
            _data: std::marker::PhantomData,
        }
    }

    /// Writes entry `idx`; a caller must be the only one to write `idx`.
    #[inline(always)]
    fn write(&self, idx: usize, v: Rgba) {
        assert!(idx < self.len, "table index {idx} out of {}", self.len);
        // SAFETY: in bounds (checked above), and no other task writes or reads `idx`
        // while the table is being built (`Disjoint`'s invariant).
        #[allow(unsafe_code)]
        unsafe {
            self.ptr.add(idx).write(v)
        }
    }
}

/// One directly computed plane of thickness `l`.
fn direct_plane(tf: &TransferFunction, g: Grid, l: f64, counts: &mut Counts) -> Vec<Rgba> {
    counts.exact_calls += g.n * g.n;
    direct(tf, g, &[l])
}

/// Linear interpolation of two entries.
#[inline(always)]
fn lerp(a: Rgba, b: Rgba, t: f64) -> Rgba {
    Rgba::new(
        a.r + (b.r - a.r) * t,
        a.g + (b.g - a.g) * t,
        a.b + (b.b - a.b) * t,
        a.a + (b.a - a.a) * t,
    )
}

/// `front ⊕ back` ([`Rgba::over`], inlined into the row loops).
#[inline(always)]
fn over(f: Rgba, b: Rgba) -> Rgba {
    let t = 1.0 - f.a;
    Rgba::new(f.r + t * b.r, f.g + t * b.g, f.b + t * b.b, f.a + t * b.a)
}

/// Row `j` of [`compose`]: `row[i]` from the plane `front` and row `j` of the back plane.
/// The loop of every composition build; branch-free but for the bounds checks, each
/// entry's four channels one f64 vector operation per step in the AVX2 version.
#[inline(always)]
fn compose_row(front: &[Rgba], back_row: &[Rgba], n: usize, frac: f64, j: usize, row: &mut [Rgba]) {
    let (front, back_row, row) = (&front[..n * n], &back_row[..n], &mut row[..n]);
    // Grid coordinates through i32 and f64 counters: `n` is far below 2³¹, and the
    // saturating `usize` ↔ `f64` conversions were a third of the loop's instructions.
    let top = n as i32 - 2;
    let fj = j as i32 as f64;
    let mut fi = 0.0;
    for (i, o) in row.iter_mut().enumerate() {
        let m = fi + frac * (fj - fi);
        fi += 1.0;
        // m ≥ 0, so the truncation is ⌊m⌋.
        let m0 = (m as i32).min(top);
        let t = m - m0 as f64;
        let m0 = m0 as usize;
        let f = lerp(front[m0 * n + i], front[(m0 + 1) * n + i], t);
        let b = lerp(back_row[m0], back_row[m0 + 1], t);
        *o = over(f, b);
    }
}

/// The generalised composition rule on the grid: `out` (thickness `la + lb`) from `front`
/// (thickness `la`) and `back` (thickness `lb`), with `frac = la / (la + lb)`.
///
/// Entry `(i, j)`: the split scalar is at grid coordinate `m = i + frac·(j − i)`; the front
/// part `front(s_i, s_m)` is interpolated linearly along `Sb` between the grid points either
/// side of `m`, the back part `back(s_m, s_j)` along `Sf`, and the result is
/// `front ⊕ back` (SPEC §1). Where `m` is a grid point (e.g. `frac = ½` and `i + j` even)
/// no interpolation happens and the composition is exact. Row `j` of the result needs
/// row `j` of `back` and all of `front`.
pub fn compose(front: &[Rgba], back: &[Rgba], n: usize, frac: f64, out: &mut [Rgba]) {
    assert!(
        n >= 2 && front.len() == n * n && back.len() == n * n && out.len() == n * n,
        "compose: planes must be n × n with n ≥ 2"
    );
    out.par_chunks_mut(n).enumerate().for_each(|(j, row)| {
        let back_row = &back[j * n..(j + 1) * n];
        crate::simd::dispatch_fn(
            #[inline(always)]
            || compose_row(front, back_row, n, frac, j, row),
        )
    });
}

/// One entry of [`thin_fraction`].
#[inline(always)]
fn thin_entry(e: Rgba, f: f64) -> Rgba {
    let a = if e.a < 1.0 {
        -((f * (-e.a).ln_1p()).exp_m1())
    } else {
        1.0
    };
    let s = if e.a > 0.0 { a / e.a } else { f };
    Rgba::new(e.r * s, e.g * s, e.b * s, a)
}

/// A slice of thickness `f·δ` (`0 ≤ f ≤ 1`) from the slice `base` of thickness `δ`: the
/// opacity exactly (`τ` is linear in `l` at fixed `Sf`, `Sb`, so
/// `1 − α_{fδ} = (1 − α_δ)^f`), the colour scaled by the same factor `α_{fδ}/α_δ`
/// (exact to first order in the optical depth: the opacity-weighted colour of a thin
/// segment does not depend on its length to that order).
pub fn thin_fraction(base: &[Rgba], f: f64) -> Vec<Rgba> {
    base.par_iter().map(|&e| thin_entry(e, f)).collect()
}

/// Fewest ladder steps (incremental) or doubling levels' worth of base slices (doubling)
/// below the thickest requested slice: the base slice is at most `max(ls)/16`, so that a
/// few thick requested slices (e.g. a polynomial fit's) are still built by the recurrence
/// from a thin slice rather than directly.
pub const MIN_LADDER_STEPS: usize = 16;

/// The ladder's base step: the thinnest positive thickness in `ls`, halved until it is at
/// most `max(ls)/MIN_LADDER_STEPS` (halving keeps every multiple of it a multiple), or
/// `None` when all are zero.
pub fn thinnest(ls: &[f64]) -> Option<f64> {
    let thin = ls.iter().copied().filter(|&l| l > 0.0).reduce(f64::min)?;
    let top = ls.iter().copied().fold(0.0, f64::max);
    let mut d = thin;
    while d * MIN_LADDER_STEPS as f64 > top * (1.0 + MULTIPLE_EPS) {
        d *= 0.5;
    }
    Some(d)
}

/// `l / δ` split into an integer part and a remainder in `[0, 1)`, treating values within
/// [`MULTIPLE_EPS`] of an integer as that integer.
pub fn split_multiple(l: f64, delta: f64) -> (u64, f64) {
    let q = l / delta;
    let r = q.round();
    if (q - r).abs() <= MULTIPLE_EPS * q.max(1.0) {
        (r as u64, 0.0)
    } else {
        (q.floor() as u64, q - q.floor())
    }
}

/// [`Build::Incremental`]: see the module documentation. Row `j` of ladder slice `k` needs
/// only row `j` of slice `k − 1` and the whole base slice, so each task runs the ladder for
/// one row ([`rows_by_sb`]), with no synchronisation between slices.
fn incremental(tf: &TransferFunction, g: Grid, ls: &[f64], counts: &mut Counts) -> Vec<Rgba> {
    let n = g.n;
    let n2 = n * n;
    let mut data = table_vec(n2 * ls.len());
    let Some(thin) = thinnest(ls) else {
        return data;
    };
    let top = ls.iter().copied().fold(0.0, f64::max);
    let mut delta = thin;
    let mut steps = split_multiple(top, delta).0 as usize + 1;
    if steps > INCREMENTAL_MAX_STEPS {
        delta = top / INCREMENTAL_MAX_STEPS as f64;
        steps = INCREMENTAL_MAX_STEPS;
    }
    let base = direct_plane(tf, g, delta, counts);
    // Requested slices in ascending order of their ladder position, with the ladder slice
    // each needs (its own multiple, or the one above it) and the fraction.
    let mut order: Vec<usize> = (0..ls.len()).filter(|&k| ls[k] > 0.0).collect();
    order.sort_by(|&a, &b| ls[a].total_cmp(&ls[b]));
    let plan: Vec<(usize, usize, f64)> = order
        .iter()
        .map(|&idx| {
            let (q, f) = split_multiple(ls[idx], delta);
            let k = if f == 0.0 { q as usize } else { q as usize + 1 };
            (idx, k, f)
        })
        .filter(|&(_, k, _)| k <= steps)
        .collect();
    // The ladder runs up to the last slice a request needs.
    let last = plan.iter().map(|p| p.1).max().unwrap_or(1);
    counts.blends += n2 * (last.max(1) - 1);
    let mut unwritten = vec![true; ls.len()];
    for p in &plan {
        unwritten[p.0] = false;
    }
    let base = &base;
    rows_by_sb(&mut data, n)
        .into_par_iter()
        .enumerate()
        .for_each(|(j, mut rows)| {
            // (A recycled buffer holds old values: every row is written or zeroed.)
            for (row, _) in rows.iter_mut().zip(&unwritten).filter(|(_, u)| **u) {
                row.fill(Rgba::ZERO);
            }
            let brow = &base[j * n..(j + 1) * n];
            let mut prev = vec![Rgba::ZERO; n]; // E_{k−1}, row j
            let mut cur = brow.to_vec(); // E_k, row j
            let mut scratch = vec![Rgba::ZERO; n];
            crate::simd::dispatch_fn(
                #[inline(always)]
                || {
                    let mut next = 0;
                    for k in 1..=last {
                        if k > 1 {
                            compose_row(base, &cur, n, 1.0 / k as f64, j, &mut scratch);
                            std::mem::swap(&mut prev, &mut cur);
                            std::mem::swap(&mut cur, &mut scratch);
                        }
                        while next < plan.len() && plan[next].1 <= k {
                            let (idx, _, f) = plan[next];
                            let out = &mut *rows[idx];
                            if f == 0.0 {
                                out.copy_from_slice(&cur);
                            } else if k == 1 {
                                for (o, e) in out.iter_mut().zip(brow) {
                                    *o = thin_entry(*e, f);
                                }
                            } else {
                                // Linear in l between the ladder slices k − 1 and k.
                                for ((o, a), b) in out.iter_mut().zip(&prev).zip(&cur) {
                                    *o = lerp(*a, *b, f);
                                }
                            }
                            next += 1;
                        }
                    }
                },
            )
        });
    data
}

/// [`Build::Doubling`]: see the module documentation.
///
/// The powers `P_m` are whole planes (each doubling reads all of the previous one), built
/// level by level in parallel over rows. A requested slice `q·δ (+ f·δ)` is the chain
/// `P_hi ⊕ (… ⊕ (P_lo ⊕ thin(f)))` over the binary digits of `q`, composed from the back;
/// its row `j` needs only row `j` of the partial result behind it, so each task builds
/// one row of every requested slice. The partial result after the digits of `q` below
/// and at `m` depends only on `q mod 2^{m+1}` and `f`, and slices share them: each is
/// composed once per row and reused (the same operations on the same values as composing
/// each slice's chain on its own, so the same bits, at about one composition per slice
/// instead of one per binary digit).
fn doubling(tf: &TransferFunction, g: Grid, ls: &[f64], counts: &mut Counts) -> Vec<Rgba> {
    let n = g.n;
    let n2 = n * n;
    let mut data = table_vec(n2 * ls.len());
    let Some(delta) = thinnest(ls) else {
        return data;
    };
    let top_q = ls
        .iter()
        .map(|&l| split_multiple(l, delta).0)
        .max()
        .unwrap_or(1);
    // P_m = E(2^m δ) for every bit that a requested multiple uses.
    let mut powers = vec![direct_plane(tf, g, delta, counts)];
    while (1u64 << powers.len()) <= top_q {
        let p = powers.last().expect("non-empty");
        let mut out = vec![Rgba::ZERO; n2];
        compose(p, p, n, 0.5, &mut out);
        counts.blends += n2;
        powers.push(out);
    }
    let requests: Vec<(usize, u64, f64)> = ls
        .iter()
        .enumerate()
        .filter(|(_, l)| **l > 0.0)
        .map(|(k, &l)| {
            let (q, f) = split_multiple(l, delta);
            (k, q, f)
        })
        .collect();
    let powers = &powers;
    let composed: usize = rows_by_sb(&mut data, n)
        .into_par_iter()
        .enumerate()
        .map_init(DoublingRow::default, |w, (j, mut rows)| {
            // (A recycled buffer holds old values: every row is written or zeroed.)
            for (row, _) in rows.iter_mut().zip(ls).filter(|(_, l)| **l <= 0.0) {
                row.fill(Rgba::ZERO);
            }
            w.clear();
            let mut composed = 0;
            crate::simd::dispatch_fn(
                #[inline(always)]
                || {
                    for &(k, q, f) in &requests {
                        let fb = f.to_bits();
                        // Accumulate from the back (remainder, then low bits) to the front
                        // (high bits).
                        let mut acc: Option<Part> = (f > 0.0).then(|| match w.memo.get(&(0, fb)) {
                            Some(&part) => part,
                            None => {
                                let p0 = &powers[0][j * n..(j + 1) * n];
                                let (part, out) = w.slot(n, f);
                                for (o, &e) in out.iter_mut().zip(p0) {
                                    *o = thin_entry(e, f);
                                }
                                w.memo.insert((0, fb), part);
                                part
                            }
                        });
                        for (m, p) in powers.iter().enumerate() {
                            if q & (1u64 << m) == 0 {
                                continue;
                            }
                            let key = (q & (u64::MAX >> (63 - m)), fb);
                            if let Some(&part) = w.memo.get(&key) {
                                acc = Some(part);
                                continue;
                            }
                            let len = (1u64 << m) as f64;
                            let part = match acc {
                                // The power's own row: nothing to compose or copy.
                                None => Part::Power(m),
                                Some(back) => {
                                    let blen = w.len(back);
                                    let (part, back, out) =
                                        w.slot_behind(n, len + blen, back, powers, j);
                                    compose_row(p, back, n, len / (len + blen), j, out);
                                    composed += 1;
                                    part
                                }
                            };
                            w.memo.insert(key, part);
                            acc = Some(part);
                        }
                        match acc {
                            Some(part) => rows[k].copy_from_slice(w.row(part, powers, j, n)),
                            None => rows[k].fill(Rgba::ZERO),
                        }
                    }
                },
            );
            composed
        })
        .sum();
    counts.blends += composed * n;
    data
}

/// A partial result of [`doubling`]'s row chains: a power's own row, or a composed row in
/// [`DoublingRow::arena`].
#[derive(Clone, Copy, Debug)]
enum Part {
    Power(usize),
    Slot(usize),
}

/// One task's working memory for [`doubling`]'s rows, reused from row to row (before, a
/// `Vec` per partial result and SipHash keys were a sixth of the build's instructions).
#[derive(Default)]
struct DoublingRow {
    /// Composed rows, `n` entries per slot.
    arena: Vec<Rgba>,
    /// Each slot's length in units of δ.
    lens: Vec<f64>,
    /// Partial results by (q mod 2^{m+1}, f bits), or (0, f bits) for the remainder alone.
    memo: std::collections::HashMap<(u64, u64), Part, foldhash::fast::FixedState>,
}

impl DoublingRow {
    /// Forgets the previous row's partial results; the arena keeps its slots, which the
    /// next row overwrites (zeroing them again cost as much as the compositions).
    fn clear(&mut self) {
        self.lens.clear();
        self.memo.clear();
    }

    /// Index of a new slot of length `len`.
    fn push_slot(&mut self, n: usize, len: f64) -> usize {
        let s = self.lens.len();
        self.lens.push(len);
        if self.arena.len() < (s + 1) * n {
            self.arena.resize((s + 1) * n, Rgba::ZERO);
        }
        s
    }

    /// Length of a partial result in units of δ.
    fn len(&self, part: Part) -> f64 {
        match part {
            Part::Power(m) => (1u64 << m) as f64,
            Part::Slot(s) => self.lens[s],
        }
    }

    /// The entries of a partial result (row `j` of the plane, for a power).
    fn row<'a>(&'a self, part: Part, powers: &'a [Vec<Rgba>], j: usize, n: usize) -> &'a [Rgba] {
        part_row(part, &self.arena, powers, j, n)
    }

    /// A new slot of length `len` (its entries to be written).
    fn slot(&mut self, n: usize, len: f64) -> (Part, &mut [Rgba]) {
        let s = self.push_slot(n, len);
        (Part::Slot(s), &mut self.arena[s * n..(s + 1) * n])
    }

    /// A new slot of length `len` and the entries of `back` (an earlier partial result).
    fn slot_behind<'a>(
        &'a mut self,
        n: usize,
        len: f64,
        back: Part,
        powers: &'a [Vec<Rgba>],
        j: usize,
    ) -> (Part, &'a [Rgba], &'a mut [Rgba]) {
        let s = self.push_slot(n, len);
        let (old, out) = self.arena.split_at_mut(s * n);
        (
            Part::Slot(s),
            part_row(back, old, powers, j, n),
            &mut out[..n],
        )
    }
}

/// The entries of a partial result: row `j` of a power's plane, or a slot of `arena`.
fn part_row<'a>(
    part: Part,
    arena: &'a [Rgba],
    powers: &'a [Vec<Rgba>],
    j: usize,
    n: usize,
) -> &'a [Rgba] {
    match part {
        Part::Power(m) => &powers[m][j * n..(j + 1) * n],
        Part::Slot(s) => &arena[s * n..(s + 1) * n],
    }
}

/// Inputs of [`hw_slices`].
struct HwArgs<'a> {
    n: usize,
    ls: &'a [f64],
    steps: usize,
    rho: &'a [f64],
    kappa: &'a [[f64; 3]],
    group: usize,
}

/// One blend pass over a framebuffer row: `dst ← round(src + (1 − α_src)·dst)`, the
/// sources of texel `i` at `slab[q0 + i·di]`.
#[inline]
fn blend_pass<R: Fn(f32) -> f32>(
    fb: &mut [[f32; 4]],
    slab: &[[f32; 4]],
    q0: usize,
    di: usize,
    round: &R,
) {
    for (i, dst) in fb.iter_mut().enumerate() {
        let s = slab[q0 + i * di];
        let t = 1.0 - s[3];
        *dst = [
            round(s[0] + t * dst[0]),
            round(s[1] + t * dst[1]),
            round(s[2] + t * dst[2]),
            round(s[3] + t * dst[3]),
        ];
    }
}

/// The blend loops of [`hw_blend`] with the framebuffer's rounding `round`.
fn hw_slices<R: Fn(f32) -> f32 + Sync>(a: &HwArgs<'_>, round: R, data: &mut [Rgba]) {
    let (n, steps) = (a.n, a.steps);
    let two_n = 2 * steps;
    let n2 = n * n;
    let mut slab = vec![[0f32; 4]; a.rho.len()];
    for (k, &l) in a.ls.iter().enumerate() {
        let h = l / steps as f64;
        // The slab "texture": RGBA of a slab of length h at each sample scalar.
        slab.par_iter_mut().enumerate().for_each(|(q, s)| {
            let al = round(-((-h * a.rho[q]).exp_m1()) as f32);
            let c = a.kappa[q];
            *s = [
                round(al * c[0] as f32),
                round(al * c[1] as f32),
                round(al * c[2] as f32),
                al,
            ];
        });
        let slab = &slab;
        let round = &round;
        data[k * n2..(k + 1) * n2]
            .par_chunks_mut(n)
            .enumerate()
            .for_each_init(
                || vec![[0f32; 4]; n],
                |fb, (j, row)| {
                    // One framebuffer row; each blend pass covers the whole row (as a
                    // full-screen quad would), which also keeps the passes' rounding chains
                    // independent across texels for the CPU.
                    fb.fill([0.0; 4]);
                    // Back to front: the slab drawn last is the front one (m = 0). The
                    // framebuffer write (and its rounding) happens after every `group`
                    // blends and after the last.
                    for m in (0..steps).rev() {
                        let (di, q0) = (two_n - 2 * m - 1, j * (2 * m + 1));
                        if (steps - m) % a.group == 0 || m == 0 {
                            blend_pass(fb, slab, q0, di, round);
                        } else {
                            blend_pass(fb, slab, q0, di, &|v: f32| v);
                        }
                    }
                    for (o, d) in row.iter_mut().zip(fb.iter()) {
                        *o = Rgba::from_f32(*d);
                    }
                },
            );
    }
}

/// The paper's hardware build, emulated (see the module documentation): every slice of
/// `ls` composed back to front from `steps` thin slabs by blending, every slab value and
/// every blend result rounded to `precision` as a framebuffer of that format would
/// ([`Precision::F32`]: a float framebuffer, f32 arithmetic and no rounding beyond it).
///
/// The TF is sampled exactly (no 1D texture resolution limit) at every slab midpoint: on
/// the grid, slab `m` of entry `(i, j)` has its midpoint at `q·Δs/(2N)` with the integer
/// `q = i·(2N − 2m − 1) + j·(2m + 1)`, so `2N(n − 1) + 1` samples cover every slab.
pub fn hw_blend(
    tf: &TransferFunction,
    n: usize,
    ls: &[f64],
    steps: usize,
    precision: Precision,
) -> Result<Vec<Rgba>, TableError> {
    hw_blend_grouped(tf, n, ls, steps, precision, 1)
}

/// [`hw_blend`] with the framebuffer written (and rounded) only after every `group`
/// blends, the blends in between kept in f32 registers: the slides' 12-bit scheme, "4
/// blending operations in one step" in the pixel shader (claim 9; `group = 4`). The slab
/// sources are still rounded to `precision` (they are texels). `group = 1` is [`hw_blend`].
pub fn hw_blend_grouped(
    tf: &TransferFunction,
    n: usize,
    ls: &[f64],
    steps: usize,
    precision: Precision,
    group: usize,
) -> Result<Vec<Rgba>, TableError> {
    if group == 0 {
        return Err(TableError::BadOption(
            "blends per framebuffer write must be at least 1".to_string(),
        ));
    }
    if steps == 0 || steps > MAX_BLEND_STEPS {
        return Err(TableError::BadOption(format!(
            "--blend-steps {steps} is out of range; use 1 to {MAX_BLEND_STEPS}"
        )));
    }
    if n < 2 {
        return Err(TableError::BadOption(format!(
            "table size {n} is too small; use at least 2 texels per axis"
        )));
    }
    let (lo, hi) = tf.domain();
    let two_n = 2 * steps;
    let samples = two_n * (n - 1) + 1;
    if samples > MAX_HW_SAMPLES {
        return Err(TableError::BadOption(format!(
            "--blend-steps {steps} with {n} texels per axis needs {samples} TF samples \
             (at most {MAX_HW_SAMPLES}); use fewer blend steps or a smaller table"
        )));
    }
    let ds = (hi - lo) / (samples - 1) as f64;
    let rho: Vec<f64> = (0..samples)
        .map(|q| tf.extinction_at(lo + q as f64 * ds))
        .collect();
    let kappa: Vec<[f64; 3]> = (0..samples)
        .map(|q| tf.color_at(lo + q as f64 * ds))
        .collect();
    let mut data = vec![Rgba::ZERO; n * n * ls.len()];
    let args = HwArgs {
        n,
        ls,
        steps,
        rho: &rho,
        kappa: &kappa,
        group,
    };
    // One monomorphised blend loop per format, so the rounding is not a branch per blend.
    match precision {
        Precision::F32 => hw_slices(&args, |v| v, &mut data),
        Precision::F16 => hw_slices(&args, |v| round_value(v, Precision::F16), &mut data),
        p => {
            let lv = super::precision::unorm_levels(p).expect("unorm format");
            // Round to nearest (ties to even, as a float-to-unorm conversion may) by the
            // 2^23 trick: `f32::round` is a libm call on baseline x86-64 and made this loop
            // 2× slower. Differs from `round_value` (ties away from zero) only at exact ties.
            const MAGIC: f32 = 8_388_608.0;
            hw_slices(
                &args,
                move |v| ((v.clamp(0.0, 1.0) * lv + MAGIC) - MAGIC) / lv,
                &mut data,
            )
        }
    }
    Ok(data)
}
