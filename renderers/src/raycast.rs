//! The reference ray caster (SPEC §4, issue 4): one ray per pixel centre, walked cell to
//! cell through face adjacency, every segment integrated by a [`SegmentMethod`] in f64 and
//! composited front to back in f64.
//!
//! # How a ray is traced
//!
//! 1. **Camera space.** Every point is transformed once into the camera's frame
//!    `(u, v, w)` = components along `right`, `up` and `forward` from the eye. Rays are the
//!    lines `(u, v) = (u₀, v₀)` (orthographic) or `t·(x, y, 1)` (perspective).
//! 2. **Edge tests (Plücker).** Whether a ray passes a triangle, and where, is decided by
//!    the signed value `s(a, b)` of the ray against each directed edge `a → b` (the
//!    permuted inner product of the two lines; for orthographic rays a 2D cross product).
//!    `s(b, a) = −s(a, b)` holds *exactly* in floating point, and both tetrahedra that share
//!    a face evaluate the same edges on the same camera-space points, so the decisions of
//!    neighbouring cells agree bit for bit: a ray cannot slip between two cells, or between
//!    a boundary face and its coincident twin (the blunt fin's collapsed cells). An exact
//!    zero is resolved by a fixed symbolic perturbation of the ray (lexicographic order of
//!    the edge's end points for orthographic rays, of the edge's moment for perspective
//!    ones), which is again antisymmetric. The exit point's barycentric coordinates on the
//!    exit face are the three edge values over their sum, from which the exit depth and
//!    the (linear) scalar there follow.
//! 3. **Entry faces.** The boundary faces are binned into a screen-space grid of
//!    [`TILE`]×[`TILE`]-pixel tiles by their projected bounding boxes (faces that contain no
//!    pixel centre are dropped; under perspective, faces that reach behind the eye plane
//!    are tested by every ray). A ray tests the faces of its tile with the same edge tests,
//!    keeps entries (front-facing) and exits (back-facing) sorted by depth, and starts at the
//!    first entry in front of the eye (or, when the eye is inside the mesh, at the last entry
//!    behind it, integrating only the part in front).
//! 4. **Walk.** In each cell the exit face is the one of the three other faces that the ray
//!    passes; where rounding makes no face (or two) pass, the face with the largest smallest
//!    edge value is taken and the step is counted as *recovered*. The entry face's edges
//!    passed in the cell before, so the three edges through the new vertex tell the
//!    candidates apart (in AVX registers where the CPU has AVX2, the same bits); the chosen
//!    face's entry edge is not evaluated again but carried from the cell before with its
//!    value ([`Carry`]), three edge tests per cell instead of six, with the six-edge
//!    decision as the fallback and the same bits ([`exit`]). At a boundary face the ray
//!    leaves the mesh; it re-enters at the next entry face whose depth is not less than the
//!    exit's (minus [`REENTRY_TOL_REL`] of the mesh diagonal), which handles non-convex
//!    meshes, cavities and the faces opened by excluded zero-volume cells alike.
//! 5. **Integration.** The walk collects a ray's segments `(Sf, Sb, l)` in batches
//!    ([`RAY_BATCH`]; the first batches of a ray shorter, see [`RAY_BATCH_FIRST`]), each
//!    integrated in one call of [`SegmentMethod::integrate_batch_f64`] (`analytic`'s staged
//!    batch in f64, bit for bit its per-segment `integrate`) and composited front to back in
//!    ray order, a batch at the end of each walk before the re-entry is looked for.
//! 6. **Termination.** A ray stops early only when its transmittance falls below
//!    [`TERMINATION_TRANSMITTANCE`], tested after each segment as it is composited; the
//!    cells its last batch walked beyond that segment are not counted. A walk longer than
//!    [`MAX_WALK_STEPS`] cells is *stuck*: it is counted, and the ray resumes at the next
//!    entry face beyond its current depth.
//!
//! Rows are traced in parallel (rayon), each compiled for AVX2 + FMA where the CPU has them
//! ([`fits::simd::dispatch_fn`]; Rust contracts no multiply-add, so the same bits); each
//! pixel depends on nothing but its own ray, so the image is bit-identical for any thread
//! count.
//!
//! **Speed** (issue 10; callgrind instructions of `ptbench reference` on the blunt fin under
//! VTK's camera at 320×240 with `--threads 1`, 2.50 M segments): the ray caster's
//! `render` took 2.71 G instructions, about half the walk (its Plücker tests ~40 % of that)
//! and half `analytic`'s per-segment `integrate` (~530 per segment: the thin-piece series and
//! `1 − e^{−τ}` Taylor sums, the knot counts, composition). Four edge tests per cell took
//! it to 2.56 G, the batched f64 integration (thin pieces' series four wide, closed form
//! only on the pieces that need it) to 2.36 G, the rows in AVX2 and the batch's opacities
//! in one vectorised loop to 2.15 G (walk ~1.13 G, a third of it the Plücker tests;
//! `analytic` ~1.02 G); the image stayed bit-identical at every step. Issue 10, goal 4
//! (same measure, `render` 2.170 G before): the f64 batch counts knots from the previous
//! segment's count (consecutive segments share an end scalar) and runs its series and
//! opacity loops to whole vectors (no scalar remainders): 2.128 G; boundary faces in 4×4
//! tiles (1.46 M → 0.73 M face tests) whose test takes the third edge only where the first
//! two agree: 1.933 G; the last edge test and the exit point specialised per (entry face,
//! candidate), so every edge index is a constant and the values stay in registers (~63
//! instructions fewer per cell): 1.775 G; the batch's length, accumulator and counts in
//! locals: 1.764 G (rows 1.725 G: walk and per-ray work 0.835 G, 334 per cell, was 442;
//! `analytic` 0.889 G, 356 per segment, was 410). Every image bit-identical. Later (rows'
//! own instructions 820 M, 328 per cell, `render` 1.728 G): the entry edge carried from the
//! cell before ([`Carry`]), 317 per cell; the walk's reads unchecked, 305; the three edges
//! through the new vertex in AVX registers with the candidate from a table of their signs
//! ([`Fast`]), 275; the exit point's barycentric sum in AVX registers, 266 (`render`
//! 1.577 G). Every image bit-identical.

use crate::camera::{Camera, Projection};
use crate::image::Image;
use crate::mesh::{BOUNDARY, FACES, Mesh};
use fits::{Method, MethodVisitor, Rgba, SegmentMethod};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// A ray stops early once its remaining transmittance is below this (its pixel can change
/// by at most this much more, well below f32 resolution near 1 and the 1e-6 image
/// tolerances).
pub const TERMINATION_TRANSMITTANCE: f64 = 1e-9;

/// Most cells one walk (from one entry face to the boundary) may cross before the ray
/// counts as stuck. A straight line crosses a few cells per grid layer: 100,000 is far
/// beyond any mesh here (a regular grid would need ~10¹³ cells to need it), so only a
/// cycle reaches it.
pub const MAX_WALK_STEPS: u32 = 100_000;

/// After leaving through a boundary face at depth `t`, an entry face counts as the
/// re-entry if its depth is at least `t − REENTRY_TOL_REL · diagonal`. Coincident faces (a
/// zero-volume cell removed between two cells) give depths equal to rounding (~1e-16
/// relative); 1e-9 of the mesh size is far above that and far below any real gap.
pub const REENTRY_TOL_REL: f64 = 1e-9;

/// Side of the square screen tiles that bin the boundary faces, in pixels.
pub const TILE: usize = 4;

/// Margin, in pixels, by which a projected boundary face's bounding box is grown when it
/// is binned, so that rounding in the projection cannot drop a face that a ray hits
/// (projection and ray generation agree to ~1e-12 pixel).
const BIN_MARGIN_PX: f64 = 1e-6;

/// What the tracing found, summed over all rays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RaycastStats {
    /// Rays cast (one per pixel).
    pub rays: u64,
    /// Rays that met the mesh (coverage 1).
    pub covered: u64,
    /// Rays stopped because their transmittance fell below [`TERMINATION_TRANSMITTANCE`].
    pub terminated: u64,
    /// Rays with a walk that exceeded [`MAX_WALK_STEPS`] (they resume at the next entry).
    pub stuck: u64,
    /// Re-entries: walks after a ray's first (it left the mesh and came back).
    pub reentries: u64,
    /// Rays that re-entered at least once.
    pub reentered_rays: u64,
    /// Cells crossed, over all rays.
    pub steps: u64,
    /// Segments of positive length integrated.
    pub segments: u64,
    /// Steps where rounding left no single exit face and the best one was taken.
    pub recovered: u64,
    /// Segments whose integral was not finite (skipped; should be zero).
    pub non_finite: u64,
    /// Boundary faces tested against rays.
    pub face_tests: u64,
}

impl RaycastStats {
    fn add(&mut self, o: &RaycastStats) {
        self.rays += o.rays;
        self.covered += o.covered;
        self.terminated += o.terminated;
        self.stuck += o.stuck;
        self.reentries += o.reentries;
        self.reentered_rays += o.reentered_rays;
        self.steps += o.steps;
        self.segments += o.segments;
        self.recovered += o.recovered;
        self.non_finite += o.non_finite;
        self.face_tests += o.face_tests;
    }
}

/// A rendered reference image with its counts and timings.
#[derive(Clone, Debug)]
pub struct RaycastOutput {
    /// Premultiplied RGBA with coverage (1 where the ray met the mesh).
    pub image: Image,
    /// Counts.
    pub stats: RaycastStats,
    /// Camera-space transform and boundary-face binning.
    pub setup: Duration,
    /// Tracing all rays.
    pub trace: Duration,
    /// Boundary faces binned (not counting those that contain no pixel centre).
    pub binned_faces: usize,
    /// Boundary faces tested by every ray (perspective faces reaching behind the eye).
    pub global_faces: usize,
}

/// The limits of a render; [`Default`] gives the reference's: [`MAX_WALK_STEPS`] and
/// [`TERMINATION_TRANSMITTANCE`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RaycastOptions {
    /// Most cells one walk may cross before the ray counts as stuck.
    pub max_walk_steps: u32,
    /// A ray stops once its transmittance is below this.
    pub termination: f64,
}

impl Default for RaycastOptions {
    fn default() -> Self {
        RaycastOptions {
            max_walk_steps: MAX_WALK_STEPS,
            termination: TERMINATION_TRANSMITTANCE,
        }
    }
}

/// Ray-casts `mesh` (its active scalar, mapped by the method's TF) with `camera`,
/// integrating every segment with `method` (the reference uses `analytic` or `exact`).
pub fn render(mesh: &Mesh, camera: &Camera, method: &Method) -> RaycastOutput {
    render_opts(mesh, camera, method, &RaycastOptions::default())
}

/// [`render`] with other limits (tests use a tiny step cap to exercise stuck rays).
pub fn render_opts(
    mesh: &Mesh,
    camera: &Camera,
    method: &Method,
    opts: &RaycastOptions,
) -> RaycastOutput {
    struct V<'a>(&'a Mesh, &'a Camera, &'a RaycastOptions);
    impl MethodVisitor for V<'_> {
        type Output = RaycastOutput;
        fn visit<M: SegmentMethod>(self, m: &M) -> RaycastOutput {
            render_with(self.0, self.1, m, self.2)
        }
    }
    method.visit(V(mesh, camera, opts))
}

/// [`render_opts`] for a concrete segment method (monomorphised inner loop).
pub fn render_with<M: SegmentMethod>(
    mesh: &Mesh,
    camera: &Camera,
    method: &M,
    opts: &RaycastOptions,
) -> RaycastOutput {
    match camera.projection {
        Projection::Orthographic { .. } => run::<M, Ortho>(mesh, camera, method, opts),
        Projection::Perspective { .. } => run::<M, Persp>(mesh, camera, method, opts),
    }
}

/// A camera-space point: `(u, v, w)` and the scalar.
type Pt = [f64; 4];

/// How a kind of ray evaluates edges and depths.
trait Frame: Copy + Send + Sync {
    /// Per-ray constants.
    type Ray: Copy;
    /// The ray through continuous pixel position `(x, y)`.
    fn ray(cam: &Camera, x: f64, y: f64) -> Self::Ray;
    /// `s(a, b)` and whether the directed edge `a → b` counts as positive (ties broken by
    /// a fixed perturbation; `pass(a, b)` and `pass(b, a)` are complementary unless the edge
    /// is parallel to the ray).
    fn edge(r: &Self::Ray, a: &Pt, b: &Pt) -> (f64, bool, bool);
    /// `s(a, b[k])` for the three points `b` (the three edges through a cell's new vertex),
    /// with the operations of [`Frame::edge`], so the same bits; in AVX registers where `V`
    /// (only where the CPU has AVX2, see [`trace`]). Also: bit `k` set where `s(a, b[k])` is
    /// positive, and whether every one is positive or negative (none zero or NaN: then
    /// [`Frame::edge`]'s flags are the signs).
    fn edges_from<const V: bool>(r: &Self::Ray, a: &Pt, b: [&Pt; 3]) -> ([f64; 3], u32, bool);
    /// Depth along the ray of the camera-space point `p` that lies on it.
    fn depth(r: &Self::Ray, p: [f64; 3]) -> f64;
}

/// [`Frame::edges_from`]'s signs of the values `s`.
#[inline(always)]
fn signs(s: [f64; 3]) -> ([f64; 3], u32, bool) {
    let pos = [s[0] > 0.0, s[1] > 0.0, s[2] > 0.0];
    let neg = [s[0] < 0.0, s[1] < 0.0, s[2] < 0.0];
    let bits = pos[0] as u32 | (pos[1] as u32) << 1 | (pos[2] as u32) << 2;
    let ok = (pos[0] | neg[0]) & (pos[1] | neg[1]) & (pos[2] | neg[2]);
    (s, bits, ok)
}

#[derive(Clone, Copy)]
struct Ortho;

#[derive(Clone, Copy)]
struct Persp;

#[inline(always)]
fn lex_less2(a: &Pt, b: &Pt) -> bool {
    a[0] < b[0] || (a[0] == b[0] && a[1] < b[1])
}

impl Frame for Ortho {
    type Ray = (f64, f64);
    fn ray(cam: &Camera, x: f64, y: f64) -> (f64, f64) {
        let r = cam.ray_at(x, y);
        let q = r.origin - cam.eye;
        (q.dot(cam.right), q.dot(cam.up))
    }
    #[inline(always)]
    fn edge(r: &(f64, f64), a: &Pt, b: &Pt) -> (f64, bool, bool) {
        let (au, av) = (a[0] - r.0, a[1] - r.1);
        let (bu, bv) = (b[0] - r.0, b[1] - r.1);
        // forward · (a' × b') in the left-handed (right, up, forward) basis.
        let s = av * bu - au * bv;
        if s != 0.0 {
            (s, s > 0.0, s < 0.0)
        } else {
            // Perturbing the ray origin by (ε², −ε) gives sign(s) = lex sign of b − a.
            (0.0, lex_less2(a, b), lex_less2(b, a))
        }
    }
    #[inline(always)]
    fn edges_from<const V: bool>(r: &(f64, f64), a: &Pt, b: [&Pt; 3]) -> ([f64; 3], u32, bool) {
        signs(b.map(|b| Self::edge(r, a, b).0))
    }
    #[inline(always)]
    fn depth(_: &(f64, f64), p: [f64; 3]) -> f64 {
        p[2]
    }
}

/// Perspective ray: direction in camera space and its inverse length.
#[derive(Clone, Copy)]
struct PRay {
    d: [f64; 3],
    inv_len: f64,
}

/// Whether the first non-zero component of `c` is negative.
#[inline(always)]
fn lex_neg(c: [f64; 3]) -> bool {
    if c[0] != 0.0 {
        c[0] < 0.0
    } else if c[1] != 0.0 {
        c[1] < 0.0
    } else {
        c[2] < 0.0
    }
}

impl Frame for Persp {
    type Ray = PRay;
    fn ray(cam: &Camera, x: f64, y: f64) -> PRay {
        let r = cam.ray_at(x, y);
        let d = [
            r.dir.dot(cam.right),
            r.dir.dot(cam.up),
            r.dir.dot(cam.forward),
        ];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        PRay {
            d,
            inv_len: 1.0 / len,
        }
    }
    #[inline(always)]
    fn edge(r: &PRay, a: &Pt, b: &Pt) -> (f64, bool, bool) {
        let c = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        let s = -(c[0] * r.d[0] + c[1] * r.d[1] + c[2] * r.d[2]);
        if s != 0.0 {
            (s, s > 0.0, s < 0.0)
        } else {
            // Perturbing the direction by (ε, ε², ε³) gives sign(s) = lex sign of −c.
            let n = [-c[0], -c[1], -c[2]];
            (0.0, lex_neg(c), lex_neg(n))
        }
    }
    #[inline(always)]
    fn edges_from<const V: bool>(r: &PRay, a: &Pt, b: [&Pt; 3]) -> ([f64; 3], u32, bool) {
        #[cfg(target_arch = "x86_64")]
        if V {
            return persp_edges_avx(r, a, b);
        }
        signs(b.map(|b| Self::edge(r, a, b).0))
    }
    #[inline(always)]
    fn depth(r: &PRay, p: [f64; 3]) -> f64 {
        (p[0] * r.d[0] + p[1] * r.d[1] + p[2] * r.d[2]) * r.inv_len
    }
}

/// [`Persp::edges_from`] in AVX registers: the three points transposed into lanes (the
/// fourth lane repeats the third), then [`Persp::edge`]'s products, differences and sums in
/// the same order, lane by lane (no fused multiply-add), so the same bits.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn persp_edges_avx(r: &PRay, a: &Pt, b: [&Pt; 3]) -> ([f64; 3], u32, bool) {
    use std::arch::x86_64::*;
    // SAFETY: called only with `V`, which `trace` is given only where the CPU has AVX2 (and
    // so AVX); each `Pt` is four contiguous f64 (unaligned loads are allowed); the store
    // writes the four f64 of `out`.
    #[allow(unsafe_code)]
    unsafe {
        let pa = _mm256_loadu_pd(b[0].as_ptr());
        let pb = _mm256_loadu_pd(b[1].as_ptr());
        let pc = _mm256_loadu_pd(b[2].as_ptr());
        let t0 = _mm256_unpacklo_pd(pa, pb); // ua ub wa wb
        let t1 = _mm256_unpackhi_pd(pa, pb); // va vb sa sb
        let t2 = _mm256_unpacklo_pd(pc, pc); // uc uc wc wc
        let t3 = _mm256_unpackhi_pd(pc, pc); // vc vc sc sc
        let x = _mm256_permute2f128_pd::<0x20>(t0, t2);
        let y = _mm256_permute2f128_pd::<0x20>(t1, t3);
        let z = _mm256_permute2f128_pd::<0x31>(t0, t2);
        let (a0, a1, a2) = (
            _mm256_set1_pd(a[0]),
            _mm256_set1_pd(a[1]),
            _mm256_set1_pd(a[2]),
        );
        let c0 = _mm256_sub_pd(_mm256_mul_pd(a1, z), _mm256_mul_pd(a2, y));
        let c1 = _mm256_sub_pd(_mm256_mul_pd(a2, x), _mm256_mul_pd(a0, z));
        let c2 = _mm256_sub_pd(_mm256_mul_pd(a0, y), _mm256_mul_pd(a1, x));
        let sum = _mm256_add_pd(
            _mm256_add_pd(
                _mm256_mul_pd(c0, _mm256_set1_pd(r.d[0])),
                _mm256_mul_pd(c1, _mm256_set1_pd(r.d[1])),
            ),
            _mm256_mul_pd(c2, _mm256_set1_pd(r.d[2])),
        );
        let s = _mm256_xor_pd(sum, _mm256_set1_pd(-0.0));
        let zero = _mm256_setzero_pd();
        let pos = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(s, zero)) as u32 & 7;
        // Ordered and not equal: neither zero nor NaN.
        let nz = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NEQ_OQ>(s, zero)) as u32 & 7;
        let mut out = [0.0f64; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), s);
        ([out[0], out[1], out[2]], pos, nz == 7)
    }
}

/// The six edges of a tetrahedron as vertex-slot pairs `(i, j)`, `i < j`.
const EDGE_SLOTS: [[usize; 2]; 6] = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]];

/// For face `f` (outward order `FACES[f] = [x0, x1, x2]`) and its directed edges
/// `x0→x1, x1→x2, x2→x0`: the index into [`EDGE_SLOTS`] and whether the direction is
/// reversed against it.
const FACE_EDGES: [[(usize, bool); 3]; 4] = face_edges();

const fn edge_index(i: usize, j: usize) -> (usize, bool) {
    let (a, b, rev) = if i < j { (i, j, false) } else { (j, i, true) };
    let mut k = 0;
    while k < 6 {
        if EDGE_SLOTS[k][0] == a && EDGE_SLOTS[k][1] == b {
            return (k, rev);
        }
        k += 1;
    }
    panic!("not an edge")
}

const fn face_edges() -> [[(usize, bool); 3]; 4] {
    let mut out = [[(0, false); 3]; 4];
    let mut f = 0;
    while f < 4 {
        let v = FACES[f];
        out[f][0] = edge_index(v[0], v[1]);
        out[f][1] = edge_index(v[1], v[2]);
        out[f][2] = edge_index(v[2], v[0]);
        f += 1;
    }
    out
}

/// One boundary face as the binning stores it.
#[derive(Clone, Copy)]
struct BFace {
    /// Outward-ordered points.
    v: [u32; 3],
    /// The tetrahedron it bounds.
    tet: u32,
    /// Which of its faces.
    face: u8,
}

/// A boundary face met by a ray.
#[derive(Clone, Copy, Debug)]
struct Hit {
    t: f64,
    s: f64,
    face: u32,
    entry: bool,
}

/// One tetrahedron as the walk reads it, in one half cache line: its points, and across
/// each face `k` the neighbour `n << 2 | face of n that faces back` (or [`BOUNDARY`]; a
/// [`Mesh`] has fewer than 2³⁰ tetrahedra, so no neighbour encodes to it).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Topo {
    v: [u32; 4],
    n: [u32; 4],
}

/// Everything the rays share. Every point index in `topo` and `faces` is below
/// `pts.len()`, every tetrahedron index (`faces`' and `topo`'s neighbours) below
/// `topo.len()`: [`run`] checks both as it builds them, and the walk reads them unchecked
/// ([`Shared::pt`], [`Shared::cell`]).
struct Shared<'a, M> {
    cam: &'a Camera,
    pts: Vec<Pt>,
    topo: Vec<Topo>,
    faces: Vec<BFace>,
    tile_start: Vec<u32>,
    tile_faces: Vec<u32>,
    global: Vec<u32>,
    tiles_x: usize,
    reentry_tol: f64,
    max_steps: u32,
    termination: f64,
    method: &'a M,
}

impl<M> Shared<'_, M> {
    /// Point `id` of `topo` or `faces`, without the bounds check (six a cell).
    #[inline(always)]
    fn pt(&self, id: u32) -> &Pt {
        debug_assert!((id as usize) < self.pts.len());
        // SAFETY: `id` is a point of `topo` or `faces`, below `pts.len()` (see `Shared`).
        #[allow(unsafe_code)]
        unsafe {
            self.pts.get_unchecked(id as usize)
        }
    }

    /// Tetrahedron `tet` of `faces` or a `topo` neighbour, without the bounds check.
    #[inline(always)]
    fn cell(&self, tet: u32) -> &Topo {
        debug_assert!((tet as usize) < self.topo.len());
        // SAFETY: `tet` is a tetrahedron of `faces` or a neighbour in `topo`, below
        // `topo.len()` (see `Shared`).
        #[allow(unsafe_code)]
        unsafe {
            self.topo.get_unchecked(tet as usize)
        }
    }
}

fn run<M: SegmentMethod, F: Frame>(
    mesh: &Mesh,
    cam: &Camera,
    method: &M,
    opts: &RaycastOptions,
) -> RaycastOutput {
    let t0 = Instant::now();
    let (w, h) = (cam.width as usize, cam.height as usize);
    let scal = mesh.scalar();
    let pts: Vec<Pt> = mesh
        .positions()
        .par_iter()
        .zip(scal.par_iter())
        .map(|(p, &s)| {
            let q = glam::DVec3::from_array(*p) - cam.eye;
            [q.dot(cam.right), q.dot(cam.up), q.dot(cam.forward), s]
        })
        .collect();
    let faces: Vec<BFace> = mesh
        .boundary_faces()
        .iter()
        .map(|b| BFace {
            v: mesh.face(b.tet as usize, b.face as usize),
            tet: b.tet,
            face: b.face,
        })
        .collect();
    let tiles_x = w.div_ceil(TILE);
    let tiles_y = h.div_ceil(TILE);
    // Pixel-centre index ranges of each face (or global).
    let mut global = Vec::new();
    let mut ranges: Vec<(u32, [usize; 4])> = Vec::with_capacity(faces.len());
    for (k, f) in faces.iter().enumerate() {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut behind = false;
        for &v in &f.v {
            match cam.project(glam::DVec3::from_array(mesh.positions()[v as usize])) {
                Some((x, y, depth))
                    if depth > 0.0 || matches!(cam.projection, Projection::Orthographic { .. }) =>
                {
                    lo = [lo[0].min(x), lo[1].min(y)];
                    hi = [hi[0].max(x), hi[1].max(y)];
                }
                _ => behind = true,
            }
        }
        if behind {
            global.push(k as u32);
            continue;
        }
        // Pixel i has its centre at i + 0.5.
        let i0 = (lo[0] - BIN_MARGIN_PX - 0.5).ceil().max(0.0);
        let i1 = (hi[0] + BIN_MARGIN_PX - 0.5).floor().min(w as f64 - 1.0);
        let j0 = (lo[1] - BIN_MARGIN_PX - 0.5).ceil().max(0.0);
        let j1 = (hi[1] + BIN_MARGIN_PX - 0.5).floor().min(h as f64 - 1.0);
        if !(i0 <= i1 && j0 <= j1) {
            continue;
        }
        let r = [
            i0 as usize / TILE,
            i1 as usize / TILE,
            j0 as usize / TILE,
            j1 as usize / TILE,
        ];
        ranges.push((k as u32, r));
    }
    let mut count = vec![0u32; tiles_x * tiles_y + 1];
    for (_, r) in &ranges {
        for ty in r[2]..=r[3] {
            for tx in r[0]..=r[1] {
                count[ty * tiles_x + tx + 1] += 1;
            }
        }
    }
    for k in 1..count.len() {
        count[k] += count[k - 1];
    }
    let tile_start = count.clone();
    let mut fill = count;
    let mut tile_faces = vec![0u32; *tile_start.last().unwrap_or(&0) as usize];
    for (k, r) in &ranges {
        for ty in r[2]..=r[3] {
            for tx in r[0]..=r[1] {
                let slot = &mut fill[ty * tiles_x + tx];
                tile_faces[*slot as usize] = *k;
                *slot += 1;
            }
        }
    }
    let binned_faces = ranges.len();
    let global_faces = global.len();
    let nbrs = mesh.neighbors();
    // The indices the walk reads unchecked (`Shared`): points below `pts.len()` here,
    // neighbours by `nbrs[x]`, the boundary faces' cells and points by `mesh.face` and the
    // binning's `positions()[v]` above.
    let npts = pts.len();
    let topo: Vec<Topo> = mesh
        .tets()
        .par_iter()
        .zip(nbrs.par_iter())
        .enumerate()
        .map(|(t, (&v, nb))| {
            assert!(
                v.iter().all(|&i| (i as usize) < npts),
                "point index out of range"
            );
            Topo {
                v,
                n: nb.map(|x| {
                    if x == BOUNDARY {
                        BOUNDARY
                    } else {
                        let back = nbrs[x as usize].iter().position(|&y| y as usize == t);
                        x << 2 | back.unwrap_or(0) as u32
                    }
                }),
            }
        })
        .collect();
    let scene = Shared {
        cam,
        pts,
        topo,
        faces,
        tile_start,
        tile_faces,
        global,
        tiles_x,
        reentry_tol: REENTRY_TOL_REL * mesh.bounds().diagonal().max(f64::MIN_POSITIVE),
        max_steps: opts.max_walk_steps.max(1),
        termination: opts.termination,
        method,
    };
    let setup = t0.elapsed();

    let t1 = Instant::now();
    let avx = fits::simd::avx2_fma();
    let mut data = vec![[0.0f32; 4]; w * h];
    let mut cov = vec![0.0f32; w * h];
    let stats = data
        .par_chunks_mut(w)
        .zip(cov.par_chunks_mut(w))
        .enumerate()
        .map(|(j, (row, crow))| {
            let mut st = RaycastStats::default();
            let mut hits: Vec<Hit> = Vec::with_capacity(64);
            let mut batch = SegmentBatch::boxed();
            fits::simd::dispatch_fn(
                #[inline(always)]
                || {
                    // The edges in AVX registers only where the CPU has AVX2 (the
                    // baseline copy of this closure runs only where it does not).
                    if avx {
                        for i in 0..w {
                            let (px, c) =
                                trace::<M, F, true>(&scene, i, j, &mut hits, &mut batch, &mut st);
                            row[i] = px;
                            crow[i] = c;
                        }
                    } else {
                        for i in 0..w {
                            let (px, c) =
                                trace::<M, F, false>(&scene, i, j, &mut hits, &mut batch, &mut st);
                            row[i] = px;
                            crow[i] = c;
                        }
                    }
                },
            );
            st
        })
        .reduce(RaycastStats::default, |mut a, b| {
            a.add(&b);
            a
        });
    let trace = t1.elapsed();
    RaycastOutput {
        image: Image {
            width: w,
            height: h,
            data,
            coverage: Some(cov),
        },
        stats,
        setup,
        trace,
        binned_faces,
        global_faces,
    }
}

/// Tests boundary face `k` against the ray; pushes a hit when the ray passes it.
#[inline(always)]
fn test_face<F: Frame, M>(sc: &Shared<'_, M>, r: &F::Ray, k: u32, hits: &mut Vec<Hit>) {
    let f = &sc.faces[k as usize];
    let p = [sc.pt(f.v[0]), sc.pt(f.v[1]), sc.pt(f.v[2])];
    // The third edge only where the first two agree (most faces of a tile miss the ray):
    // the same decision as testing all three.
    let e0 = F::edge(r, p[0], p[1]);
    let e1 = F::edge(r, p[1], p[2]);
    let (fwd, rev) = (e0.1 && e1.1, e0.2 && e1.2);
    if !(fwd || rev) {
        return;
    }
    let e = [e0, e1, F::edge(r, p[2], p[0])];
    let sign = if fwd && e[2].1 {
        1.0
    } else if rev && e[2].2 {
        -1.0
    } else {
        return;
    };
    // Weight of the vertex opposite each edge.
    let l = [
        (sign * e[1].0).max(0.0),
        (sign * e[2].0).max(0.0),
        (sign * e[0].0).max(0.0),
    ];
    let (x, s) = bary(l, p);
    hits.push(Hit {
        t: F::depth(r, x),
        s,
        face: k,
        entry: sign < 0.0,
    });
}

/// The point and scalar with (unnormalised, non-negative) barycentric weights `l` on the
/// triangle `p`; `None`-like fallback (the centroid) when all weights vanish.
#[inline(always)]
fn bary(l: [f64; 3], p: [&Pt; 3]) -> ([f64; 3], f64) {
    let sum = l[0] + l[1] + l[2];
    let l = if sum > 0.0 {
        let inv = 1.0 / sum;
        [l[0] * inv, l[1] * inv, l[2] * inv]
    } else {
        [1.0 / 3.0; 3]
    };
    let x = [
        l[0] * p[0][0] + l[1] * p[1][0] + l[2] * p[2][0],
        l[0] * p[0][1] + l[1] * p[1][1] + l[2] * p[2][1],
        l[0] * p[0][2] + l[1] * p[1][2] + l[2] * p[2][2],
    ];
    (x, l[0] * p[0][3] + l[1] * p[1][3] + l[2] * p[2][3])
}

/// [`bary`], in AVX registers where `V` (only where the CPU has AVX2, see [`trace`]): the
/// weights times the points' four f64 (coordinates and scalar) as lanes, summed in
/// [`bary`]'s order, so the same bits.
#[inline(always)]
fn bary_at<const V: bool>(l: [f64; 3], p: [&Pt; 3]) -> ([f64; 3], f64) {
    #[cfg(target_arch = "x86_64")]
    if V {
        use std::arch::x86_64::*;
        let sum = l[0] + l[1] + l[2];
        let l = if sum > 0.0 {
            let inv = 1.0 / sum;
            [l[0] * inv, l[1] * inv, l[2] * inv]
        } else {
            [1.0 / 3.0; 3]
        };
        // SAFETY: only with `V`, which `trace` is given only where the CPU has AVX2; each
        // `Pt` is four contiguous f64 (unaligned loads are allowed); the store writes the
        // four f64 of `out`.
        #[allow(unsafe_code)]
        unsafe {
            let term =
                |k: usize| _mm256_mul_pd(_mm256_set1_pd(l[k]), _mm256_loadu_pd(p[k].as_ptr()));
            let q = _mm256_add_pd(_mm256_add_pd(term(0), term(1)), term(2));
            let mut out = [0.0f64; 4];
            _mm256_storeu_pd(out.as_mut_ptr(), q);
            return ([out[0], out[1], out[2]], out[3]);
        }
    }
    bary(l, p)
}

/// Front-to-back accumulation along one ray.
#[derive(Clone, Copy)]
struct Acc {
    c: [f64; 3],
    trans: f64,
}

/// Traces pixel `(i, j)`: its premultiplied RGBA and coverage.
#[inline(always)]
fn trace<M: SegmentMethod, F: Frame, const V: bool>(
    sc: &Shared<'_, M>,
    i: usize,
    j: usize,
    hits: &mut Vec<Hit>,
    batch: &mut SegmentBatch,
    st: &mut RaycastStats,
) -> ([f32; 4], f32) {
    st.rays += 1;
    hits.clear();
    let tile = (j / TILE) * sc.tiles_x + i / TILE;
    let list = &sc.tile_faces[sc.tile_start[tile] as usize..sc.tile_start[tile + 1] as usize];
    if list.is_empty() && sc.global.is_empty() {
        // No face to meet (most uncovered pixels): not even the ray is needed.
        return ([0.0; 4], 0.0);
    }
    let r = F::ray(sc.cam, i as f64 + 0.5, j as f64 + 0.5);
    for &k in list.iter().chain(sc.global.iter()) {
        test_face::<F, M>(sc, &r, k, hits);
    }
    st.face_tests += (list.len() + sc.global.len()) as u64;
    if !hits.iter().any(|h| h.entry) {
        return ([0.0; 4], 0.0);
    }
    // Insertion sort by depth (exits before entries at equal depth): lists are short.
    for a in 1..hits.len() {
        let mut b = a;
        while b > 0 && key(&hits[b - 1]) > key(&hits[b]) {
            hits.swap(b - 1, b);
            b -= 1;
        }
    }
    // Where to start: the last entry behind the eye if the eye is inside the mesh, else the
    // first entry in front of it.
    let first_front = hits.iter().position(|h| h.t >= 0.0).unwrap_or(hits.len());
    let mut cur = match first_front.checked_sub(1).map(|k| hits[k]) {
        Some(h) if h.entry => first_front - 1,
        _ => match hits[first_front..].iter().position(|h| h.entry) {
            Some(k) => first_front + k,
            None => return ([0.0; 4], 0.0),
        },
    };
    let mut acc = Acc {
        c: [0.0; 3],
        trans: 1.0,
    };
    let mut runs = 0u64;
    let mut stuck = false;
    let mut terminated = false;
    // Steps and recovered steps of this ray; a batch that terminates the ray resets them
    // to their values at its terminating segment.
    let (mut steps_ray, mut recovered_ray) = (0u32, 0u32);
    // The batch's length and capacity in locals (registers), not reloaded and stored
    // through `batch` every cell.
    let mut len = 0usize;
    let mut cap = RAY_BATCH_FIRST;
    'runs: loop {
        runs += 1;
        let h = hits[cur];
        let bf = sc.faces[h.face as usize];
        let mut tet = bf.tet;
        let mut f_in = bf.face as usize;
        let mut t_in = h.t;
        let mut s_in = h.s;
        // The run's step limit on the ray's count (one counter a cell, not two): the run's
        // own count `steps_ray − start` reaches `max_steps` where `steps_ray` reaches it.
        let limit = steps_ray.saturating_add(sc.max_steps);
        let mut carry = Carry::NONE;
        let (t_out_run, stuck_run) = loop {
            // A recovered step (flag false) is counted where the flag can be false
            // (`exit_all`, `exit_slow`), not on the fast paths' merged result.
            let (g, t_out, s_out, _) = exit::<F, M, V>(
                sc,
                &r,
                tet as usize,
                f_in,
                t_in,
                s_in,
                &mut carry,
                &mut recovered_ray,
            );
            steps_ray += 1;
            // Clip to the part in front of the ray origin.
            if t_out > 0.0 {
                let (t0, s0) = if t_in >= 0.0 {
                    (t_in, s_in)
                } else {
                    let f = -t_in / (t_out - t_in);
                    (0.0, s_in + f * (s_out - s_in))
                };
                let l = t_out - t0;
                if l > 0.0 {
                    batch.put(len, [s0, s_out, l], steps_ray, recovered_ray);
                    len += 1;
                    if len == cap
                        && let Some(at) =
                            batch.flush(&mut len, &mut cap, sc.method, &mut acc, sc.termination, st)
                    {
                        (steps_ray, recovered_ray) = at;
                        terminated = true;
                        break 'runs;
                    }
                }
            }
            let nb = sc.cell(tet).n[g & 3];
            if nb == BOUNDARY {
                break (t_out, false);
            }
            f_in = (nb & 3) as usize;
            tet = nb >> 2;
            t_in = t_out;
            s_in = s_out;
            if steps_ray >= limit {
                break (t_out, true);
            }
        };
        // The run's segments before its end decides anything (a ray that terminates in
        // them never got stuck or re-entered).
        if let Some(at) = batch.flush(&mut len, &mut cap, sc.method, &mut acc, sc.termination, st) {
            (steps_ray, recovered_ray) = at;
            terminated = true;
            break 'runs;
        }
        stuck |= stuck_run;
        let min_t = if stuck {
            t_out_run + sc.reentry_tol
        } else {
            t_out_run - sc.reentry_tol
        };
        match hits[cur + 1..].iter().position(|h| h.entry && h.t >= min_t) {
            Some(k) => cur = cur + 1 + k,
            None => break,
        }
    }
    st.steps += steps_ray as u64;
    st.recovered += recovered_ray as u64;
    st.covered += 1;
    if runs > 1 {
        st.reentries += runs - 1;
        st.reentered_rays += 1;
    }
    st.stuck += stuck as u64;
    st.terminated += terminated as u64;
    (
        [
            acc.c[0] as f32,
            acc.c[1] as f32,
            acc.c[2] as f32,
            (1.0 - acc.trans) as f32,
        ],
        1.0,
    )
}

/// Most segments a ray integrates in one call of
/// [`SegmentMethod::integrate_batch_f64`].
pub const RAY_BATCH: usize = 64;

/// Segments of a ray's first batch; each further batch is twice as long, up to
/// [`RAY_BATCH`], so a ray that terminates early walks fewer than this many cells beyond
/// its end, or at most as many again as it needed to get there (and never more than
/// [`RAY_BATCH`] − 1). 32, not 8 (issue 10, goal 4): fewer calls for the blunt fin's
/// ~83-cell rays (`integrate_batch_f64` 899.5 M → 872.9 M instructions at 320×240), the
/// same bits (the batch gives `integrate`'s bits however a ray is split into batches).
const RAY_BATCH_FIRST: usize = 32;

/// A ray's segments waiting to be integrated (one per thread, reused for every ray): the
/// walk pushes them, [`SegmentBatch::flush`] integrates them in one call and composites
/// them in ray order with the termination test after each, as the per-segment loop did.
struct SegmentBatch {
    segs: [[f64; 3]; RAY_BATCH],
    /// The ray's step and recovered-step counts after each segment's step.
    counts: [(u32, u32); RAY_BATCH],
    out: [Rgba; RAY_BATCH],
}

impl SegmentBatch {
    fn boxed() -> Box<Self> {
        Box::new(SegmentBatch {
            segs: [[0.0; 3]; RAY_BATCH],
            counts: [(0, 0); RAY_BATCH],
            out: [Rgba::ZERO; RAY_BATCH],
        })
    }

    /// Stores segment `[sf, sb, l]` at index `n` (the batch's length, kept by the caller
    /// with its capacity: a ray starts with length 0 and capacity [`RAY_BATCH_FIRST`], and
    /// flushes once the length reaches the capacity) with the ray's counts after its step.
    #[inline(always)]
    fn put(&mut self, n: usize, seg: [f64; 3], steps: u32, recovered: u32) {
        debug_assert!(n < RAY_BATCH);
        // SAFETY: `n` is below the capacity (the caller flushes when it reaches it), which
        // is at most `RAY_BATCH` (`flush` doubles it up to that), the arrays' length.
        #[allow(unsafe_code)]
        unsafe {
            *self.segs.get_unchecked_mut(n) = seg;
            *self.counts.get_unchecked_mut(n) = (steps, recovered);
        }
    }

    /// Integrates the `len` waiting segments and composites them behind `acc` in order,
    /// counting segments and non-finite ones; at the first that takes the transmittance
    /// below `termination`, stops and returns the ray's counts after that segment's step.
    /// Empties the batch (`len` 0) and, where it held any, doubles `cap` up to
    /// [`RAY_BATCH`].
    #[inline(always)]
    fn flush<M: SegmentMethod>(
        &mut self,
        len: &mut usize,
        cap: &mut usize,
        method: &M,
        acc: &mut Acc,
        termination: f64,
        st: &mut RaycastStats,
    ) -> Option<(u32, u32)> {
        let n = *len;
        if n == 0 {
            return None;
        }
        *len = 0;
        *cap = (2 * *cap).min(RAY_BATCH);
        method.integrate_batch_f64(&self.segs[..n], &mut self.out[..n]);
        // The accumulator and the count in locals (registers) while compositing.
        let mut a = *acc;
        let mut bad = 0;
        let mut stop = None;
        for k in 0..n {
            let seg = self.out[k];
            if seg.is_finite() {
                composite(&mut a, seg);
            } else {
                bad += 1;
            }
            if a.trans < termination {
                stop = Some(k);
                break;
            }
        }
        let done = stop.map_or(n, |k| k + 1);
        st.segments += (done - bad) as u64;
        st.non_finite += bad as u64;
        *acc = a;
        stop.map(|k| self.counts[k])
    }
}

#[inline(always)]
fn key(h: &Hit) -> (f64, bool) {
    (h.t, h.entry)
}

/// `acc` in front, `seg` behind (SPEC §1), with the transmittance kept as a product.
#[inline(always)]
fn composite(acc: &mut Acc, seg: Rgba) {
    acc.c[0] += acc.trans * seg.r;
    acc.c[1] += acc.trans * seg.g;
    acc.c[2] += acc.trans * seg.b;
    acc.trans *= 1.0 - seg.a;
}

/// The exit of the ray from tetrahedron `tet` entered through face `f_in` at depth `t_in`
/// with scalar `s_in`: exit face, depth (never less than `t_in`), scalar, and whether
/// exactly one face passed the edge tests.
///
/// The ray came in through face `f_in`, whose three edges the previous cell (or the
/// boundary-face test) found passing, and each of them is shared by one candidate exit face
/// in the direction that passes again. So the candidates are told apart by the three edges
/// through the new vertex `f_in` alone ([`exit_from`]); only the chosen face's entry edge is
/// evaluated, for its barycentric weight, and checked. Where that check fails, or the three
/// edges leave no single candidate (rounding, an edge through the eye, a recovered step
/// before), [`exit_all`] decides from all six edges as before. Either way the result is
/// the six-edge decision's, bit for bit: the same edge values on the same points, and a
/// candidate that passes all three of its edges passes the two tested here.
///
/// The three edges through `f_in` are evaluated together ([`Frame::edges_from`]); where
/// none is zero their signs pick the candidate from a table ([`Fast`]), else they are
/// evaluated one by one with their tie-breaks ([`exit_slow`]). The entry edge itself is
/// not evaluated again where the cell before left its value in `carry` ([`Carry`]);
/// `carry` is then set to this cell's exit face.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn exit<F: Frame, M, const V: bool>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    f_in: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    match f_in {
        0 => exit_from::<0, F, M, V>(sc, r, tet, t_in, s_in, carry, rec),
        1 => exit_from::<1, F, M, V>(sc, r, tet, t_in, s_in, carry, rec),
        2 => exit_from::<2, F, M, V>(sc, r, tet, t_in, s_in, carry, rec),
        _ => exit_from::<3, F, M, V>(sc, r, tet, t_in, s_in, carry, rec),
    }
}

/// What one cell's exit leaves for the next (which the ray enters through that face): the
/// exit face's points (their indices) and, for each, the directed value of the face's edge
/// opposite it (its barycentric weight before clamping).
///
/// The next cell sees the face's edges in the same direction: each is shared with one of
/// its candidate faces, which runs it opposite to the entry face, and the entry face runs
/// opposite to this exit face (both cells positively oriented, no fold: [`Mesh`]'s
/// invariants). So the candidate's entry edge has the carried value, bit for bit (the same
/// points, and `s(b, a) = −s(a, b)` exactly); where it is positive the edge passes, as its
/// own evaluation would say. A weight that is not positive (zero: the tie-break and the
/// sign of zero are the evaluation's; [`Carry::NONE`]) is evaluated again instead.
#[derive(Clone, Copy)]
struct Carry {
    ids: [u32; 3],
    w: [f64; 3],
}

impl Carry {
    /// Nothing carried (a walk's first cell): every weight zero.
    const NONE: Carry = Carry {
        ids: [0; 3],
        w: [0.0; 3],
    };

    /// The carried weight of point `id`, a point of the face the cell was entered through
    /// (the third where it is neither of the first two; zero for [`Carry::NONE`]).
    #[inline(always)]
    fn weight(&self, id: u32) -> f64 {
        if self.ids[0] == id {
            self.w[0]
        } else if self.ids[1] == id {
            self.w[1]
        } else {
            self.w[2]
        }
    }
}

/// The points of tetrahedron `tet`, by vertex slot.
#[cfg(test)]
fn tet_points<'s, M>(sc: &'s Shared<'_, M>, tet: usize) -> [&'s Pt; 4] {
    points(sc, &sc.topo[tet].v)
}

/// The points `tv` (a tetrahedron's, by vertex slot).
#[inline(always)]
fn points<'s, M>(sc: &'s Shared<'_, M>, tv: &[u32; 4]) -> [&'s Pt; 4] {
    [sc.pt(tv[0]), sc.pt(tv[1]), sc.pt(tv[2]), sc.pt(tv[3])]
}

/// Edge `k` of [`EDGE_SLOTS`] into the directed values and pass flags (index `2k` forward,
/// `2k + 1` reversed).
#[inline(always)]
fn eval_edge<F: Frame>(
    r: &F::Ray,
    p: &[&Pt; 4],
    k: usize,
    val: &mut [f64; 12],
    pass: &mut [bool; 12],
) {
    let [a, b] = EDGE_SLOTS[k];
    let (s, pf, pr) = F::edge(r, p[a], p[b]);
    val[2 * k] = s;
    val[2 * k + 1] = -s;
    pass[2 * k] = pf;
    pass[2 * k + 1] = pr;
}

/// [`exit`] for entry face `N` (a constant, so every table lookup folds): the three edges
/// through vertex `N`, then the chosen face's entry edge; [`exit_all`] where these do not
/// settle it.
#[inline(always)]
fn exit_from<const N: usize, F: Frame, M, const V: bool>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    let tv = sc.cell(tet as u32).v;
    let p = points(sc, &tv);
    let o = FAST[N].others;
    let (s, bits, signed) = F::edges_from::<V>(r, p[N], [p[o[0]], p[o[1]], p[o[2]]]);
    if signed {
        return match FAST[N].mask[bits as usize & 7] {
            1 => exit_fast::<N, 0, F, M, V>(sc, r, &tv, &p, s, tet, t_in, s_in, carry, rec),
            2 => exit_fast::<N, 1, F, M, V>(sc, r, &tv, &p, s, tet, t_in, s_in, carry, rec),
            4 => exit_fast::<N, 2, F, M, V>(sc, r, &tv, &p, s, tet, t_in, s_in, carry, rec),
            _ => exit_all::<F, M>(sc, r, tet, N, t_in, s_in, carry, rec),
        };
    }
    exit_slow::<N, F, M>(sc, r, tet, t_in, s_in, carry, rec)
}

/// [`exit_from`] where one of the three edges through vertex `N` is zero: each evaluated
/// with its tie-break ([`Frame::edge`]), then as [`exit_fast`].
///
/// Out of line as [`exit_slow_out`], which returns the depth and scalar in registers and
/// the face and flag through `go` (a returned `(usize, f64, f64, bool)` goes through
/// memory, and with it every fast path's result: ~5 instructions a cell).
#[inline(always)]
fn exit_slow<const N: usize, F: Frame, M>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    counted(rec, |go| {
        exit_slow_out::<N, F, M>(sc, r, tet, t_in, s_in, carry, go)
    })
}

/// The result of an out-of-line exit body `out` (depth and scalar returned, face and flag
/// through its argument) as `(face, depth, scalar, flag)`, a failed decision counted in
/// `rec`: the wrapper of [`exit_slow`] and [`exit_all`].
#[inline(always)]
fn counted(
    rec: &mut u32,
    out: impl FnOnce(&mut (usize, bool)) -> (f64, f64),
) -> (usize, f64, f64, bool) {
    let mut go = (0, false);
    let (t, s) = out(&mut go);
    *rec += !go.1 as u32;
    (go.0, t, s, go.1)
}

/// [`exit_slow`]'s body, out of line: depth and scalar returned, face and flag in `go`.
/// The cell's points are read again here rather than passed by reference (which kept
/// them in memory on the fast path too: ~8 instructions a cell).
#[inline(never)]
fn exit_slow_out<const N: usize, F: Frame, M>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    go: &mut (usize, bool),
) -> (f64, f64) {
    let tv = sc.cell(tet as u32).v;
    let p = points(sc, &tv);
    // Counted by `exit_slow` from the flag (`go`), not here.
    let mut uncounted = 0;
    let (g, t, s, ok) =
        exit_slow_in::<N, F, M>(sc, r, &tv, &p, tet, t_in, s_in, carry, &mut uncounted);
    *go = (g, ok);
    (t, s)
}

/// [`exit_slow`]'s decision.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn exit_slow_in<const N: usize, F: Frame, M>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tv: &[u32; 4],
    p: &[&Pt; 4],
    tet: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    let plan = &PLANS[N];
    let mut val = [0.0f64; 12];
    let mut pass = [false; 12];
    for &k in &plan.through {
        eval_edge::<F>(r, p, k, &mut val, &mut pass);
    }
    let mut mask = 0u32;
    for c in 0..3 {
        let d = plan.own[c];
        mask |= ((pass[d[0]] & pass[d[1]]) as u32) << c;
    }
    // One candidate left: its own copy of the rest, where every edge index is a constant
    // (so the edge values stay in registers instead of an indexed array on the stack).
    match mask {
        1 => exit_via::<N, 0, F, M, false>(sc, r, tv, p, val, pass, tet, t_in, s_in, carry, rec),
        2 => exit_via::<N, 1, F, M, false>(sc, r, tv, p, val, pass, tet, t_in, s_in, carry, rec),
        4 => exit_via::<N, 2, F, M, false>(sc, r, tv, p, val, pass, tet, t_in, s_in, carry, rec),
        _ => exit_all::<F, M>(sc, r, tet, N, t_in, s_in, carry, rec),
    }
}

/// [`exit_from`] once the three edges through vertex `N` (values `s` of `N → x` for the
/// points `x` of [`Fast::others`], none zero) left candidate `C` alone: its two edges
/// through `N` from `s` (`s(x, N) = −s(N, x)` exactly), then as [`exit_via`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn exit_fast<const N: usize, const C: usize, F: Frame, M, const V: bool>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tv: &[u32; 4],
    p: &[&Pt; 4],
    s: [f64; 3],
    tet: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    let mut val = [0.0f64; 12];
    for &(d, lane, neg) in &FAST[N].own[C] {
        val[d] = if neg { -s[lane] } else { s[lane] };
    }
    let pass = [false; 12];
    exit_via::<N, C, F, M, V>(sc, r, tv, p, val, pass, tet, t_in, s_in, carry, rec)
}

/// [`exit_from`] once the three edges through vertex `N` left candidate `C` alone: its
/// entry edge (carried from the cell before where it can be, see [`Carry`], else evaluated
/// and checked), then the exit point ([`exit_all`] where the check fails).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn exit_via<const N: usize, const C: usize, F: Frame, M, const V: bool>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tv: &[u32; 4],
    p: &[&Pt; 4],
    mut val: [f64; 12],
    mut pass: [bool; 12],
    tet: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    let g = CANDIDATES[N][C];
    let e = PLANS[N].entry[C];
    // The entry edge is the entry face's edge opposite point `g` (the candidate lacks it).
    let w = carry.weight(tv[g]);
    if w > 0.0 {
        val[e] = w;
        return exit_point::<F, V>(r, tv, p, &val, g, t_in, s_in, true, carry);
    }
    eval_edge::<F>(r, p, e / 2, &mut val, &mut pass);
    if pass[e] {
        return exit_point::<F, V>(r, tv, p, &val, g, t_in, s_in, true, carry);
    }
    exit_all::<F, M>(sc, r, tet, N, t_in, s_in, carry, rec)
}

/// [`exit`] from all six edges: the face whose three edges pass, or where rounding leaves
/// none (or two), [`best_face`]. Out of line as [`exit_all_out`] (see [`exit_slow`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn exit_all<F: Frame, M>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    f_in: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    rec: &mut u32,
) -> (usize, f64, f64, bool) {
    counted(rec, |go| {
        exit_all_out::<F, M>(sc, r, tet, f_in, t_in, s_in, carry, go)
    })
}

/// [`exit_all`]'s body, out of line: depth and scalar returned, face and flag in `go`.
#[cold]
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn exit_all_out<F: Frame, M>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    f_in: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
    go: &mut (usize, bool),
) -> (f64, f64) {
    let (g, t, s, ok) = exit_all_in::<F, M>(sc, r, tet, f_in, t_in, s_in, carry);
    *go = (g, ok);
    (t, s)
}

/// [`exit_all`]'s decision.
#[inline(always)]
fn exit_all_in<F: Frame, M>(
    sc: &Shared<'_, M>,
    r: &F::Ray,
    tet: usize,
    f_in: usize,
    t_in: f64,
    s_in: f64,
    carry: &mut Carry,
) -> (usize, f64, f64, bool) {
    let tv = sc.cell(tet as u32).v;
    let p = points(sc, &tv);
    // Directed edge values and pass flags: index 2k is EDGE_SLOTS[k] forward, 2k+1 reversed.
    let mut val = [0.0f64; 12];
    let mut pass = [false; 12];
    for k in 0..6 {
        eval_edge::<F>(r, &p, k, &mut val, &mut pass);
    }
    let mut mask = 0u32;
    for (c, &g) in CANDIDATES[f_in].iter().enumerate() {
        let d = DIRECTED[g];
        mask |= ((pass[d[0]] & pass[d[1]] & pass[d[2]]) as u32) << c;
    }
    let ok = mask.count_ones() == 1;
    let g = if ok {
        CANDIDATES[f_in][mask.trailing_zeros() as usize]
    } else {
        best_face(&val, f_in)
    };
    exit_point::<F, false>(r, &tv, &p, &val, g, t_in, s_in, ok, carry)
}

/// Where the ray leaves through face `g`: its barycentric weights are the face's directed
/// edge values (each the weight of the vertex opposite it), clamped at 0; the depth is
/// never less than `t_in`, and where every weight vanishes the entry point is kept. The
/// face and its weights go into `carry` for the next cell.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn exit_point<F: Frame, const V: bool>(
    r: &F::Ray,
    tv: &[u32; 4],
    p: &[&Pt; 4],
    val: &[f64; 12],
    g: usize,
    t_in: f64,
    s_in: f64,
    ok: bool,
    carry: &mut Carry,
) -> (usize, f64, f64, bool) {
    let d = DIRECTED[g];
    let fv = FACES[g];
    // Weight of the vertex opposite each directed edge of the face.
    let w = [val[d[1]], val[d[2]], val[d[0]]];
    *carry = Carry {
        ids: [tv[fv[0]], tv[fv[1]], tv[fv[2]]],
        w,
    };
    let l = [w[0].max(0.0), w[1].max(0.0), w[2].max(0.0)];
    let sum = l[0] + l[1] + l[2];
    if sum > 0.0 {
        let q = [p[fv[0]], p[fv[1]], p[fv[2]]];
        let (x, s) = bary_at::<V>(l, q);
        let t = F::depth(r, x);
        (g, t.max(t_in), s, ok)
    } else {
        (g, t_in, s_in, ok)
    }
}

/// What [`exit_from`] evaluates for entry face `n` (see [`exit`]).
struct EntryPlan {
    /// The [`EDGE_SLOTS`] through vertex `n`.
    through: [usize; 3],
    /// For each candidate `CANDIDATES[n][c]`, its two directed edges through `n` (indices
    /// into the 12 directed values).
    own: [[usize; 2]; 3],
    /// For each candidate, its directed edge on face `n` (the entry edge).
    entry: [usize; 3],
}

/// [`EntryPlan`] per entry face.
const PLANS: [EntryPlan; 4] = plans();

const fn plans() -> [EntryPlan; 4] {
    let mut out = [const {
        EntryPlan {
            through: [0; 3],
            own: [[0; 2]; 3],
            entry: [0; 3],
        }
    }; 4];
    let mut n = 0;
    while n < 4 {
        let mut m = 0;
        let mut k = 0;
        while k < 6 {
            if EDGE_SLOTS[k][0] == n || EDGE_SLOTS[k][1] == n {
                out[n].through[m] = k;
                m += 1;
            }
            k += 1;
        }
        let mut c = 0;
        while c < 3 {
            let g = CANDIDATES[n][c];
            let mut m = 0;
            let mut j = 0;
            while j < 3 {
                let d = DIRECTED[g][j];
                let [a, b] = EDGE_SLOTS[d / 2];
                if a == n || b == n {
                    out[n].own[c][m] = d;
                    m += 1;
                } else {
                    out[n].entry[c] = d;
                }
                j += 1;
            }
            c += 1;
        }
        n += 1;
    }
    out
}

/// The fast path of [`exit_from`] for entry face `n`.
struct Fast {
    /// The vertex slots other than `n`, ascending (so `CANDIDATES[n][c]` is `others[c]`).
    others: [usize; 3],
    /// By the signs of `s(n, others[k])` (bit `k` set where positive, none zero): the
    /// candidates (bit `c` for `CANDIDATES[n][c]`) whose two edges through `n` pass.
    mask: [u32; 8],
    /// For each candidate, its two directed edges through `n`: index into the 12 directed
    /// values, the lane `k` of `others[k]`, and whether the value is `−s(n, others[k])`.
    own: [[(usize, usize, bool); 2]; 3],
}

/// [`Fast`] per entry face.
const FAST: [Fast; 4] = fast();

const fn fast() -> [Fast; 4] {
    let mut out = [const {
        Fast {
            others: [0; 3],
            mask: [0; 8],
            own: [[(0, 0, false); 2]; 3],
        }
    }; 4];
    let mut n = 0;
    while n < 4 {
        let mut m = 0;
        let mut v = 0;
        while v < 4 {
            if v != n {
                out[n].others[m] = v;
                m += 1;
            }
            v += 1;
        }
        // Per candidate: which lanes its edges read, and the sign each needs to pass.
        let mut care = [0usize; 3];
        let mut want = [0usize; 3];
        let mut c = 0;
        while c < 3 {
            let g = CANDIDATES[n][c];
            assert!(g == out[n].others[c]);
            let mut m = 0;
            let mut j = 0;
            while j < 3 {
                let d = DIRECTED[g][j];
                let [a, b] = EDGE_SLOTS[d / 2];
                let (from, to) = if d % 2 == 1 { (b, a) } else { (a, b) };
                if from == n || to == n {
                    let x = if from == n { to } else { from };
                    let mut lane = 0;
                    while out[n].others[lane] != x {
                        lane += 1;
                    }
                    // n → x passes where s(n, x) > 0; x → n where s(x, n) = −s(n, x) > 0.
                    out[n].own[c][m] = (d, lane, to == n);
                    care[c] |= 1 << lane;
                    if from == n {
                        want[c] |= 1 << lane;
                    }
                    m += 1;
                }
                j += 1;
            }
            assert!(m == 2);
            c += 1;
        }
        let mut bits = 0;
        while bits < 8 {
            let mut c = 0;
            while c < 3 {
                if (bits ^ want[c]) & care[c] == 0 {
                    out[n].mask[bits] |= 1 << c;
                }
                c += 1;
            }
            bits += 1;
        }
        n += 1;
    }
    out
}

/// The three faces other than `f`.
const CANDIDATES: [[usize; 3]; 4] = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];

/// For each face, its directed edges `x0→x1, x1→x2, x2→x0` as indices into the 12 directed
/// edge values of [`exit`].
const DIRECTED: [[usize; 3]; 4] = directed();

const fn directed() -> [[usize; 3]; 4] {
    let mut out = [[0; 3]; 4];
    let mut f = 0;
    while f < 4 {
        let mut k = 0;
        while k < 3 {
            let (idx, rev) = FACE_EDGES[f][k];
            out[f][k] = 2 * idx + rev as usize;
            k += 1;
        }
        f += 1;
    }
    out
}

/// Where rounding leaves no single exit face: the candidate whose smallest directed edge
/// value is largest (the face the ray passes closest to passing).
#[cold]
fn best_face(val: &[f64; 12], f_in: usize) -> usize {
    let mut best = (f64::NEG_INFINITY, CANDIDATES[f_in][0]);
    for &g in &CANDIDATES[f_in] {
        let d = DIRECTED[g];
        let score = val[d[0]].min(val[d[1]]).min(val[d[2]]);
        if score > best.0 {
            best = (score, g);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::{MeshSource, load};
    use glam::DVec3;

    /// The walk's shared data for `mesh` under `cam` (no boundary faces binned: the tests
    /// call [`exit`] directly).
    fn scene<'a, M>(mesh: &Mesh, cam: &'a Camera, method: &'a M) -> Shared<'a, M> {
        let pts = mesh
            .positions()
            .iter()
            .zip(mesh.scalar())
            .map(|(p, &s)| {
                let q = DVec3::from_array(*p) - cam.eye;
                [q.dot(cam.right), q.dot(cam.up), q.dot(cam.forward), s]
            })
            .collect();
        let topo = mesh
            .tets()
            .iter()
            .map(|&v| Topo {
                v,
                n: [BOUNDARY; 4],
            })
            .collect();
        Shared {
            cam,
            pts,
            topo,
            faces: Vec::new(),
            tile_start: vec![0, 0],
            tile_faces: Vec::new(),
            global: Vec::new(),
            tiles_x: 1,
            reentry_tol: 0.0,
            max_steps: 1,
            termination: 0.0,
            method,
        }
    }

    /// For every tetrahedron, ray and entry face whose three edges the ray passes inward,
    /// [`exit`] (three edges through the new vertex, then the chosen face's entry edge, in
    /// its copy per candidate, evaluated or carried from the cell beyond the entry face;
    /// the three through its lanes or, as [`exit_slow`], one by one) gives [`exit_all`]'s
    /// (six edges) face, depth, scalar, flag and carry, bit for bit.
    /// Returns the cases checked.
    fn exit_matches_six_edges<F: Frame>(mesh: &Mesh, cam: &Camera) -> usize {
        let sc = scene(mesh, cam, &());
        let mut checked = 0;
        for j in 0..cam.height {
            for i in 0..cam.width {
                let r = F::ray(cam, i as f64 + 0.5, j as f64 + 0.5);
                for tet in 0..sc.topo.len() {
                    let p = tet_points(&sc, tet);
                    let (mut val, mut pass) = ([0.0; 12], [false; 12]);
                    for k in 0..6 {
                        eval_edge::<F>(&r, &p, k, &mut val, &mut pass);
                    }
                    for (f_in, dir) in DIRECTED.iter().enumerate() {
                        // Entered through f_in: its outward edges pass reversed.
                        if !dir.iter().all(|&d| pass[d ^ 1]) {
                            continue;
                        }
                        let (t_in, s_in) = (-1e300, 0.25);
                        // What the cell beyond face f_in left: the face's points and the
                        // values of its edges in that cell's direction (reversed here),
                        // each the weight of the point opposite it.
                        let tv = sc.topo[tet].v;
                        let fv = FACES[f_in];
                        let left = Carry {
                            ids: [tv[fv[0]], tv[fv[1]], tv[fv[2]]],
                            w: [val[dir[1] ^ 1], val[dir[2] ^ 1], val[dir[0] ^ 1]],
                        };
                        let mut cb = Carry::NONE;
                        let b = exit_all::<F, ()>(&sc, &r, tet, f_in, t_in, s_in, &mut cb, &mut 0);
                        // The edges in AVX registers where the CPU allows, as the baseline
                        // does, and one by one.
                        let avx = fits::simd::avx2_fma();
                        for (from, mode) in [Carry::NONE, left]
                            .into_iter()
                            .flat_map(|c| ["avx", "portable", "slow"].map(|m| (c, m)))
                        {
                            if mode == "avx" && !avx {
                                continue;
                            }
                            let mut ca = from;
                            let c = &mut ca;
                            let a = match (mode, f_in) {
                                ("avx", _) => {
                                    exit::<F, (), true>(&sc, &r, tet, f_in, t_in, s_in, c, &mut 0)
                                }
                                ("portable", _) => {
                                    exit::<F, (), false>(&sc, &r, tet, f_in, t_in, s_in, c, &mut 0)
                                }
                                (_, 0) => {
                                    exit_slow::<0, F, ()>(&sc, &r, tet, t_in, s_in, c, &mut 0)
                                }
                                (_, 1) => {
                                    exit_slow::<1, F, ()>(&sc, &r, tet, t_in, s_in, c, &mut 0)
                                }
                                (_, 2) => {
                                    exit_slow::<2, F, ()>(&sc, &r, tet, t_in, s_in, c, &mut 0)
                                }
                                _ => exit_slow::<3, F, ()>(&sc, &r, tet, t_in, s_in, c, &mut 0),
                            };
                            assert_eq!(
                                (a.0, a.1.to_bits(), a.2.to_bits(), a.3),
                                (b.0, b.1.to_bits(), b.2.to_bits(), b.3),
                                "tet {tet}, entry face {f_in}, pixel ({i}, {j}), {mode}"
                            );
                            assert_eq!(ca.ids, cb.ids);
                            assert_eq!(ca.w.map(f64::to_bits), cb.w.map(f64::to_bits));
                        }
                        checked += 1;
                    }
                }
            }
        }
        checked
    }

    #[test]
    fn exit_per_candidate_is_the_six_edge_decision() {
        let src = MeshSource::parse("prototype:2000", None, None).unwrap();
        let mesh = load(&src, None, crate::generate::DEFAULT_SEED).unwrap();
        let b = mesh.bounds();
        let (lo, hi) = (DVec3::from_array(b.min), DVec3::from_array(b.max));
        let ortho = Camera::framing(lo, hi, 24, 18).unwrap();
        let persp = Camera::look_at(
            DVec3::new(2.5, -3.0, 1.5),
            DVec3::ZERO,
            DVec3::Z,
            Projection::Perspective { fov_deg: 40.0 },
            24,
            18,
        )
        .unwrap();
        // The eye inside the mesh: rays in every direction.
        let inside = Camera::look_at(
            DVec3::new(0.1, 0.05, 0.02),
            DVec3::new(1.0, 0.3, 0.2),
            DVec3::Z,
            Projection::Perspective { fov_deg: 80.0 },
            24,
            18,
        )
        .unwrap();
        assert!(matches!(ortho.projection, Projection::Orthographic { .. }));
        let n = [
            exit_matches_six_edges::<Ortho>(&mesh, &ortho),
            exit_matches_six_edges::<Persp>(&mesh, &persp),
            exit_matches_six_edges::<Persp>(&mesh, &inside),
        ];
        assert!(n.iter().all(|&k| k > 1000), "cases checked: {n:?}");
    }
}
