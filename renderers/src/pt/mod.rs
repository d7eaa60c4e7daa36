//! Projected tetrahedra (Shirley & Tuchman 1990; SPEC §3): sort, project and classify every
//! visible tetrahedron, rasterise its fan of triangles with a top-left fill rule, evaluate a
//! segment method per fragment, blend back to front.
//!
//! Parallelism: triangles are binned to screen tiles in visibility order and each tile is
//! drawn by one thread in that order, so the image does not depend on the thread count.
//! Coverage uses integer edge functions on positions snapped to 1/[`SUBPIXEL`] pixel (shared
//! edges are exact: no cracks, no double coverage); attributes are interpolated with
//! barycentrics from the unsnapped f64 positions, clamped to the triangle.

mod classify;
pub(crate) mod near;
mod sort;

pub use classify::{Class, Fan, FanVertex, classify};
#[cfg(target_arch = "x86_64")]
use classify::{Rays, classify_core_avx2};
pub use sort::{SORTS, centroid_order, mpvo_order, mpvonc_order, order_by_name};

use std::time::{Duration, Instant};

use fits::{Method, MethodVisitor, Segment, SegmentMethod, TransferFunction};
use glam::DVec3;
use rayon::prelude::*;

use crate::camera::{Camera, Projection};
use crate::image::Image;
use crate::mesh::Mesh;
use near::{Near, NearCell, near_cell};

/// Sub-pixel resolution of the coverage test (8 bits, as graphics hardware uses).
pub const SUBPIXEL: f64 = 256.0;

/// Tile edge in pixels (at most 64: a row of a box in a tile is one `u64` mask in the
/// raster). 64 measured fastest on the blunt fin at 1280×960 (poly2: 32 → 480 ms,
/// 64 → 395–415 ms, 128 → 420–430 ms per frame on 2 cores): fewer tile visits per triangle,
/// and still 300 tiles to balance the threads. Again with the span raster (issue 10 goal 3):
/// 32 slower on all four timed meshes, 44.4 instructions a fragment against 35.3 for 18 %
/// fewer D1 misses (ARCHITECTURE.md).
pub const TILE: usize = 64;
const _: () = assert!(TILE <= 64 && TILE.is_power_of_two());

/// How fragment attributes are interpolated across a triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interp {
    /// Screen-linear `(Sf, Sb, l)`, as the 2002 hardware did (exact under orthographic
    /// projection).
    Screen,
    /// Perspective-correct: `1/z` and `S/z` of the entry and exit surfaces interpolated
    /// screen-linearly (each surface is planar over a fan triangle), `l` from the depths.
    Perspective,
}

/// Storage of the framebuffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Framebuffer {
    /// f32 per channel.
    F32,
    /// 16-bit float per channel (IEEE half): the fragment's colour and every blend result
    /// rounded to half, as a blender on an f16 target does.
    F16,
    /// 8 bits per channel: the fragment's colour and every blend result rounded to 8 bits,
    /// as a blender on an 8-bit target does.
    U8,
}

impl Framebuffer {
    /// A value as this framebuffer stores it.
    #[inline]
    fn round(self, v: f32) -> f32 {
        match self {
            Framebuffer::F32 => v,
            Framebuffer::F16 => half::f16::from_f32(v).to_f32(),
            Framebuffer::U8 => round_u8(v),
        }
    }
}

/// What the fragments compute.
pub enum Shading<'a> {
    /// A segment method of the registry, per fragment.
    Segment(&'a Method),
    /// Shirley–Tuchman: RGBA of the thick vertex by this method (use `analytic`), zero at the
    /// silhouette, interpolated linearly.
    VertexLinear(&'a Method),
    /// The "speed of light": a constant instead of the integrand (same projection and
    /// rasterisation), to show what rasterising alone costs.
    Constant([f32; 4]),
}

/// Options of one PT render.
#[derive(Clone, Copy, Debug)]
pub struct PtOptions {
    /// Attribute interpolation.
    pub interp: Interp,
    /// Framebuffer precision.
    pub framebuffer: Framebuffer,
    /// Composite front to back ("under", the visibility order reversed) and skip the
    /// fragments of pixels already opaque (α ≥ [`OPAQUE_ALPHA`]), where the default composites
    /// back to front ("over", the paper's pipeline and the GPU's). f32 framebuffer only.
    pub front_to_back: bool,
}

impl Default for PtOptions {
    fn default() -> Self {
        PtOptions {
            interp: Interp::Screen,
            framebuffer: Framebuffer::F32,
            front_to_back: false,
        }
    }
}

/// The opacity from which a pixel takes no more fragments under
/// [`PtOptions::front_to_back`]: `1 − 2⁻²⁰`, so the fragments skipped behind it could have
/// added at most `2⁻²⁰ ≈ 9.5·10⁻⁷` to any channel (its transmittance), below the f32
/// compositing's own differences between the two orders (test
/// `front_to_back_skips_only_what_cannot_show`).
pub const OPAQUE_ALPHA: f32 = 1.0 - 1.0 / (1u32 << 20) as f32;

/// What a render did and skipped, and how long each phase took.
#[derive(Clone, Debug, Default)]
pub struct PtStats {
    /// Tetrahedra in the mesh.
    pub tets: usize,
    /// Culled because the TF gives zero extinction over their whole scalar range.
    pub culled_invisible: usize,
    /// Culled because their projection misses the image (or, in perspective, they reach
    /// behind the eye).
    pub culled_offscreen: usize,
    /// Class 1 tetrahedra drawn.
    pub class1: usize,
    /// Class 2 tetrahedra drawn.
    pub class2: usize,
    /// Degenerate projections (zero area: nothing to draw).
    pub degenerate: usize,
    /// Tetrahedra cut by the near plane (the eye plane, where the reference's rays start),
    /// drawn by intersecting each pixel's ray with them ([`near`]).
    pub near_clipped: usize,
    /// Tetrahedra in front of the near plane with a vertex beyond [`MAX_COORD`] pixels of
    /// the image (extreme zoom, or vertices just in front of the eye), whose triangles the
    /// integer raster cannot hold: drawn per pixel as the near-plane cells are (by the GPU
    /// renderer too).
    pub far_cells: usize,
    /// Fan triangles rasterised (the near-plane cells not among them).
    pub triangles: usize,
    /// Fragments shaded.
    pub fragments: u64,
    /// Under [`PtOptions::front_to_back`]: fragments not made because their pixel was
    /// already opaque (those of the rows' covered spans trimmed or dropped; a triangle
    /// dropped whole is counted in `occluded_visits` instead).
    pub occluded_fragments: u64,
    /// Under [`PtOptions::front_to_back`]: triangle visits of a tile dropped before their
    /// set-up because every pixel of the triangle's box in the tile was opaque.
    pub occluded_visits: u64,
    /// Tetrahedra drawn per path, for a method that picks its path per tetrahedron
    /// (`adaptive`: the paths of `fits::adaptive::PATHS`); all zero for the others.
    pub paths: [usize; 4],
    /// Time of projection and classification.
    pub project: Duration,
    /// Time of binning triangles to tiles.
    pub bin: Duration,
    /// Time of rasterisation, integration and blending.
    pub raster: Duration,
}

impl PtStats {
    /// Tetrahedra drawn: classes 1 and 2, the near-plane cells and the far ones.
    pub fn drawn(&self) -> usize {
        self.class1 + self.class2 + self.near_clipped + self.far_cells
    }
}

/// Visibility order of the tetrahedra for one camera, back to front (far first).
#[derive(Clone, Debug)]
pub struct Order {
    /// Tetrahedron indices, farthest first.
    pub tets: Vec<u32>,
    /// Time the sort took.
    pub time: Duration,
    /// Visibility cycles broken (MPVO only).
    pub cycles: usize,
}

/// True where the TF's extinction is zero over the whole of `[lo, hi]`.
pub fn invisible(tf: &TransferFunction, lo: f64, hi: f64) -> bool {
    if tf.extinction_at(lo) > 0.0 || tf.extinction_at(hi) > 0.0 {
        return false;
    }
    // Piecewise linear: the maximum over [lo, hi] is at an end or a knot (both sides of a
    // step: the left value through `piece`).
    for &k in tf.knots().iter().filter(|&&k| k > lo && k < hi) {
        if tf.extinction_at(k) > 0.0 || tf.piece(lo, k).rho[1] > 0.0 {
            return false;
        }
    }
    true
}

/// A triangle ready for rasterisation: snapped integer vertices (positive orientation),
/// the plane equation `c0 + cx·x + cy·y` of each of its four attributes over continuous
/// pixel coordinates (from the unsnapped f64 positions), the attributes' range over the
/// vertices (fragments are clamped to it, which bounds near-degenerate triangles), and the
/// pixels whose centres it may cover ([`SnappedTri::raster`]: never empty in a chunk).
#[derive(Clone, Copy, Debug)]
struct Tri {
    /// Snapped vertices, 1/[`SUBPIXEL`] pixel units (within ±2.6·10⁸: [`MAX_COORD`]).
    xi: [i32; 3],
    yi: [i32; 3],
    /// The planes, coefficient-major: `plane[0][c] + plane[1][c]·x + plane[2][c]·y` is
    /// attribute `c` (the four attributes' `c0`, then their `cx`, then their `cy`: each row
    /// one 32-byte vector as `tri_planes` makes it, where channel-major rows took shuffles
    /// to store).
    plane: [[f64; 4]; 3],
    lo: [f32; 4],
    hi: [f32; 4],
    bbox: [i32; 4],
    /// The tetrahedron's path for a method that picks one per tetrahedron
    /// (`SegmentMethod::primitive_tag`), else 0.
    tag: u32,
    /// For a tetrahedron cut by the near plane, its index in the chunk's [`Chunk::near`]
    /// (drawn by per-pixel intersection; `bbox` is its box, the other fields unused), else
    /// [`NOT_NEAR`] or [`NOT_NEAR_F64`].
    near: u32,
}

/// [`Tri::near`] of a projected triangle.
const NOT_NEAR: u32 = u32::MAX;

/// [`Tri::near`] of a projected triangle whose attribute planes may not fit f32 tile
/// planes ([`planes_fit_f32`] false: scalars near f32's limits): its segments are made from
/// the f64 planes ([`tri_segments_f64`]).
const NOT_NEAR_F64: u32 = u32::MAX - 1;

/// The primitives of one chunk of the visibility order, in order.
struct Chunk {
    tris: Vec<Tri>,
    near: Vec<NearCell>,
    /// Each primitive's range of tiles `[tx0, ty0, tx1, ty1]`, beside `tris` (what binning
    /// reads: 16 bytes a primitive instead of its record's cache lines).
    tiles: Vec<[u32; 4]>,
    /// Primitives per tile, counted as they are made: entry `i + 1` is tile `i`'s (the
    /// counting sort's first pass, while the box is at hand; [`Bins::new`] makes them
    /// offsets).
    count: Vec<u32>,
    /// The counts of the primitives that span several tiles, as a 2D difference array
    /// (`(tw + 1)·(th + 1)`, wrapping: +1 at the box's corner `(x0, y0)` and at `(x1 + 1, y1 +
    /// 1)`, −1 at `(x1 + 1, y0)` and `(x0, y1 + 1)`): four increments a primitive whatever its
    /// box, where the loops over its tiles cost ~100 instructions (37 % of the trumpet's
    /// triangles span more than one tile); [`Bins::new`] adds its 2D prefix sums to `count`.
    span: Vec<u32>,
    /// The buffer that [`Bins::new`] fills (kept here between uses, see [`ChunkBufs`]).
    items: Vec<u32>,
    /// Tiles across.
    tw: usize,
    /// Fan triangles accepted but covering no pixel centre ([`SnappedTri::covers_none`]):
    /// counted in [`PtStats::triangles`], not pushed.
    empty: usize,
}

/// The large buffers of a [`Chunk`] and its [`Bins`], kept in [`POOL`] between batches and
/// frames: a batch's triangle records are up to about 330 MB, and every fresh page costs a
/// fault (a kernel entry and the page zeroed) when it is first written, in the projection.
#[derive(Default)]
struct ChunkBufs {
    tris: Vec<Tri>,
    tiles: Vec<[u32; 4]>,
    items: Vec<u32>,
}

/// Chunk buffers for the next batch or frame (at most [`POOL_MAX`]: one batch's, about
/// 370 MB at most, held after `render` returns, as a GPU renderer keeps its vertex buffers).
static POOL: std::sync::Mutex<Vec<ChunkBufs>> = std::sync::Mutex::new(Vec::new());

/// Buffers that [`POOL`] keeps: one batch's chunks.
const POOL_MAX: usize = BATCH_TETS.div_ceil(CHUNK_TETS);

/// Buffers from [`POOL`], or new ones.
fn pool_take() -> ChunkBufs {
    POOL.lock()
        .unwrap_or_else(|e| e.into_inner())
        .pop()
        .unwrap_or_default()
}

impl Chunk {
    #[cfg(test)]
    fn new(cap: usize, tw: usize, th: usize) -> Chunk {
        Chunk::with_bufs(ChunkBufs::default(), cap, tw, th)
    }

    /// An empty chunk in the buffers `b` (emptied; grown to `cap` primitives if smaller).
    fn with_bufs(b: ChunkBufs, cap: usize, tw: usize, th: usize) -> Chunk {
        let ChunkBufs {
            mut tris,
            mut tiles,
            items,
        } = b;
        tris.clear();
        tris.reserve(cap);
        tiles.clear();
        tiles.reserve(cap);
        Chunk {
            tris,
            near: Vec::new(),
            tiles,
            count: vec![0; tw * th + 1],
            span: vec![0; (tw + 1) * (th + 1)],
            items,
            tw,
            empty: 0,
        }
    }

    #[cfg(target_arch = "x86_64")]
    /// Makes room for `n` more primitives.
    #[inline(always)]
    fn reserve(&mut self, n: usize) {
        if self.tris.capacity() - self.tris.len() < n
            || self.tiles.capacity() - self.tiles.len() < n
        {
            self.grow(n);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[cold]
    #[inline(never)]
    fn grow(&mut self, n: usize) {
        self.tris.reserve(n);
        self.tiles.reserve(n);
    }

    #[cfg(target_arch = "x86_64")]
    /// [`Chunk::push`] where [`Chunk::reserve`] made the room.
    ///
    /// # Safety
    /// `tris` and `tiles` have room for one more element each.
    #[inline(always)]
    #[allow(unsafe_code)]
    unsafe fn push_reserved(&mut self, t: Tri) {
        debug_assert!(self.tris.len() < self.tris.capacity());
        debug_assert!(self.tiles.len() < self.tiles.capacity());
        let tiles = self.count_tiles(&t);
        let (n, m) = (self.tris.len(), self.tiles.len());
        // SAFETY: the caller's precondition: both vectors have room at `len`, so the writes
        // are within their allocations, and each element is initialised before `set_len`
        // counts it.
        unsafe {
            self.tiles.as_mut_ptr().add(m).write(tiles);
            self.tiles.set_len(m + 1);
            self.tris.as_mut_ptr().add(n).write(t);
            self.tris.set_len(n + 1);
        }
    }

    /// Appends a primitive and counts it in the tiles its box touches.
    #[inline(always)]
    fn push(&mut self, t: Tri) {
        let tiles = self.count_tiles(&t);
        self.tiles.push(tiles);
        self.tris.push(t);
    }

    /// Counts a primitive in the tiles its box touches: its tile range.
    #[inline(always)]
    fn count_tiles(&mut self, t: &Tri) -> [u32; 4] {
        let [x0, y0, x1, y1] = t.bbox.map(|v| v as u32 / TILE as u32);
        if x0 == x1 && y0 == y1 {
            // Most triangles lie in one tile.
            self.count[y0 as usize * self.tw + x0 as usize + 1] += 1;
        } else {
            let s = self.tw + 1;
            let (r0, r1) = (y0 as usize * s, (y1 as usize + 1) * s);
            let (c0, c1) = (x0 as usize, x1 as usize + 1);
            let d = &mut self.span;
            d[r0 + c0] = d[r0 + c0].wrapping_add(1);
            d[r0 + c1] = d[r0 + c1].wrapping_sub(1);
            d[r1 + c0] = d[r1 + c0].wrapping_sub(1);
            d[r1 + c1] = d[r1 + c1].wrapping_add(1);
        }
        [x0, y0, x1, y1]
    }
}

/// Smallest and largest of the values (`(inf, −inf)` for none).
#[inline(always)]
fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    })
}

/// Coordinates beyond this many pixels off-image are not snapped, which keeps the integer
/// edge functions far from overflow: a tetrahedron with such a vertex is drawn per pixel
/// instead ([`PtStats::far_cells`]; a fan triangle through one is dropped).
const MAX_COORD: f64 = 1e6;

/// Whether a projected position is within [`MAX_COORD`] (false for NaN).
#[inline(always)]
pub(crate) fn beside_image(x: f64, y: f64) -> bool {
    x.abs() < MAX_COORD && y.abs() < MAX_COORD
}

/// The snapped vertices (positive orientation) and pixel bounding box of a fan triangle, or
/// `None` where it draws nothing: a coordinate beyond [`MAX_COORD`], zero snapped area, or
/// a bounding box off the image. The GPU renderer draws exactly the triangles this accepts.
#[inline(always)]
pub(crate) fn snap_tri(v: &[FanVertex; 3], w: usize, h: usize) -> Option<SnappedTri> {
    let sv = v.map(|p| snap_vert(&p));
    snap_verts([&sv[0], &sv[1], &sv[2]], w, h)
}

/// What [`snap_tri`] needs of one vertex: whether it is within [`MAX_COORD`], its position
/// and snapped position, and the first and last pixel column and row whose centres are
/// past and before it (a triangle's raster box is their smallest and largest: the
/// roundings are monotonic, so the minimum of the ceilings is the ceiling of the
/// minimum). Made once per fan vertex, shared by the fan triangles through it.
#[derive(Clone, Copy)]
struct SnapVert {
    ok: bool,
    /// The position (0 where not `ok`).
    x: f64,
    y: f64,
    xi: i64,
    yi: i64,
    /// `[x0, y0]`: the first pixel column and row whose centre is at or past the snapped
    /// position (`256·x0 + 128 ≥ xi`), `[x1, y1]`: the last at or before it.
    r0: [i64; 2],
    r1: [i64; 2],
}

#[inline(always)]
fn snap_vert(p: &FanVertex) -> SnapVert {
    let ok = p.x.abs() < MAX_COORD && p.y.abs() < MAX_COORD;
    // (Off-range or NaN: the triangle is dropped; round something harmless.)
    let (x, y) = if ok { (p.x, p.y) } else { (0.0, 0.0) };
    let (xi, yi) = (round_small(x * SUBPIXEL), round_small(y * SUBPIXEL));
    let (half, shift) = (SUBPIXEL_I / 2, SUBPIXEL_I.trailing_zeros());
    let ceil_px = |c: i64| (c - half + SUBPIXEL_I - 1) >> shift;
    let floor_px = |c: i64| (c - half) >> shift;
    SnapVert {
        ok,
        x,
        y,
        xi,
        yi,
        r0: [ceil_px(xi), ceil_px(yi)],
        r1: [floor_px(xi), floor_px(yi)],
    }
}

/// [`snap_tri`] from its vertices' [`snap_vert`]s.
#[inline(always)]
fn snap_verts(v: [&SnapVert; 3], w: usize, h: usize) -> Option<SnappedTri> {
    if !(v[0].ok && v[1].ok && v[2].ok) {
        return None;
    }
    let mut xi = [v[0].xi, v[1].xi, v[2].xi];
    let mut yi = [v[0].yi, v[1].yi, v[2].yi];
    let area = (xi[1] - xi[0]) * (yi[2] - yi[0]) - (yi[1] - yi[0]) * (xi[2] - xi[0]);
    if area == 0 {
        return None;
    }
    if area < 0 {
        xi.swap(1, 2);
        yi.swap(1, 2);
    }
    // The raster's box, from the snapped vertices: the pixels whose centre `256·i + 128`
    // lies within their extent, in the image; empty where the triangle covers no pixel
    // centre.
    let raster = [
        v[0].r0[0].min(v[1].r0[0]).min(v[2].r0[0]).max(0),
        v[0].r0[1].min(v[1].r0[1]).min(v[2].r0[1]).max(0),
        v[0].r1[0].max(v[1].r1[0]).max(v[2].r1[0]).min(w as i64 - 1),
        v[0].r1[1].max(v[1].r1[1]).max(v[2].r1[1]).min(h as i64 - 1),
    ];
    let sn = SnappedTri { xi, yi, raster };
    // The triangle is drawn where the pixel box of the unsnapped positions, pixels whose
    // centre (i + ½) may be covered, i from floor(min − ½) to ceil(max − ½), meets the
    // image. The raster's box lies within it (snapping moves a vertex by at most 1/512
    // pixel, that box rounds outwards: about one row and one column more on each side,
    // with no centre inside, a third of the rows the raster tested when it was the
    // raster's), so only a triangle whose raster box is empty needs it.
    if sn.covers_none()
        && !outward_box_meets([v[0].x, v[1].x, v[2].x], [v[0].y, v[1].y, v[2].y], w, h)
    {
        return None;
    }
    Some(sn)
}

/// Whether the pixel box of the unsnapped positions `x`, `y` (within [`MAX_COORD`]),
/// pixels whose centre (i + ½) may be covered, i from floor(min − ½) to ceil(max − ½),
/// meets the image: what decides that a triangle is drawn ([`snap_verts`]). A call of its
/// own, for the few triangles that cover no pixel centre (inlined, LLVM hoisted the thick
/// vertex's roundings out of the fan's loop: ~40 instructions a tet).
#[cold]
#[inline(never)]
fn outward_box_meets(x: [f64; 3], y: [f64; 3], w: usize, h: usize) -> bool {
    let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
    for k in 0..3 {
        for (c, q) in [x[k], y[k]].into_iter().enumerate() {
            lo[c] = lo[c].min(floor_small(q - 0.5));
            hi[c] = hi[c].max(ceil_small(q - 0.5));
        }
    }
    !(lo[0].max(0) > hi[0].min(w as i64 - 1) || lo[1].max(0) > hi[1].min(h as i64 - 1))
}

/// [`SUBPIXEL`] as an integer.
const SUBPIXEL_I: i64 = SUBPIXEL as i64;
const _: () = assert!((SUBPIXEL_I as u64).is_power_of_two());

// `f64::round`, `floor` and `ceil` of values below 2⁵² in magnitude (where `as i64`
// truncates exactly and `x − trunc(x)` is exact), as integers: the same results, inline.
// In the x86_64 baseline (no SSE4.1 `roundsd`) the std functions are calls into a software
// libm, 10 a fan triangle, about 800 instructions a tet in `project_chunk`.

/// `x.round() as i64` for `|x| < 2⁵²`.
#[inline(always)]
fn round_small(x: f64) -> i64 {
    let t = trunc_small(x);
    let d = x - t as f64;
    t + (d >= 0.5) as i64 - (d <= -0.5) as i64
}

/// `x.floor() as i64` for `|x| < 2⁵²`.
#[inline(always)]
fn floor_small(x: f64) -> i64 {
    let t = trunc_small(x);
    t - ((t as f64) > x) as i64
}

/// `x.ceil() as i64` for `|x| < 2⁵²`.
#[inline(always)]
fn ceil_small(x: f64) -> i64 {
    let t = trunc_small(x);
    t + ((t as f64) < x) as i64
}

/// `x as i64` (truncation) for `|x| < 2⁵²`, without the saturating conversion's range and
/// NaN fix-ups (five instructions of the six: `round_small`, `floor_small` and `ceil_small`
/// went from 11–13 instructions to 5–6; their callers never pass more, see [`snap_vert`]).
#[inline(always)]
fn trunc_small(x: f64) -> i64 {
    debug_assert!(x.abs() < EXACT_INT, "trunc_small({x}): not below 2^52");
    // SAFETY: `|x| < 2⁵²` (the callers' precondition, asserted in debug builds; `snap_vert`
    // replaces coordinates beyond `MAX_COORD` and NaN by 0 first), so `x` is finite and its
    // truncation is within i64's range: what `to_int_unchecked` requires.
    #[allow(unsafe_code)]
    unsafe {
        x.to_int_unchecked::<i64>()
    }
}

/// 2⁵²: below it, [`round_small`], [`floor_small`] and [`ceil_small`] are exact.
const EXACT_INT: f64 = 4_503_599_627_370_496.0;

/// What [`snap_tri`] gives.
pub(crate) struct SnappedTri {
    xi: [i64; 3],
    yi: [i64; 3],
    /// The pixels whose centres the snapped triangle may cover: `[x0, y0, x1, y1]`, within
    /// the image (empty, `x0 > x1` or `y0 > y1`, where it covers none).
    raster: [i64; 4],
}

impl SnappedTri {
    /// True where the triangle covers no pixel centre (its raster box is empty).
    #[inline(always)]
    fn covers_none(&self) -> bool {
        let [x0, y0, x1, y1] = self.raster;
        x0 > x1 || y0 > y1
    }
}

/// A fan triangle's [`Tri`] on its own (the hot path shares the snapping of a fan's
/// vertices; the unit tests compare it with this).
#[cfg(test)]
fn make_tri(
    v: &[FanVertex; 3],
    attr: [[f64; 4]; 3],
    mode: AttrMode,
    tag: u32,
    w: usize,
    h: usize,
) -> Option<Tri> {
    Some(tri_planes(
        [&v[0], &v[1], &v[2]],
        attr,
        mode,
        tag,
        snap_tri(v, w, h)?,
    ))
}

/// The [`Tri`] record of a triangle that [`snap_tri`] accepted, from its attribute planes
/// and clamp ranges ([`tri_planes`] and its AVX2 twin share it).
#[inline(always)]
fn snapped_tri(
    snapped: SnappedTri,
    plane: [[f64; 4]; 3],
    lo: [f32; 4],
    hi: [f32; 4],
    tag: u32,
) -> Tri {
    let SnappedTri {
        xi,
        yi,
        raster: [bx0, by0, bx1, by1],
    } = snapped;
    Tri {
        xi: xi.map(|v| v as i32),
        yi: yi.map(|v| v as i32),
        plane,
        lo,
        hi,
        bbox: [bx0 as i32, by0 as i32, bx1 as i32, by1 as i32],
        tag,
        near: if planes_fit_f32(&plane, &lo, &hi) {
            NOT_NEAR
        } else {
            NOT_NEAR_F64
        },
    }
}

/// Whether every tile visit of a triangle with attribute planes `plane` and clamp ranges
/// `lo`, `hi` that has a fragment gets [`TilePlanes`] whose terms fit f32: per attribute
/// `S = (|lo| + |hi|) + 128·(|cx| + |cy|) ≤ TilePlanes::MAX_TERM` (2¹²⁵; NaN fails). A
/// visit with a fragment has a covered pixel centre within 63 pixels (each axis) of the
/// tile's first, whose value lies in `[lo, hi]` (up to the snapping's 1/512 pixel), so the
/// tile plane's `c0`, the terms and the sums at the tile's pixels are all at most `S`
/// (a visit without fragments makes no segment). Per triangle, in the projection (where
/// per visit it cost ~35 instructions: 67 M on the real blunt fin at 1280×960), the same
/// operations in [`planes_avx2`].
#[inline(always)]
fn planes_fit_f32(plane: &[[f64; 4]; 3], lo: &[f32; 4], hi: &[f32; 4]) -> bool {
    (0..3).all(|c| {
        let s = (lo[c].abs() as f64 + hi[c].abs() as f64)
            + 128.0 * (plane[1][c].abs() + plane[2][c].abs());
        s <= TilePlanes::MAX_TERM
    })
}

/// The [`Tri`] of a fan triangle that [`snap_tri`] accepted: the plane equations of its
/// attributes, from the unsnapped positions (orientation does not matter here), four lanes
/// at once (the same operations per lane as one attribute at a time: the same bits; the
/// fourth, unused for screen-linear attributes, zeroed then).
#[inline(always)]
fn tri_planes(
    v: [&FanVertex; 3],
    attr: [[f64; 4]; 3],
    mode: AttrMode,
    tag: u32,
    snapped: SnappedTri,
) -> Tri {
    let (x0, y0) = (v[0].x, v[0].y);
    let (e1x, e1y, e2x, e2y) = (v[1].x - x0, v[1].y - y0, v[2].x - x0, v[2].y - y0);
    let det = e1x * e2y - e1y * e2x;
    let [a0, a1, a2] = attr;
    let mut gx = [0.0f64; 4];
    let mut gy = [0.0f64; 4];
    if det != 0.0 {
        for c in 0..4 {
            let (d1, d2) = (a1[c] - a0[c], a2[c] - a0[c]);
            gx[c] = (d1 * e2y - d2 * e1y) / det;
            gy[c] = (d2 * e1x - d1 * e2x) / det;
        }
    }
    let mut c0 = [0.0f64; 4];
    let mut lo = [0.0f32; 4];
    let mut hi = [0.0f32; 4];
    for c in 0..4 {
        c0[c] = a0[c] - gx[c] * x0 - gy[c] * y0;
        let (mn, mx) = (a0[c].min(a1[c]).min(a2[c]), a0[c].max(a1[c]).max(a2[c]));
        // Round the clamp range outward so it never cuts a value the vertices allow.
        lo[c] = next_down(mn as f32);
        hi[c] = next_up(mx as f32);
    }
    // Screen-linear attributes are three (the fourth is 0 and never read).
    if mode == AttrMode::Screen {
        c0[3] = 0.0;
        gx[3] = 0.0;
        gy[3] = 0.0;
        lo[3] = 0.0;
        hi[3] = 0.0;
    }
    snapped_tri(snapped, [c0, gx, gy], lo, hi, tag)
}

/// [`tri_planes`] in AVX2 intrinsics (its unit test's entry; the hot path calls
/// [`planes_avx2`] with its vertex data at hand).
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,fma")]
fn tri_planes_avx2(
    v: [&FanVertex; 3],
    attr: [[f64; 4]; 3],
    mode: AttrMode,
    tag: u32,
    snapped: SnappedTri,
) -> Tri {
    use std::arch::x86_64::*;
    // SAFETY: each pointer is a `[f64; 4]`'s 32 readable bytes; unaligned loads are allowed.
    #[allow(unsafe_code)]
    let a = attr.map(|a| unsafe { _mm256_loadu_pd(a.as_ptr()) });
    let ordered = !attr.iter().flatten().any(|x| x.is_nan());
    let (plane, lo, hi, _) = planes_avx2(v.map(|p| p.x), v.map(|p| p.y), a, mode, ordered);
    snapped_tri(snapped, plane, lo, hi, tag)
}

/// [`tri_planes`]' planes and clamp ranges in AVX2 intrinsics, the four attributes a
/// 256-bit vector (LLVM made 2-lane and scalar code of its 4-lane loops, ~290 instructions
/// a triangle with the stores), from the vertices' positions `x`, `y` and attributes `a`:
/// the same operations per lane in the same order, unfused (so the same bits;
/// `f64::min`/`max` as the compare-and-select that picks the other operand of a NaN,
/// `next_down`/`next_up` per lane with the same non-finite test). Unit test
/// `tri_planes_avx2_equals_tri_planes` compares them bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn planes_avx2(
    x: [f64; 3],
    y: [f64; 3],
    a: [std::arch::x86_64::__m256d; 3],
    mode: AttrMode,
    ordered: bool,
) -> ([[f64; 4]; 3], [f32; 4], [f32; 4], bool) {
    use std::arch::x86_64::*;
    let (x0, y0) = (x[0], y[0]);
    let (e1x, e1y, e2x, e2y) = (x[1] - x0, y[1] - y0, x[2] - x0, y[2] - y0);
    let det = e1x * e2y - e1y * e2x;
    let [a0, a1, a2] = a;
    let (d1, d2) = (_mm256_sub_pd(a1, a0), _mm256_sub_pd(a2, a0));
    let s = _mm256_set1_pd;
    let dv = s(det);
    // (Where `det` is 0 the gradients stay 0, as `tri_planes` leaves them.)
    let nz = _mm256_cmp_pd::<_CMP_NEQ_UQ>(dv, _mm256_setzero_pd());
    let gx = _mm256_div_pd(
        _mm256_sub_pd(_mm256_mul_pd(d1, s(e2y)), _mm256_mul_pd(d2, s(e1y))),
        dv,
    );
    let gy = _mm256_div_pd(
        _mm256_sub_pd(_mm256_mul_pd(d2, s(e1x)), _mm256_mul_pd(d1, s(e2x))),
        dv,
    );
    let (mut gx, mut gy) = (_mm256_and_pd(gx, nz), _mm256_and_pd(gy, nz));
    let mut c0 = _mm256_sub_pd(
        _mm256_sub_pd(a0, _mm256_mul_pd(gx, s(x0))),
        _mm256_mul_pd(gy, s(y0)),
    );
    // `a.min(b)` as LLVM lowers `minnum` on x86: `b` where `a` is NaN, else `minpd(b, a)`
    // (which gives `a` where `b` is NaN): the same NaN where both are.
    // (`ordered`: no lane of `a` is NaN, where that is `minpd(b, a)` alone.)
    let min = |a: __m256d, b: __m256d| {
        if ordered {
            _mm256_min_pd(b, a)
        } else {
            _mm256_blendv_pd(_mm256_min_pd(b, a), b, _mm256_cmp_pd::<_CMP_UNORD_Q>(a, a))
        }
    };
    let max = |a: __m256d, b: __m256d| {
        if ordered {
            _mm256_max_pd(b, a)
        } else {
            _mm256_blendv_pd(_mm256_max_pd(b, a), b, _mm256_cmp_pd::<_CMP_UNORD_Q>(a, a))
        }
    };
    let mn = _mm256_cvtpd_ps(min(min(a0, a1), a2));
    let mx = _mm256_cvtpd_ps(max(max(a0, a1), a2));
    // `next_down`/`next_up`: `x ∓ |x|·1e-6 ∓ 1e-30` where `x` is finite (`|x| < ∞`).
    let abs_mask = _mm_castsi128_ps(_mm_set1_epi32(i32::MAX));
    let inf = _mm_set1_ps(f32::INFINITY);
    let (e6, e30) = (_mm_set1_ps(1e-6), _mm_set1_ps(1e-30));
    let (amn, amx) = (_mm_and_ps(mn, abs_mask), _mm_and_ps(mx, abs_mask));
    let mut lo = _mm_blendv_ps(
        mn,
        _mm_sub_ps(_mm_sub_ps(mn, _mm_mul_ps(amn, e6)), e30),
        _mm_cmplt_ps(amn, inf),
    );
    let mut hi = _mm_blendv_ps(
        mx,
        _mm_add_ps(_mm_add_ps(mx, _mm_mul_ps(amx, e6)), e30),
        _mm_cmplt_ps(amx, inf),
    );
    // Screen-linear attributes are three (the fourth is 0 and never read).
    if mode == AttrMode::Screen {
        let keep = _mm256_castsi256_pd(_mm256_set_epi64x(0, -1, -1, -1));
        c0 = _mm256_and_pd(c0, keep);
        gx = _mm256_and_pd(gx, keep);
        gy = _mm256_and_pd(gy, keep);
        let keep4 = _mm_castsi128_ps(_mm_set_epi32(0, -1, -1, -1));
        lo = _mm_and_ps(lo, keep4);
        hi = _mm_and_ps(hi, keep4);
    }
    let mut plane = [[0.0f64; 4]; 3];
    let (mut lo4, mut hi4) = ([0.0f32; 4], [0.0f32; 4]);
    // SAFETY: each pointer is a `[f64; 4]`'s or `[f32; 4]`'s writable bytes (32 or 16);
    // unaligned stores are allowed.
    #[allow(unsafe_code)]
    unsafe {
        _mm256_storeu_pd(plane[0].as_mut_ptr(), c0);
        _mm256_storeu_pd(plane[1].as_mut_ptr(), gx);
        _mm256_storeu_pd(plane[2].as_mut_ptr(), gy);
        _mm_storeu_ps(lo4.as_mut_ptr(), lo);
        _mm_storeu_ps(hi4.as_mut_ptr(), hi);
    }
    // `planes_fit_f32` in lanes (the fourth attribute's lane not tested).
    let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
    let sum = _mm256_add_pd(
        _mm256_add_pd(
            _mm256_and_pd(_mm256_cvtps_pd(lo), abs),
            _mm256_and_pd(_mm256_cvtps_pd(hi), abs),
        ),
        _mm256_mul_pd(
            s(128.0),
            _mm256_add_pd(_mm256_and_pd(gx, abs), _mm256_and_pd(gy, abs)),
        ),
    );
    let fits = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(sum, s(TilePlanes::MAX_TERM)));
    (plane, lo4, hi4, fits & 0b0111 == 0b0111)
}

#[inline(always)]
fn next_up(x: f32) -> f32 {
    if x.is_finite() {
        x + x.abs() * 1e-6 + 1e-30
    } else {
        x
    }
}

#[inline(always)]
fn next_down(x: f32) -> f32 {
    if x.is_finite() {
        x - x.abs() * 1e-6 - 1e-30
    } else {
        x
    }
}

/// What the four attributes of a vertex are.
#[derive(Clone, Copy, Debug, PartialEq)]
enum AttrMode {
    /// `[sf, sb, l, 0]`.
    Screen,
    /// `[1/zf, sf/zf, 1/zb, sb/zb]`.
    Perspective,
    /// Premultiplied RGBA.
    Rgba,
}

impl AttrMode {
    #[inline(always)]
    fn vertex(self, v: &FanVertex) -> [f64; 4] {
        match self {
            AttrMode::Screen => [v.sf, v.sb, v.l, 0.0],
            AttrMode::Perspective => [1.0 / v.zf, v.sf / v.zf, 1.0 / v.zb, v.sb / v.zb],
            // Filled in by the caller (needs the method).
            AttrMode::Rgba => [v.sf, v.sb, v.l, 0.0],
        }
    }
}

/// Renders `mesh` with scalar values `mesh.scalar()` through `cam`: the tetrahedra of
/// `order` (back to front) shaded by `shading` under `tf` (used for culling).
pub fn render(
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    order: &Order,
    shading: &Shading,
    opts: &PtOptions,
) -> (Image, PtStats) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut stats = PtStats {
        tets: mesh.tets().len(),
        ..PtStats::default()
    };
    let perspective = matches!(cam.projection, Projection::Perspective { .. });
    let mode = match shading {
        Shading::VertexLinear(_) => AttrMode::Rgba,
        _ if perspective && opts.interp == Interp::Perspective => AttrMode::Perspective,
        _ => AttrMode::Screen,
    };
    // Per frame, once per vertex: its projection and whether the TF's extinction is positive
    // at its scalar (what every tet through it would otherwise recompute).
    let t0 = Instant::now();
    let pre = Prepass::new(mesh, tf, cam);
    stats.project += t0.elapsed();
    let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let ctx = RasterCtx {
        cam,
        exact: match shading {
            Shading::VertexLinear(m) => Some(*m),
            _ => None,
        },
        mode,
        fb: opts.framebuffer,
        front_to_back: opts.front_to_back,
        tw,
        w,
        h,
    };
    assert!(
        !opts.front_to_back || opts.framebuffer == Framebuffer::F32,
        "pt::render: front-to-back compositing needs the f32 framebuffer"
    );
    // Front to back: the visibility order reversed (nearest first).
    let reversed: Vec<u32>;
    let tets: &[u32] = if opts.front_to_back {
        reversed = order.tets.iter().rev().copied().collect();
        &reversed
    } else {
        &order.tets
    };
    // Made (zeroed) in parallel: 80 kB a tile, 24 MB at 1280×960, which one thread took
    // several milliseconds to clear.
    let mut tiles: Vec<Tile> = (0..tw * th)
        .into_par_iter()
        .map(|_| Tile {
            px: vec![[0.0; 4]; TILE * TILE],
            cov: vec![0.0; TILE * TILE],
            fragments: 0,
            occ: Occlusion::default(),
        })
        .collect();
    // The visibility order in batches of BATCH_TETS: each batch projected, binned and
    // rasterised before the next (tiles keep their pixels), so the triangle records of
    // one batch only are alive at a time.
    for batch in tets.chunks(BATCH_TETS) {
        // Project and classify, in visibility order. Code per tet: 0 culled by the TF,
        // 1 off-screen or behind the eye, 2 class 1, 3 class 2, 4 degenerate, 5 cut by the
        // near plane; a drawn tet's path tag in the upper four bits.
        let t0 = Instant::now();
        let mut chunks: Vec<(Counts, Chunk)> = batch
            .par_chunks(CHUNK_TETS)
            .map(|chunk| {
                project_chunk(
                    &Frame {
                        mesh,
                        tf,
                        cam,
                        pre: &pre,
                        perspective,
                        mode,
                        shading,
                        w,
                        h,
                        tw,
                        th,
                    },
                    chunk,
                )
            })
            .collect();
        for (c, chunk) in &chunks {
            c.add_to(&mut stats);
            // Fan triangles only (a near-plane cell's entry is no triangle).
            stats.triangles += chunk.tris.len() - chunk.near.len() + chunk.empty;
        }
        stats.project += t0.elapsed();

        // Bin to tiles: each chunk of triangles (in order) into its own lists, in parallel;
        // a tile then walks the chunks' lists in chunk order.
        let t1 = Instant::now();
        let bins: Vec<Bins> = chunks
            .par_iter_mut()
            .map(|(_, chunk)| Bins::new(chunk, tw))
            .collect();
        stats.bin += t1.elapsed();

        // Rasterise tiles in parallel; each tile in order.
        let t2 = Instant::now();
        tiles.par_iter_mut().enumerate().for_each(|(ti, tile)| {
            for ((_, chunk), b) in chunks.iter().zip(&bins) {
                let list = b.list(ti);
                if list.is_empty() {
                    continue;
                }
                let (px, cov, occ) = (&mut tile.px, &mut tile.cov, &mut tile.occ);
                tile.fragments += match shading {
                    Shading::Segment(m) => m.visit(TileVisit {
                        ctx: &ctx,
                        ti,
                        list,
                        chunk,
                        px,
                        cov,
                        occ,
                    }),
                    Shading::VertexLinear(_) => {
                        raster_tile(&ctx, ti, list, chunk, px, cov, occ, &Interpolated)
                    }
                    Shading::Constant(c) => {
                        raster_tile(&ctx, ti, list, chunk, px, cov, occ, &ConstantMethod(*c))
                    }
                };
            }
        });
        stats.raster += t2.elapsed();
        // The batch's buffers back to the pool, for the next batch or frame.
        let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
        for ((_, chunk), b) in chunks.into_iter().zip(bins) {
            if pool.len() < POOL_MAX {
                pool.push(ChunkBufs {
                    tris: chunk.tris,
                    tiles: chunk.tiles,
                    items: b.items,
                });
            }
        }
    }
    let t2 = Instant::now();
    stats.fragments += tiles.iter().map(|t| t.fragments).sum::<u64>();
    stats.occluded_fragments += tiles.iter().map(|t| t.occ.fragments).sum::<u64>();
    stats.occluded_visits += tiles.iter().map(|t| t.occ.visits).sum::<u64>();
    // The tiles' pixels into the image, a row of tiles per task.
    let mut img = Image::new(w, h);
    let mut cov = vec![0.0f32; w * h];
    img.data
        .par_chunks_mut(w * TILE)
        .zip(cov.par_chunks_mut(w * TILE))
        .zip(tiles.par_chunks(tw))
        .for_each(|((data, cov), row)| {
            for (tx, t) in row.iter().enumerate() {
                let ox = tx * TILE;
                let cw = TILE.min(w - ox);
                for ly in 0..data.len() / w {
                    let (d, s) = (ly * w + ox, ly * TILE);
                    data[d..d + cw].copy_from_slice(&t.px[s..s + cw]);
                    cov[d..d + cw].copy_from_slice(&t.cov[s..s + cw]);
                }
            }
        });
    img.coverage = Some(cov);
    stats.raster += t2.elapsed();
    (img, stats)
}

/// Tetrahedra per batch of the visibility order (see [`render`]): 2¹⁹, so that a batch's
/// triangle records take about 330 MB (about 3.6 triangles of 176 bytes per tet) and a
/// frame of 1.57 M tets has three batches (each costs three joins of the thread pool,
/// which on a loaded machine wait for a descheduled thread).
const BATCH_TETS: usize = 1 << 19;

/// Tetrahedra per parallel chunk of a batch.
const CHUNK_TETS: usize = 4096;

/// A tile's pixels while the batches are drawn.
struct Tile {
    px: Vec<[f32; 4]>,
    cov: Vec<f32>,
    fragments: u64,
    occ: Occlusion,
}

/// A tile's opaque pixels under [`PtOptions::front_to_back`] (kept across batches) and
/// what they spared.
#[derive(Clone, Copy, Debug)]
struct Occlusion {
    /// Per tile row, the pixels whose α has reached [`OPAQUE_ALPHA`] (bit `k`: column `k`),
    /// as of the last flush.
    opaque: [u64; TILE],
    /// Fragments not made ([`PtStats::occluded_fragments`]).
    fragments: u64,
    /// Triangle visits dropped ([`PtStats::occluded_visits`]).
    visits: u64,
}

impl Default for Occlusion {
    fn default() -> Self {
        Occlusion {
            opaque: [0; TILE],
            fragments: 0,
            visits: 0,
        }
    }
}

/// The span `[first, last]` (pixels from tile column `cx0`) of tile row `r` without its
/// opaque pixels at either end, `None` where all are opaque; counts the fragments spared.
fn trim_span(
    occ: &mut Occlusion,
    r: usize,
    cx0: usize,
    first: i32,
    last: i32,
) -> Option<(i32, i32)> {
    let c = cx0 + first as usize;
    let len = (last - first + 1) as u32;
    let open = !(occ.opaque[r] >> c) & (u64::MAX >> (64 - len));
    if open == 0 {
        occ.fragments += len as u64;
        return None;
    }
    let (lead, trail) = (open.trailing_zeros(), 63 - open.leading_zeros());
    occ.fragments += (len - (trail - lead + 1)) as u64;
    Some((first + lead as i32, first + trail as i32))
}

/// True when every pixel of tile columns `c0..=c1` in rows `r0..=r1` is opaque.
#[inline(always)]
fn box_opaque(opaque: &[u64; TILE], c0: usize, c1: usize, r0: usize, r1: usize) -> bool {
    let m = (u64::MAX >> (63 - (c1 - c0))) << c0;
    opaque[r0..=r1].iter().all(|&o| o & m == m)
}

/// Per-code counts of one chunk's tetrahedra (the codes of [`project_tet`]).
#[derive(Default)]
struct Counts {
    code: [usize; 7],
    paths: [usize; 4],
}

impl Counts {
    #[inline]
    fn add(&mut self, c: u8) {
        if c >= 2 {
            self.paths[(c >> 4) as usize & 3] += 1;
        }
        self.code[((c & 15) as usize).min(6)] += 1;
    }

    fn add_to(&self, stats: &mut PtStats) {
        stats.culled_invisible += self.code[0];
        stats.culled_offscreen += self.code[1];
        stats.class1 += self.code[2];
        stats.class2 += self.code[3];
        stats.degenerate += self.code[4];
        stats.near_clipped += self.code[5];
        stats.far_cells += self.code[6];
        for k in 0..4 {
            stats.paths[k] += self.paths[k];
        }
    }
}

/// One chunk's triangles binned to tiles (a counting sort): tile `i`'s triangle indices,
/// in order, are `items[start[i]..start[i + 1]]`.
struct Bins {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Bins {
    /// The chunk's primitives binned by the counts made while they were projected
    /// ([`Chunk::push`]; taken from the chunk) and their tile ranges.
    #[inline(never)]
    fn new(chunk: &mut Chunk, tw: usize) -> Bins {
        let mut start = std::mem::take(&mut chunk.count);
        let n = start.len() - 1;
        // The multi-tile primitives' counts: the 2D prefix sums of the difference array.
        let (s, mut above) = (tw + 1, vec![0u32; tw]);
        for (ty, row) in start[1..].chunks_mut(tw).enumerate() {
            let mut run = 0u32;
            for (tx, c) in row.iter_mut().enumerate() {
                run = run.wrapping_add(chunk.span[ty * s + tx]);
                above[tx] = above[tx].wrapping_add(run);
                *c += above[tx];
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        // (Every entry is written below; the zeros only make it initialised.)
        let mut items = std::mem::take(&mut chunk.items);
        items.clear();
        items.resize(start[n] as usize, 0);
        for (k, &[x0, y0, x1, y1]) in chunk.tiles.iter().enumerate() {
            if x0 == x1 && y0 == y1 {
                // One tile (most primitives): no loops (~30 instructions a primitive).
                let f = &mut fill[y0 as usize * tw + x0 as usize];
                items[*f as usize] = k as u32;
                *f += 1;
                continue;
            }
            for ty in y0..y1 + 1 {
                let row = &mut fill[ty as usize * tw..];
                for tx in x0..x1 + 1 {
                    let f = &mut row[tx as usize];
                    items[*f as usize] = k as u32;
                    *f += 1;
                }
            }
        }
        Bins { start, items }
    }

    fn list(&self, tile: usize) -> &[u32] {
        &self.items[self.start[tile] as usize..self.start[tile + 1] as usize]
    }
}

/// What every tetrahedron through a vertex needs of it, computed once per frame and kept
/// in one cache line per vertex (the tets come in visibility order, so their vertices are
/// read at random): position, scalar, projection ([`Camera::project`]) and whether the
/// TF's extinction is positive at the scalar.
pub(crate) struct Prepass {
    verts: Vec<VertRec>,
}

/// One vertex of the [`Prepass`].
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct VertRec {
    p: DVec3,
    /// `x`, `y`, depth of [`Camera::project`] (zeros where `!projected`), then the scalar:
    /// one 32-byte load, the AVX2 path's rows of the tet's 4×4 transpose.
    xyds: [f64; 4],
    projected: bool,
    /// `tf.extinction_at(s) > 0`.
    lit: bool,
}

impl Prepass {
    pub(crate) fn new(mesh: &Mesh, tf: &TransferFunction, cam: &Camera) -> Prepass {
        let verts = mesh
            .positions()
            .par_iter()
            .zip(mesh.scalar())
            .with_min_len(4096)
            .map(|(&p, &s)| {
                let p = DVec3::from(p);
                let sp = cam.project(p);
                let (x, y, d) = sp.unwrap_or_default();
                VertRec {
                    p,
                    xyds: [x, y, d, s],
                    projected: sp.is_some(),
                    lit: tf.extinction_at(s) > 0.0,
                }
            })
            .collect();
        Prepass { verts }
    }

    #[inline(always)]
    fn proj(&self, v: &VertRec) -> Option<(f64, f64, f64)> {
        let [x, y, d, _] = v.xyds;
        v.projected.then_some((x, y, d))
    }
}

/// What projecting a chunk of the visibility order needs of the frame.
struct Frame<'a> {
    mesh: &'a Mesh,
    tf: &'a TransferFunction,
    cam: &'a Camera,
    pre: &'a Prepass,
    perspective: bool,
    mode: AttrMode,
    shading: &'a Shading<'a>,
    w: usize,
    h: usize,
    tw: usize,
    th: usize,
}

/// Projects, culls and classifies the tets of `chunk` (a piece of the visibility order):
/// their primitives in order, counted per tile, and their codes counted (a function of its
/// own so that profiles can tell projection from rasterisation:
/// `--toggle-collect='*project_chunk*'`).
#[inline(never)]
fn project_chunk(fr: &Frame, chunk: &[u32]) -> (Counts, Chunk) {
    let (tw, th) = (fr.tw, fr.th);
    let mut counts = Counts::default();
    let mut out = Chunk::with_bufs(pool_take(), chunk.len() * 4, tw, th);
    #[cfg(target_arch = "x86_64")]
    if fits::simd::avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
        #[allow(unsafe_code)]
        unsafe {
            project_chunk_avx2(fr, chunk, &mut out, &mut counts)
        };
        return (counts, out);
    }
    project_chunk_portable(fr, chunk, &mut out, &mut counts);
    (counts, out)
}

/// [`project_chunk`]'s loop without AVX2: [`project_tet`] per tet.
fn project_chunk_portable(fr: &Frame, chunk: &[u32], out: &mut Chunk, counts: &mut Counts) {
    let Frame {
        mesh,
        tf,
        cam,
        pre,
        perspective,
        mode,
        shading,
        w,
        h,
        ..
    } = *fr;
    let tets = mesh.tets();
    for (i, &t) in chunk.iter().enumerate() {
        // The order reads tets and their vertices at random: fetch a tet's vertex indices
        // 2·AHEAD tets ahead and its vertex records AHEAD ahead, so that their cache misses
        // overlap the work on the tets between.
        if let Some(&a) = chunk.get(i + 2 * AHEAD) {
            prefetch_line(&tets[a as usize]);
        }
        if let Some(&b) = chunk.get(i + AHEAD) {
            for &v in &tets[b as usize] {
                prefetch_line(&pre.verts[v as usize]);
            }
        }
        let c = project_tet(
            mesh,
            tf,
            cam,
            pre,
            t as usize,
            perspective,
            mode,
            shading,
            w,
            h,
            out,
        );
        counts.add(c);
    }
}

/// [`project_tet`] for a tet that is not entirely in front of the near plane (cut by it or
/// behind it: the few around the eye plane), out of the AVX2 loop.
#[cfg(target_arch = "x86_64")]
#[cold]
#[inline(never)]
fn project_tet_near(fr: &Frame, t: usize, out: &mut Chunk) -> u8 {
    project_tet(
        fr.mesh,
        fr.tf,
        fr.cam,
        fr.pre,
        t,
        fr.perspective,
        fr.mode,
        fr.shading,
        fr.w,
        fr.h,
        out,
    )
}

/// [`project_chunk`]'s loop on AVX2 + FMA CPUs: [`project_tet`]'s results (the same
/// primitives, bit for bit, and codes; unit test
/// `project_chunk_equals_the_shared_path_and_the_raster_the_edge_functions`) with the
/// per-vertex work done on the tet's four vertices at once. Each vertex record's `[x, y,
/// depth, s]` is one 32-byte load, transposed to one vector of each; the near-plane, TF
/// and screen tests, the snapping (the same exact roundings as `round_small`), the pixel
/// boxes (`SnapVert::r0`/`r1`) and the attributes of the ring vertices are lane
/// operations; [`classify_core_avx2`] returns the ring as vertex indices (no fan of
/// copied vertices); then per fan triangle the integer area, the raster box (one
/// 4-lane min of the vertices' `[x0, y0, −x1, −y1]`) and [`planes_avx2`].
///
/// The minimum and maximum of the scalars (the TF test and the adaptive method's tag)
/// are taken as a tree `op(op(s0, s1), op(s2, s3))` with `minpd(b, a)`, which keeps the
/// earlier operand on ties as `f64::min`'s fold does: the same value, signed zeros too
/// (the scalars are finite: a mesh invariant). The screen extents' are order-free (the
/// projections are never NaN, and their signed zeros meet only comparisons).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn project_chunk_avx2(fr: &Frame, chunk: &[u32], out: &mut Chunk, counts: &mut Counts) {
    use std::arch::x86_64::*;
    let Frame {
        mesh,
        tf,
        cam,
        pre,
        perspective,
        mode,
        shading,
        w,
        h,
        ..
    } = *fr;
    let tets = mesh.tets();
    let verts = &pre.verts[..];
    let rays = Rays::new(cam);
    let adaptive = match shading {
        Shading::Segment(Method::Adaptive(m)) => Some(m),
        _ => None,
    };
    // The thick vertex's attributes (a ring vertex's are made below, lanes at once).
    let attr_of = |v: &FanVertex| match (mode, shading) {
        (AttrMode::Rgba, Shading::VertexLinear(m)) => {
            if v.l > 0.0 {
                m.integrate(v.sf, v.sb, v.l).to_array()
            } else {
                [0.0; 4]
            }
        }
        _ => mode.vertex(v),
    };
    let ring_attr = match (mode, shading) {
        (AttrMode::Perspective, _) => 1,
        // (`l` is 0 at a silhouette vertex: no colour.)
        (AttrMode::Rgba, Shading::VertexLinear(_)) => 2,
        _ => 0,
    };
    let (wf, hf) = (w as f64, h as f64);
    let zero = _mm256_setzero_pd();
    let off_hi = _mm256_setr_pd(wf, hf, f64::INFINITY, f64::INFINITY);
    let off_lo = _mm256_setr_pd(f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0, 0.0);
    let abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
    let lim = _mm256_set1_pd(MAX_COORD);
    let subpixel = _mm256_set1_pd(SUBPIXEL);
    let (half, neg_half, one) = (
        _mm256_set1_pd(0.5),
        _mm256_set1_pd(-0.5),
        _mm256_set1_pd(1.0),
    );
    // The box's clamp to the image, `[x0, y0, −x1, −y1]` lanes.
    let clamp = _mm_setr_epi32(0, 0, 1 - w as i32, 1 - h as i32);
    let signs = _mm_setr_epi32(1, 1, -1, -1);
    // `round_small` of four lanes (`|x| < 2³¹`: exact in i32).
    let round4 = |v: __m256d| {
        let t = _mm256_cvtepi32_pd(_mm256_cvttpd_epi32(v));
        let d = _mm256_sub_pd(v, t);
        let up = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(d, half), one);
        let dn = _mm256_and_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(d, neg_half), one);
        _mm256_cvttpd_epi32(_mm256_sub_pd(_mm256_add_pd(t, up), dn))
    };
    for (i, &t) in chunk.iter().enumerate() {
        // The order reads tets and their vertices at random: fetch a tet's vertex indices
        // 2·AHEAD tets ahead and its vertex records AHEAD ahead, so that their cache misses
        // overlap the work on the tets between.
        if let Some(&a) = chunk.get(i + 2 * AHEAD) {
            prefetch_line(&tets[a as usize]);
        }
        if let Some(&b) = chunk.get(i + AHEAD) {
            for &v in &tets[b as usize] {
                prefetch_line(&verts[v as usize]);
            }
        }
        let t = t as usize;
        let r = tets[t].map(|v| &verts[v as usize]);
        // SAFETY: each pointer is a `[f64; 4]`'s 32 readable bytes; unaligned loads are
        // allowed.
        #[allow(unsafe_code)]
        let l = r.map(|v| unsafe { _mm256_loadu_pd(v.xyds.as_ptr()) });
        let (t0, t1) = (
            _mm256_unpacklo_pd(l[0], l[1]),
            _mm256_unpackhi_pd(l[0], l[1]),
        );
        let (t2, t3) = (
            _mm256_unpacklo_pd(l[2], l[3]),
            _mm256_unpackhi_pd(l[2], l[3]),
        );
        let xv = _mm256_permute2f128_pd::<0x20>(t0, t2);
        let dv = _mm256_permute2f128_pd::<0x31>(t0, t2);
        let yv = _mm256_permute2f128_pd::<0x20>(t1, t3);
        let sv = _mm256_permute2f128_pd::<0x31>(t1, t3);
        // In front of the near plane (`project_tet`'s test: a vertex without a projection
        // has depth 0 in its record)?
        let front = if perspective {
            _mm256_cmp_pd::<_CMP_GT_OQ>(dv, zero)
        } else {
            _mm256_cmp_pd::<_CMP_GE_OQ>(dv, zero)
        };
        // A vertex beyond `MAX_COORD` (or not a number): per pixel, as `project_tet` draws
        // it.
        let beside = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(xv, abs_mask), lim),
            _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(yv, abs_mask), lim),
        );
        if _mm256_movemask_pd(_mm256_and_pd(front, beside)) != 15 {
            counts.add(project_tet_near(fr, t, out));
            continue;
        }
        // Culled by the TF (`cull_pre`)?
        let sw = _mm256_permute_pd::<0b0101>(sv);
        let (mn, mx) = (_mm256_min_pd(sw, sv), _mm256_max_pd(sw, sv));
        let mn = _mm256_min_pd(_mm256_permute2f128_pd::<0x01>(mn, mn), mn);
        let mx = _mm256_max_pd(_mm256_permute2f128_pd::<0x01>(mx, mx), mx);
        let (lo, hi) = (_mm256_cvtsd_f64(mn), _mm256_cvtsd_f64(mx));
        let ends = _mm256_movemask_pd(_mm256_or_pd(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(sv, _mm256_permute4x64_pd::<0>(mn)),
            _mm256_cmp_pd::<_CMP_EQ_OQ>(sv, _mm256_permute4x64_pd::<0>(mx)),
        ));
        let lit = r[0].lit as i32
            | (r[1].lit as i32) << 1
            | (r[2].lit as i32) << 2
            | (r[3].lit as i32) << 3;
        if ends & lit == 0 && invisible(tf, lo, hi) {
            counts.add(0);
            continue;
        }
        // Off-screen (`screen_cull`)? Lanes `[x0, y0, x1, y1]` of the extents.
        let (u, v) = (_mm256_unpacklo_pd(xv, yv), _mm256_unpackhi_pd(xv, yv));
        let (mn, mx) = (_mm256_min_pd(u, v), _mm256_max_pd(u, v));
        let (e0, e1) = (
            _mm256_permute2f128_pd::<0x20>(mn, mx),
            _mm256_permute2f128_pd::<0x31>(mn, mx),
        );
        let ext = _mm256_blend_pd::<0b1100>(_mm256_min_pd(e0, e1), _mm256_max_pd(e0, e1));
        let off = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(ext, off_hi),
            _mm256_cmp_pd::<_CMP_LT_OQ>(ext, off_lo),
        );
        if _mm256_movemask_pd(off) != 0 {
            counts.add(1);
            continue;
        }
        let mut ext4 = [0.0; 4];
        // SAFETY: the pointer is a `[f64; 4]`'s 32 writable bytes; unaligned stores are
        // allowed.
        #[allow(unsafe_code)]
        unsafe {
            _mm256_storeu_pd(ext4.as_mut_ptr(), ext)
        };
        let [x0, y0, x1, y1] = ext4;
        let scale = ((x1 - x0).powi(2) + (y1 - y0).powi(2)).max(1e-300);
        let core = classify_core_avx2(&rays, r, scale);
        // Room for the fan's primitives (`Chunk::with_bufs` reserved 4 a tet: never taken),
        // so that each is written without `Vec::push`'s capacity test, whose call to grow
        // made LLVM spill the triangle's vectors before it.
        out.reserve(4);
        let tag = match adaptive {
            Some(m) => m.primitive_tag(lo, hi, mesh.thickness()[t].max(core.thick.l.max(0.0))),
            None => 0,
        };
        let code = match core.class {
            Class::One => 2,
            Class::Two => 3,
            Class::Degenerate => 4,
        } | (((tag & 3) as u8) << 4);
        counts.add(code);
        let n = core.count;
        if n == 0 {
            continue;
        }
        // The tet's vertices as ring vertices: attributes, snapping (`snap_vert`: within
        // `MAX_COORD`, else rounded at 0), pixel boxes `[x0, y0, −x1, −y1]`.
        let av: [__m256d; 4] = match ring_attr {
            // `[1/z, s/z, 1/z, s/z]`.
            1 => {
                let (inv, sd) = (_mm256_div_pd(one, dv), _mm256_div_pd(sv, dv));
                let (u, v) = (_mm256_unpacklo_pd(inv, sd), _mm256_unpackhi_pd(inv, sd));
                [
                    _mm256_permute2f128_pd::<0x00>(u, u),
                    _mm256_permute2f128_pd::<0x00>(v, v),
                    _mm256_permute2f128_pd::<0x11>(u, u),
                    _mm256_permute2f128_pd::<0x11>(v, v),
                ]
            }
            2 => [zero; 4],
            // `[s, s, 0, 0]`.
            _ => {
                let (u, v) = (_mm256_unpacklo_pd(sv, sv), _mm256_unpackhi_pd(sv, sv));
                [
                    _mm256_permute2f128_pd::<0x80>(u, u),
                    _mm256_permute2f128_pd::<0x80>(v, v),
                    _mm256_permute2f128_pd::<0x81>(u, u),
                    _mm256_permute2f128_pd::<0x81>(v, v),
                ]
            }
        };
        let okv = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(xv, abs_mask), lim),
            _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(yv, abs_mask), lim),
        );
        let ok = _mm256_movemask_pd(okv);
        let xi = round4(_mm256_mul_pd(_mm256_and_pd(xv, okv), subpixel));
        let yi = round4(_mm256_mul_pd(_mm256_and_pd(yv, okv), subpixel));
        let (mut xs, mut ys) = ([0i32; 4], [0i32; 4]);
        // SAFETY: each pointer is an `[i32; 4]`'s 16 writable bytes; unaligned stores are
        // allowed.
        #[allow(unsafe_code)]
        unsafe {
            _mm_storeu_si128(xs.as_mut_ptr().cast(), xi);
            _mm_storeu_si128(ys.as_mut_ptr().cast(), yi);
        }
        let (c127, c128) = (_mm_set1_epi32(127), _mm_set1_epi32(128));
        let (r0x, r0y) = (
            _mm_srai_epi32::<8>(_mm_add_epi32(xi, c127)),
            _mm_srai_epi32::<8>(_mm_add_epi32(yi, c127)),
        );
        let (n1x, n1y) = (
            _mm_sub_epi32(
                _mm_setzero_si128(),
                _mm_srai_epi32::<8>(_mm_sub_epi32(xi, c128)),
            ),
            _mm_sub_epi32(
                _mm_setzero_si128(),
                _mm_srai_epi32::<8>(_mm_sub_epi32(yi, c128)),
            ),
        );
        let (a0, b0) = (_mm_unpacklo_epi32(r0x, r0y), _mm_unpacklo_epi32(n1x, n1y));
        let (a1, b1) = (_mm_unpackhi_epi32(r0x, r0y), _mm_unpackhi_epi32(n1x, n1y));
        let bx = [
            _mm_unpacklo_epi64(a0, b0),
            _mm_unpackhi_epi64(a0, b0),
            _mm_unpacklo_epi64(a1, b1),
            _mm_unpackhi_epi64(a1, b1),
        ];
        // The thick vertex: a tet vertex's projection (class 1) or the crossing (class 2).
        let thick = &core.thick;
        let (tok, txi, tyi, tbx) = if core.thick_at < 4 {
            let k = core.thick_at as usize & 3;
            (ok >> k & 1 != 0, xs[k], ys[k], bx[k])
        } else {
            let sv = snap_vert(thick);
            (
                sv.ok,
                sv.xi as i32,
                sv.yi as i32,
                _mm_setr_epi32(
                    sv.r0[0] as i32,
                    sv.r0[1] as i32,
                    -(sv.r1[0] as i32),
                    -(sv.r1[1] as i32),
                ),
            )
        };
        if !tok {
            continue;
        }
        let at = attr_of(thick);
        // SAFETY: the pointer is a `[f64; 4]`'s 32 readable bytes; unaligned loads are
        // allowed.
        #[allow(unsafe_code)]
        let at = unsafe { _mm256_loadu_pd(at.as_ptr()) };
        // No attribute NaN (the common case; the thick vertex's can be in degenerate
        // cells): the triangles' clamp ranges need no NaN fix-ups (8 instructions a
        // triangle).
        let nan = |v: __m256d| _mm256_cmp_pd::<_CMP_UNORD_Q>(v, v);
        let ordered = _mm256_movemask_pd(_mm256_or_pd(
            _mm256_or_pd(nan(at), nan(av[0])),
            _mm256_or_pd(_mm256_or_pd(nan(av[1]), nan(av[2])), nan(av[3])),
        )) == 0;
        // The fan's triangles k: (thick, ring k, ring k + 1), as `snap_verts` and
        // `tri_planes`, tested in lanes: both ring vertices snapped (`ok`) and the integer
        // area nonzero, its sign the orientation. Lane k's second vertex is `ring[k + 1]`,
        // lane 3's `ring[0]`: a class 1 ring's fourth slot is a copy of its first, so lane
        // 2 is (c, a) there, and lane 3 (a, a) is past `n`.
        debug_assert!(n == 4 || core.ring[3] == core.ring[0]);
        let (draw, neg) = fan_tests(core.ring, ok, xi, yi, txi, tyi, n);
        // The thick vertex's position `t` within `[½, w − ½] × [½, h − ½]` (false for NaN):
        // then every fan triangle's outward box meets the image (`outward_box_meets`: its
        // box holds `floor(t − ½)` and `ceil(t − ½)`, both in `[0, w − 1]`), so an empty one
        // is counted without the call (0.63 a tet on the real blunt fin, ~60 instructions
        // a tet).
        let thick_inside =
            (0.5..=wf - 0.5).contains(&thick.x) && (0.5..=hf - 0.5).contains(&thick.y);
        // A counted loop (its branches predicted, so a triangle's loads need not wait on
        // the masks, as they did with the index from a `tzcnt` of the mask).
        for k in 0..n {
            if draw >> k & 1 == 0 {
                continue;
            }
            let (a, b) = (
                core.ring[k] as usize & 3,
                core.ring[(k + 1) & 3] as usize & 3,
            );
            let (xi3, yi3) = if neg >> k & 1 != 0 {
                ([txi, xs[b], xs[a]], [tyi, ys[b], ys[a]])
            } else {
                ([txi, xs[a], xs[b]], [tyi, ys[a], ys[b]])
            };
            let m = _mm_max_epi32(_mm_min_epi32(_mm_min_epi32(tbx, bx[a]), bx[b]), clamp);
            let bb = _mm_sign_epi32(m, signs);
            let (pa, pb) = (&r[a].xyds, &r[b].xyds);
            // Covers no pixel centre: counted where `snap_verts` accepts it, not drawn.
            let empty = _mm_cmpgt_epi32(bb, _mm_shuffle_epi32::<0b01_00_11_10>(bb));
            if _mm_movemask_ps(_mm_castsi128_ps(empty)) & 3 != 0 {
                out.empty += if thick_inside {
                    1
                } else {
                    let (px, py) = ([thick.x, pa[0], pb[0]], [thick.y, pa[1], pb[1]]);
                    outward_box_meets(px, py, w, h) as usize
                };
                continue;
            }
            let (plane, lo4, hi4, fits) = planes_avx2(
                [thick.x, pa[0], pb[0]],
                [thick.y, pa[1], pb[1]],
                [at, av[a], av[b]],
                mode,
                ordered,
            );
            let mut bbox = [0i32; 4];
            // SAFETY: the pointer is an `[i32; 4]`'s 16 writable bytes; unaligned stores
            // are allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm_storeu_si128(bbox.as_mut_ptr().cast(), bb)
            };
            // SAFETY: the tet's room was made above (at most 4 primitives a tet).
            #[allow(unsafe_code)]
            unsafe {
                out.push_reserved(Tri {
                    xi: xi3,
                    yi: yi3,
                    plane,
                    lo: lo4,
                    hi: hi4,
                    bbox,
                    tag,
                    near: if fits { NOT_NEAR } else { NOT_NEAR_F64 },
                })
            };
        }
    }
}

/// [`project_chunk_avx2`]'s per-triangle tests of a fan in lanes, triangle k `(thick,
/// ring[k], ring[(k + 1) & 3])` of the tet's snapped vertices `xi`/`yi` (lanes: the tet's
/// vertices) and the thick vertex's `txi`/`tyi`: bit k of the first mask where `k < n`,
/// both ring vertices snapped (bits of `ok`) and the area `(xa − xt)(yb − yt) − (ya −
/// yt)(xb − xt)` nonzero; bit k of the second where it is negative. The area is exact as
/// the scalar i64 one: the coordinates are within ±2.56·10⁸ (`MAX_COORD` subpixels, 0
/// where not snapped), so the differences fit i32 and `vpmuldq`'s i64 products and their
/// difference are exact.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn fan_tests(
    ring: [u8; 4],
    ok: i32,
    xi: std::arch::x86_64::__m128i,
    yi: std::arch::x86_64::__m128i,
    txi: i32,
    tyi: i32,
    n: usize,
) -> (u32, u32) {
    use std::arch::x86_64::*;
    let three = _mm_set1_epi32(3);
    let ia = _mm_and_si128(
        _mm_cvtepu8_epi32(_mm_cvtsi32_si128(i32::from_le_bytes(ring))),
        three,
    );
    let ib = _mm_shuffle_epi32::<0b00_11_10_01>(ia);
    let pick = |v: __m128i, i: __m128i| _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(v), i));
    let (xt, yt) = (_mm_set1_epi32(txi), _mm_set1_epi32(tyi));
    let wide =
        |v: __m128i, i: __m128i, t: __m128i| _mm256_cvtepi32_epi64(_mm_sub_epi32(pick(v, i), t));
    let (dxa, dya) = (wide(xi, ia, xt), wide(yi, ia, yt));
    let (dxb, dyb) = (wide(xi, ib, xt), wide(yi, ib, yt));
    let area = _mm256_sub_epi64(_mm256_mul_epi32(dxa, dyb), _mm256_mul_epi32(dya, dxb));
    let zero = _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(
        area,
        _mm256_setzero_si256(),
    ))) as u32;
    let neg = _mm256_movemask_pd(_mm256_castsi256_pd(area)) as u32;
    let okv = _mm_set1_epi32(ok);
    let both = _mm_and_si128(_mm_srlv_epi32(okv, ia), _mm_srlv_epi32(okv, ib));
    let snapped = _mm_movemask_ps(_mm_castsi128_ps(_mm_slli_epi32::<31>(both))) as u32;
    (snapped & !zero & ((1u32 << n) - 1), neg)
}

/// Projects, culls and classifies tetrahedron `t`, appending its fan triangles to `out`;
/// returns its code (see [`render`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn project_tet(
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    pre: &Prepass,
    t: usize,
    perspective: bool,
    mode: AttrMode,
    shading: &Shading,
    w: usize,
    h: usize,
    out: &mut Chunk,
) -> u8 {
    let scalar_range = || {
        let sc = mesh.scalar();
        min_max(mesh.tets()[t].iter().map(|&v| sc[v as usize]))
    };
    let tag_of = |l_fan: f64| match shading {
        Shading::Segment(Method::Adaptive(m)) => {
            let (lo, hi) = scalar_range();
            m.primitive_tag(lo, hi, mesh.thickness()[t].max(l_fan))
        }
        _ => 0,
    };
    // In front of the near plane (what `near_cell` tests first, on the same depths)?
    let tet = mesh.tets()[t];
    let vr = tet.map(|v| &pre.verts[v as usize]);
    let pj = vr.map(|v| pre.proj(v));
    let front = pj.iter().all(|q| match q {
        Some(v) if perspective => v.2 > 0.0,
        Some(v) => v.2 >= 0.0,
        None => false,
    });
    // In front but reaching beyond `MAX_COORD` (or not a number): drawn per pixel too.
    let far = front && pj.iter().flatten().any(|v| !beside_image(v.0, v.1));
    match if front && !far {
        Near::Front
    } else {
        near_cell(mesh, cam, t, perspective, far)
    } {
        Near::Front => {}
        Near::Behind => return 1,
        Near::Cut(cell, pixels) => {
            let (lo, hi) = scalar_range();
            if invisible(tf, lo, hi) {
                return 0;
            }
            let Some(bbox) = pixels else { return 1 };
            let tag = tag_of(0.0);
            out.push(Tri {
                xi: [0; 3],
                yi: [0; 3],
                plane: [[0.0; 4]; 3],
                lo: [0.0; 4],
                hi: [0.0; 4],
                bbox,
                tag,
                near: out.near.len() as u32,
            });
            out.near.push(cell);
            return if far { 6 } else { 5 } | (((tag & 3) as u8) << 4);
        }
    }
    let (s, sp) = match cull_pre(tf, pre, vr, perspective, w, h) {
        Ok(v) => v,
        Err(code) => return code,
    };
    // (Bound here, not returned through a `Result`: two 688-byte copies a tet fewer.)
    let p = vr.map(|v| v.p);
    let fan = classify(cam, p, s, sp);
    // A method that picks its path per tetrahedron: from the range of its vertex scalars
    // and a bound of every segment's length through it (its thickness, or a fan vertex's
    // thick-vertex length where rounding puts that above).
    let tag = tag_of(
        fan.ring[..fan.count]
            .iter()
            .fold(fan.thick.l, |a, v| a.max(v.l))
            .max(0.0),
    );
    let n = fan.count;
    if n > 0 {
        let attr_of = |v: &FanVertex| match (mode, shading) {
            (AttrMode::Rgba, Shading::VertexLinear(m)) => {
                if v.l > 0.0 {
                    m.integrate(v.sf, v.sb, v.l).to_array()
                } else {
                    [0.0; 4]
                }
            }
            _ => mode.vertex(v),
        };
        // The fan is a ring around the thick vertex: triangle k is (thick, ring k,
        // ring k + 1), ring k being its vertex 1 ([`classify`]), so each vertex's snapping
        // and attributes are made once (the same values as per triangle: the unit test
        // `project_chunk_equals_the_shared_path_*` checks the triangles against
        // `make_tri`'s).
        let thick = &fan.thick;
        let (st, at) = (snap_vert(thick), attr_of(thick));
        let sr: [SnapVert; 4] = std::array::from_fn(|k| snap_vert(&fan.ring[k]));
        let ar: [[f64; 4]; 4] = std::array::from_fn(|k| attr_of(&fan.ring[k]));
        for k in 0..n {
            let u = fan.next(k);
            if let Some(sn) = snap_verts([&st, &sr[k], &sr[u]], w, h) {
                if sn.covers_none() {
                    // Counted, not drawn (no record, no bin).
                    out.empty += 1;
                    continue;
                }
                let v = [thick, &fan.ring[k], &fan.ring[u]];
                let a = [at, ar[k], ar[u]];
                out.push(tri_planes(v, a, mode, tag, sn));
            }
        }
    }
    let code = match fan.class {
        Class::One => 2,
        Class::Two => 3,
        Class::Degenerate => 4,
    };
    // The path (the tag's low two bits) beside the code.
    code | (((tag & 3) as u8) << 4)
}

/// Culls tetrahedron `t` (code 0: invisible under the TF, 1: off-screen or, in
/// perspective, reaching behind the eye) or projects and classifies it (SPEC §3): the rules
/// that the CPU and the GPU renderer share.
pub(crate) fn cull_and_classify(
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    t: usize,
    perspective: bool,
    w: usize,
    h: usize,
) -> Result<Fan, u8> {
    let pos = mesh.positions();
    let tet = mesh.tets()[t];
    let s = tet.map(|v| mesh.scalar()[v as usize]);
    let (lo, hi) = min_max(s.iter().copied());
    if invisible(tf, lo, hi) {
        return Err(0);
    }
    let p = tet.map(|v| DVec3::from(pos[v as usize]));
    let pj = p.map(|q| cam.project(q));
    classify_projected(cam, p, s, pj, perspective, w, h)
}

/// The culling of [`cull_and_classify`] from the frame's [`Prepass`] records of the tet's
/// vertices (the same results): the scalars and projections of a tet to classify.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn cull_pre(
    tf: &TransferFunction,
    pre: &Prepass,
    vr: [&VertRec; 4],
    perspective: bool,
    w: usize,
    h: usize,
) -> Result<([f64; 4], [(f64, f64, f64); 4]), u8> {
    let s = vr.map(|v| v.xyds[3]);
    let (lo, hi) = min_max(s.iter().copied());
    // Positive extinction at the smallest or largest scalar: visible, as `invisible`
    // finds first; otherwise its full test.
    let lit = (0..4).any(|k| vr[k].lit && (s[k] == lo || s[k] == hi));
    if !lit && invisible(tf, lo, hi) {
        return Err(0);
    }
    let pj = vr.map(|v| pre.proj(v));
    Ok((s, screen_cull(pj, perspective, w, h)?))
}

/// The screen culling and classification of [`cull_and_classify`], from the vertices'
/// positions `p`, scalars `s` and projections `pj`.
#[inline(always)]
fn classify_projected(
    cam: &Camera,
    p: [DVec3; 4],
    s: [f64; 4],
    pj: [Option<(f64, f64, f64)>; 4],
    perspective: bool,
    w: usize,
    h: usize,
) -> Result<Fan, u8> {
    Ok(classify(cam, p, s, screen_cull(pj, perspective, w, h)?))
}

/// The screen culling of [`cull_and_classify`] (code 1: off-screen or, in perspective,
/// reaching behind the eye): the projected vertices to classify.
#[inline(always)]
fn screen_cull(
    pj: [Option<(f64, f64, f64)>; 4],
    perspective: bool,
    w: usize,
    h: usize,
) -> Result<[(f64, f64, f64); 4], u8> {
    let mut sp = [(0.0, 0.0, 0.0); 4];
    for k in 0..4 {
        match pj[k] {
            Some(v) if v.2 > 0.0 || !perspective => sp[k] = v,
            _ => return Err(1),
        }
    }
    let (x0, x1) = min_max(sp.iter().map(|v| v.0));
    let (y0, y1) = min_max(sp.iter().map(|v| v.1));
    if x1 < 0.0 || y1 < 0.0 || x0 > w as f64 || y0 > h as f64 {
        return Err(1);
    }
    Ok(sp)
}

struct RasterCtx<'a> {
    cam: &'a Camera,
    /// `vertex-linear`'s exact method: the colour of a near-plane cell's fragments there.
    exact: Option<&'a Method>,
    mode: AttrMode,
    fb: Framebuffer,
    /// [`PtOptions::front_to_back`].
    front_to_back: bool,
    tw: usize,
    w: usize,
    h: usize,
}

struct TileVisit<'a> {
    ctx: &'a RasterCtx<'a>,
    ti: usize,
    list: &'a [u32],
    chunk: &'a Chunk,
    px: &'a mut [[f32; 4]],
    cov: &'a mut [f32],
    occ: &'a mut Occlusion,
}

impl MethodVisitor for TileVisit<'_> {
    type Output = u64;
    fn visit<M: SegmentMethod>(self, m: &M) -> u64 {
        raster_tile(
            self.ctx,
            self.ti,
            self.list,
            self.chunk,
            self.px,
            self.cov,
            self.occ,
            &AsShader(m),
        )
    }
}

/// Turns interpolated attributes into fragment colours, a batch at a time.
trait Shader {
    /// True when the attributes are RGBA already (no segment to integrate).
    const RGBA: bool;
    /// True when each fragment carries its triangle's tag (`SegmentMethod::TAGGED`).
    const TAGGED: bool = false;
    fn shade(&self, segs: &[Segment], tags: &[u32], out: &mut [[f32; 4]]);
}

struct AsShader<'a, M>(&'a M);
impl<M: SegmentMethod> Shader for AsShader<'_, M> {
    const RGBA: bool = false;
    const TAGGED: bool = M::TAGGED;
    #[inline]
    fn shade(&self, segs: &[Segment], tags: &[u32], out: &mut [[f32; 4]]) {
        if M::TAGGED {
            self.0.integrate_tagged(segs, tags, out)
        } else {
            self.0.integrate_batch(segs, out)
        }
    }
}

struct Interpolated;
impl Shader for Interpolated {
    const RGBA: bool = true;
    fn shade(&self, _: &[Segment], _: &[u32], _: &mut [[f32; 4]]) {}
}

/// The speed-of-light integrand.
struct ConstantMethod([f32; 4]);
impl SegmentMethod for ConstantMethod {
    fn integrate(&self, _: f64, _: f64, _: f64) -> fits::Rgba {
        fits::Rgba::from_f32(self.0)
    }
    #[inline(always)]
    fn integrate_f32(&self, _: f32, _: f32, l: f32) -> [f32; 4] {
        // Depend on the input so the work per fragment is not optimised away entirely.
        let k = if l >= 0.0 { 1.0 } else { 0.0 };
        [self.0[0] * k, self.0[1] * k, self.0[2] * k, self.0[3] * k]
    }
}
impl Shader for ConstantMethod {
    const RGBA: bool = false;
    fn shade(&self, segs: &[Segment], _: &[u32], out: &mut [[f32; 4]]) {
        self.integrate_batch(segs, out)
    }
}

/// Fragments gathered before they are shaded and blended.
const FLUSH_FRAGMENTS: usize = 2048;

/// Fragments per step of the raster's attribute loops ([`tri_segments`]) and of a span's
/// pixel indices, and pixels per block of [`RasterAvx2::cover`].
const LANES: usize = 8;

/// Pixel indices per step of a span's index fill ([`raster_tile_body`]): one 256-bit
/// store, which covers most spans in one step (they average 4 to 8 pixels; at [`LANES`]
/// a step, 1.5 steps a span, each with its bounds check).
const IDX_STEP: usize = 16;

/// Capacity of the fragment buffers: a flush is due at [`FLUSH_FRAGMENTS`], one primitive
/// adds at most a tile's pixels, and a span's pixel indices write up to [`IDX_STEP`]
/// entries past a triangle's last, [`tri_segments`] up to [`LANES`] (overwritten later,
/// never shaded).
const FRAG_CAP: usize = FLUSH_FRAGMENTS + TILE * TILE + IDX_STEP;
const _: () = assert!(IDX_STEP >= LANES);

/// A run of fragments at consecutive pixels of one tile row: `len` pixels from tile pixel
/// `base` (one triangle's covered span of a row, or one pixel of a near-plane cell).
#[derive(Clone, Copy, Debug, Default)]
struct Span {
    base: u16,
    len: u16,
}

/// The fragments gathered before a flush (per-thread scratch, reused across tiles): fixed
/// buffers of [`FRAG_CAP`] entries, the first `n` valid (written by index, no push), and
/// the spans that place them, the first `ns` valid (fragment `k` of the buffers belongs to
/// the span whose lengths so far reach past `k`).
struct Frags {
    n: usize,
    /// Their segments (unless the shader's attributes are RGBA).
    segs: Box<[Segment; FRAG_CAP]>,
    /// Their tags (only for a `TAGGED` shader).
    tags: Box<[u32; FRAG_CAP]>,
    /// Their colours.
    rgba: Box<[[f32; 4]; FRAG_CAP]>,
    /// Their pixels in the tile, one by one (only for screen-linear segments, which
    /// [`tri_segments`] makes from them 8 at a time across a triangle's spans).
    idx: Box<[u16; FRAG_CAP]>,
    ns: usize,
    /// Their pixels in the tile, a span at a time.
    spans: Box<[Span; FRAG_CAP]>,
    /// The tile's opaque pixels and counts under [`PtOptions::front_to_back`] (the tile's
    /// own, copied in and out by [`raster_tile`]).
    occ: Occlusion,
}

/// A boxed array of `FRAG_CAP` copies of `v`, made on the heap (fixed-size buffers: their
/// bounds are constants in the raster loops, no length loaded; a 100 KB array is not
/// built on the stack first).
fn frag_buf<T: Clone>(v: T) -> Box<[T; FRAG_CAP]> {
    vec![v; FRAG_CAP]
        .into_boxed_slice()
        .try_into()
        .unwrap_or_else(|_| unreachable!("FRAG_CAP entries"))
}

impl Default for Frags {
    fn default() -> Self {
        Frags {
            n: 0,
            segs: frag_buf(Segment {
                sf: 0.0,
                sb: 0.0,
                l: 0.0,
            }),
            tags: frag_buf(0),
            rgba: frag_buf([0.0; 4]),
            idx: frag_buf(0),
            ns: 0,
            spans: frag_buf(Span::default()),
            occ: Occlusion::default(),
        }
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Option<Box<Frags>>> = const { std::cell::RefCell::new(None) };
}

/// Shades the gathered fragments (unless they carry RGBA already) and blends them into the
/// tile in the order they were gathered; returns their count and empties `f`.
#[inline(always)]
fn flush<S: Shader, V: RasterSimd, const F2B: bool>(
    ctx: &RasterCtx,
    shader: &S,
    f: &mut Frags,
    px: &mut [[f32; 4]],
) -> u64 {
    let n = f.n;
    if n == 0 {
        return 0;
    }
    let ns = f.ns;
    f.n = 0;
    f.ns = 0;
    if !S::RGBA {
        shader.shade(&f.segs[..n], &f.tags[..n], &mut f.rgba[..n]);
    }
    let px: &mut [[f32; 4]; TILE * TILE] = px.try_into().expect("a tile's pixels");
    // A span's pixels are consecutive and distinct: blended in a plain loop, in order.
    let mut k = 0;
    if F2B {
        // Under, front to back (f32 only: `render` asserts it), then the span's pixels
        // that became opaque marked, so that later fragments there are not made.
        let mut rest = &f.rgba[..n];
        for s in &f.spans[..ns] {
            let (b, len) = (s.base as usize, s.len as usize);
            let (src, r) = rest.split_at(len);
            rest = r;
            let dst = &mut px[b..b + len];
            let mut bits = 0u64;
            for (q, (d, src)) in dst.iter_mut().zip(src).enumerate() {
                blend_under(d, src);
                bits |= ((d[3] >= OPAQUE_ALPHA) as u64) << q;
            }
            f.occ.opaque[b / TILE] |= bits << (b % TILE);
        }
        k = n - rest.len();
    } else if ctx.fb == Framebuffer::F32 {
        // (The sources split off a span at a time: one bounds check each side a span.)
        let mut rest = &f.rgba[..n];
        for s in &f.spans[..ns] {
            let (b, len) = (s.base as usize, s.len as usize);
            let (src, r) = rest.split_at(len);
            rest = r;
            V::blend(&mut px[b..b + len], src);
        }
        k = n - rest.len();
    } else {
        for s in &f.spans[..ns] {
            let (b, len) = (s.base as usize, s.len as usize);
            for (d, src) in px[b..b + len].iter_mut().zip(&f.rgba[k..k + len]) {
                // An 8-bit target's blender sees the fragment's colour at the target's
                // precision: round the source too, then the blend result (with the source
                // unrounded the emulation differed from lavapipe's Rgba8Unorm blending by
                // 4e-3 mean, 10 levels max; rounded: 2.4e-5 mean, 1 level max; test
                // `gpu_u8_framebuffer_*`). (The same for f16, rounded to nearest;
                // lavapipe's Rgba16Float blender rounds toward zero instead: test
                // `gpu_f16_framebuffer_*`.)
                let src = src.map(|v| ctx.fb.round(v));
                let t = 1.0 - src[3];
                for c in 0..4 {
                    d[c] = ctx.fb.round(src[c] + t * d[c]);
                }
            }
            k += len;
        }
    }
    debug_assert_eq!(k, n);
    n as u64
}

/// `d = src + (1 − src.a)·d` per channel (premultiplied over), one pixel: a multiply then an
/// add per channel, unfused, as four lanes at once where SSE is there (x86_64's baseline;
/// the scalar loop compiled to a load, multiply, add and store per channel, 12
/// instructions per fragment), so the same bits either way.
#[inline(always)]
fn blend_over(d: &mut [f32; 4], src: &[f32; 4]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE is part of the x86_64 baseline; both pointers are 16 readable (and,
        // for `d`, writable) bytes of `[f32; 4]`s, and unaligned loads and stores are used.
        #[allow(unsafe_code)]
        unsafe {
            let s = _mm_loadu_ps(src.as_ptr());
            let t = _mm_set1_ps(1.0 - src[3]);
            let v = _mm_add_ps(s, _mm_mul_ps(t, _mm_loadu_ps(d.as_ptr())));
            _mm_storeu_ps(d.as_mut_ptr(), v);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let t = 1.0 - src[3];
        for c in 0..4 {
            d[c] = src[c] + t * d[c];
        }
    }
}

/// `d = d + (1 − d.a)·src` per channel (premultiplied under: `src` behind what `d` holds),
/// one pixel, a multiply then an add, unfused.
#[inline(always)]
fn blend_under(d: &mut [f32; 4], src: &[f32; 4]) {
    let t = 1.0 - d[3];
    for c in 0..4 {
        d[c] += t * src[c];
    }
}

/// Tetrahedra ahead in the visibility order whose vertex records are fetched (twice as
/// many ahead, their vertex indices): see [`render`].
const AHEAD: usize = 8;

/// Fetches the cache line holding `p` (a hint only).
#[inline(always)]
fn prefetch_line<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // SAFETY: SSE is part of the x86_64 baseline; a prefetch is only a hint and cannot
        // fault or change memory.
        #[allow(unsafe_code)]
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>((p as *const T).cast::<i8>())
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[inline(always)]
fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = (p as *const T).cast::<i8>();
        // SAFETY: SSE is part of the x86_64 baseline, so the intrinsic's target feature is
        // always present; a prefetch is only a hint and cannot fault or change memory.
        #[allow(unsafe_code)]
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64));
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(128));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[inline]
fn round_u8(v: f32) -> f32 {
    (v.clamp(0.0, 1.0) * 255.0).round() / 255.0
}

/// The fragments of a near-plane cell in the pixel box `b` of tile `(ox, oy)`: each pixel's
/// ray intersected with the cell (exact entry, exit and length, whatever the
/// interpolation mode).
#[inline(never)]
fn near_fragments<S: Shader>(
    ctx: &RasterCtx,
    cell: &NearCell,
    tag: u32,
    b: [i32; 4],
    (ox, oy): (usize, usize),
    f: &mut Frags,
    cov: &mut [f32],
) {
    for j in b[1]..=b[3] {
        for i in b[0]..=b[2] {
            let r = ctx.cam.ray_at(i as f64 + 0.5, j as f64 + 0.5);
            let Some(seg) = cell.segment(r.origin, r.dir) else {
                continue;
            };
            let p = (j as usize - oy) * TILE + (i as usize - ox);
            if ctx.front_to_back && f.occ.opaque[p / TILE] >> (p % TILE) & 1 == 1 {
                f.occ.fragments += 1;
                continue;
            }
            let n = f.n;
            f.spans[f.ns] = Span {
                base: p as u16,
                len: 1,
            };
            f.ns += 1;
            cov[p] = 1.0;
            if S::TAGGED {
                f.tags[n] = tag;
            }
            if S::RGBA {
                // `vertex-linear`: the exact colour (the cell has no thick vertex).
                let m = ctx
                    .exact
                    .expect("RGBA attributes come with vertex-linear's method");
                f.rgba[n] = m
                    .integrate(seg.sf as f64, seg.sb as f64, seg.l as f64)
                    .to_f32();
            } else {
                f.segs[n] = seg;
            }
            f.n = n + 1;
        }
    }
}

/// Rasterises the triangles `list` (indices into the chunk's, back to front) into tile `ti`
/// (compiled for AVX2 where the CPU has it).
#[allow(clippy::too_many_arguments)]
fn raster_tile<S: Shader>(
    ctx: &RasterCtx,
    ti: usize,
    list: &[u32],
    chunk: &Chunk,
    px: &mut [[f32; 4]],
    cov: &mut [f32],
    occ: &mut Occlusion,
    shader: &S,
) -> u64 {
    // Per-thread scratch buffers, reused across tiles and chunks (no allocation per call).
    let mut f = SCRATCH
        .with(|s| s.borrow_mut().take())
        .unwrap_or_else(|| Box::new(Frags::default()));
    f.n = 0;
    f.ns = 0;
    // The tile's opaque pixels (and counts) travel with the scratch through the raster.
    if ctx.front_to_back {
        f.occ = *occ;
    }
    // Screen-linear segments or not, as a constant of the body (a flag tested per span
    // otherwise).
    // Front to back too (the default body without its tests).
    let screen = !S::RGBA && ctx.mode != AttrMode::Perspective;
    let n = match (screen, ctx.front_to_back) {
        (true, false) => {
            raster_tile_dispatch::<S, true, false>(ctx, ti, list, chunk, px, cov, shader, &mut f)
        }
        (false, false) => {
            raster_tile_dispatch::<S, false, false>(ctx, ti, list, chunk, px, cov, shader, &mut f)
        }
        (true, true) => {
            raster_tile_dispatch::<S, true, true>(ctx, ti, list, chunk, px, cov, shader, &mut f)
        }
        (false, true) => {
            raster_tile_dispatch::<S, false, true>(ctx, ti, list, chunk, px, cov, shader, &mut f)
        }
    };
    if ctx.front_to_back {
        *occ = f.occ;
    }
    SCRATCH.with(|s| *s.borrow_mut() = Some(f));
    n
}

/// [`raster_tile_body`] compiled for AVX2 + FMA with 256-bit vectors ([`RasterAvx2`])
/// where the CPU has them, else for the baseline with [`RasterBase`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn raster_tile_dispatch<S: Shader, const SCREEN: bool, const F2B: bool>(
    ctx: &RasterCtx,
    ti: usize,
    list: &[u32],
    chunk: &Chunk,
    px: &mut [[f32; 4]],
    cov: &mut [f32],
    shader: &S,
    f: &mut Frags,
) -> u64 {
    #[cfg(target_arch = "x86_64")]
    if fits::simd::avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
        #[allow(unsafe_code)]
        return unsafe {
            raster_tile_avx2::<S, SCREEN, F2B>(ctx, ti, list, chunk, px, cov, shader, f)
        };
    }
    raster_tile_body::<S, SCREEN, RasterBase, F2B>(ctx, ti, list, chunk, px, cov, shader, f)
}

/// [`raster_tile_body`] for AVX2 + FMA CPUs (as `fits::simd::dispatch_fn` compiles it,
/// the upper halves of the vector registers cleared on return), its rows' edge functions
/// one 256-bit vector: the only place where [`RasterAvx2`] is used.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn raster_tile_avx2<S: Shader, const SCREEN: bool, const F2B: bool>(
    ctx: &RasterCtx,
    ti: usize,
    list: &[u32],
    chunk: &Chunk,
    px: &mut [[f32; 4]],
    cov: &mut [f32],
    shader: &S,
    f: &mut Frags,
) -> u64 {
    let n =
        raster_tile_body::<S, SCREEN, RasterAvx2, F2B>(ctx, ti, list, chunk, px, cov, shader, f);
    std::arch::x86_64::_mm256_zeroupper();
    n
}

/// `v.max(lo).min(hi)` for `lo < 0 < hi` or any `lo ≤ hi` apart from signed zeros
/// (NaN gives `lo`), as compare and select, which vectorises (`f32::max` does not here):
/// exactly x86's `maxps(v, lo)` then `minps(hi, v)` (the first operand where the compare
/// holds, else the second, NaN included), one instruction each in the AVX2 path.
#[inline(always)]
fn clamp_attr(v: f32, lo: f32, hi: f32) -> f32 {
    let v = if v > lo { v } else { lo };
    if hi < v { hi } else { v }
}

/// The segments of the fragments at tile pixels `idx` (all but the last [`LANES`] entries,
/// which are slack), [`LANES`] at a time by [`block_segments`]: compiled apart for AVX2 and
/// FMA where the CPU has them (inlined into the large raster loop, the compiler vectorised
/// it only 2 lanes wide), with fused multiply-adds there; without them unfused (a software
/// `fma` a fragment would cost more than the raster).
#[inline(always)]
fn tri_segments(tp: &TilePlanes, lo: &[f32; 4], hi: &[f32; 4], idx: &[u16], out: &mut [Segment]) {
    #[cfg(target_arch = "x86_64")]
    {
        if fits::simd::avx2_fma() {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above).
            #[allow(unsafe_code)]
            unsafe {
                tri_segments_avx2(tp, lo, hi, idx, out)
            };
            return;
        }
    }
    tri_segments_portable::<false>(tp, lo, hi, idx, out)
}

/// [`tri_segments_portable`]`::<true>` (fused) in AVX2 intrinsics, [`LANES`] fragments a
/// step: the same operations in the same order per lane, so the same bits (unit test
/// `tile_planes_error_is_f32_rounding`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn tri_segments_avx2(
    tp: &TilePlanes,
    lo: &[f32; 4],
    hi: &[f32; 4],
    idx: &[u16],
    out: &mut [Segment],
) {
    // SAFETY: this function is compiled for AVX2 and entered only where the CPU has it.
    #[allow(unsafe_code)]
    unsafe {
        tri_segments_lanes(tp, lo, hi, idx, out)
    }
}

/// [`tri_segments_avx2`]'s body, inlined into its callers: into [`raster_tile_avx2`]
/// through [`RasterAvx2::segments`] (no call and argument set-up a triangle visit, ~50
/// instructions: trumpet-size's visits average 9.6 fragments).
///
/// # Safety
///
/// Only where the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_code)]
unsafe fn tri_segments_lanes(
    tp: &TilePlanes,
    lo: &[f32; 4],
    hi: &[f32; 4],
    idx: &[u16],
    out: &mut [Segment],
) {
    use std::arch::x86_64::*;
    // SAFETY: the CPU has AVX2 and FMA (the precondition); the comments at the loads and
    // stores below say why they are in bounds.
    #[allow(unsafe_code)]
    unsafe {
        let n = idx.len().min(out.len()) - LANES;
        // (Written out: as `map`s of closures, LLVM made a call of each.)
        let pl = &tp.pl;
        let c0 = [
            _mm256_set1_ps(pl[0][0]),
            _mm256_set1_ps(pl[0][1]),
            _mm256_set1_ps(pl[0][2]),
        ];
        let cx = [
            _mm256_set1_ps(pl[1][0]),
            _mm256_set1_ps(pl[1][1]),
            _mm256_set1_ps(pl[1][2]),
        ];
        let cy = [
            _mm256_set1_ps(pl[2][0]),
            _mm256_set1_ps(pl[2][1]),
            _mm256_set1_ps(pl[2][2]),
        ];
        let lo = [
            _mm256_set1_ps(lo[0]),
            _mm256_set1_ps(lo[1]),
            _mm256_set1_ps(lo[2]),
        ];
        let hi = [
            _mm256_set1_ps(hi[0]),
            _mm256_set1_ps(hi[1]),
            _mm256_set1_ps(hi[2]),
        ];
        let mask = _mm256_set1_epi32(TILE as i32 - 1);
        let zero = _mm256_setzero_ps();
        let mut k = 0;
        while k < n {
            // Eight u16 pixel indices (k + 8 ≤ n + LANES ≤ idx.len()), one load widened.
            let i: &[u16; LANES] = idx[k..k + LANES].try_into().expect("LANES");
            // (In bounds: `i` is 8 u16, 16 readable bytes; an unaligned load is allowed.)
            let iv = _mm256_cvtepu16_epi32(_mm_loadu_si128(i.as_ptr().cast::<__m128i>()));
            // The pixel's column and row in the tile, exact in f32.
            let xc = _mm256_cvtepi32_ps(_mm256_and_si256(iv, mask));
            let yc = _mm256_cvtepi32_ps(_mm256_srli_epi32::<{ TILE.trailing_zeros() as i32 }>(iv));
            let mut a = [zero; 3];
            for c in 0..3 {
                // `cy·y + (cx·x + c0)`, two fused multiply-adds, as `block_segments::<true>`
                // computes it.
                let v = _mm256_fmadd_ps(cy[c], yc, _mm256_fmadd_ps(cx[c], xc, c0[c]));
                // `clamp_attr`: `if v > lo { v } else { lo }`, then `if hi < v { hi } else
                // { v }`, which are `maxps` and `minps` with these operands (the first
                // where the compare holds, else the second), NaN and signed zeros too.
                a[c] = _mm256_min_ps(hi[c], _mm256_max_ps(v, lo[c]));
            }
            // `l`: `if l > 0 { l } else { 0 }`, `maxps` likewise.
            a[2] = _mm256_max_ps(a[2], zero);
            // Interleaved to eight `Segment`s, three registers: the inverse of `poly`'s
            // stage 1 deinterleave. Float `8r + j` of the output is field `(8r + j) mod 3` of
            // segment `(8r + j) / 3`: each field is first permuted so that its segments sit
            // in the lanes they take in the three registers (`sf` in lanes 0, 3, 6 of the
            // first, 1, 4, 7 of the second, 2, 5 of the third, and so on round the fields),
            // then two blends a register pick them (12 instructions for 8 fragments, where
            // a 4 × 4 transpose per half and eight 16-byte stores took 20).
            let p0 = _mm256_permutevar8x32_ps(a[0], _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5));
            let p1 = _mm256_permutevar8x32_ps(a[1], _mm256_setr_epi32(5, 0, 3, 6, 1, 4, 7, 2));
            let p2 = _mm256_permutevar8x32_ps(a[2], _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7));
            let r0 = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(p0, p1), p2);
            let r1 = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(p0, p1), p2);
            let r2 = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(p0, p1), p2);
            let dst = &mut out[k..k + LANES];
            // (In bounds: `Segment` is three f32 (`#[repr(C)]`), so `dst`'s 8 elements are
            // 24 floats from its pointer, which may write all of them; unaligned stores are
            // allowed.)
            let base = dst.as_mut_ptr().cast::<f32>();
            _mm256_storeu_ps(base, r0);
            _mm256_storeu_ps(base.add(8), r1);
            _mm256_storeu_ps(base.add(16), r2);
            k += LANES;
        }
    }
}

/// [`tri_segments`] without SIMD: [`block_segments`] a block, fused (`FUSED`, the AVX2
/// path's bits, with `f32::mul_add`: for tests, or a CPU with FMA but not AVX2) or not.
#[inline(always)]
fn tri_segments_portable<const FUSED: bool>(
    tp: &TilePlanes,
    lo: &[f32; 4],
    hi: &[f32; 4],
    idx: &[u16],
    out: &mut [Segment],
) {
    let n = idx.len().min(out.len()) - LANES;
    let mut k = 0;
    while k < n {
        let i: &[u16; LANES] = idx[k..k + LANES].try_into().expect("LANES");
        let s: &mut [Segment; LANES] = (&mut out[k..k + LANES]).try_into().expect("LANES");
        block_segments::<FUSED>(tp, lo, hi, i, s);
        k += LANES;
    }
}

/// The segments of [`LANES`] fragments at tile pixels `idx`: `(Sf, Sb, l)` from the
/// tile's planes `tp` at the pixel centres (`cy·y + (cx·x + c0)`, as two fused
/// multiply-adds where `FUSED`, else `(c0 + cx·x) + cy·y` rounded at each step), clamped to
/// `[lo, hi]`, `l` at least 0; where `FUSED` the AVX2 path's operations in its order.
#[inline(always)]
fn block_segments<const FUSED: bool>(
    tp: &TilePlanes,
    lo: &[f32; 4],
    hi: &[f32; 4],
    idx: &[u16; LANES],
    out: &mut [Segment; LANES],
) {
    let pl = &tp.pl;
    let mut xc = [0.0f32; LANES];
    let mut yc = [0.0f32; LANES];
    for q in 0..LANES {
        let p = idx[q] as i32;
        xc[q] = (p & (TILE as i32 - 1)) as f32;
        yc[q] = (p >> TILE.trailing_zeros()) as f32;
    }
    let mut a = [[0.0f32; LANES]; 3];
    for c in 0..3 {
        for q in 0..LANES {
            let v = if FUSED {
                pl[2][c].mul_add(yc[q], pl[1][c].mul_add(xc[q], pl[0][c]))
            } else {
                pl[0][c] + pl[1][c] * xc[q] + pl[2][c] * yc[q]
            };
            a[c][q] = clamp_attr(v, lo[c], hi[c]);
        }
    }
    for q in 0..LANES {
        out[q] = Segment {
            sf: a[0][q],
            sb: a[1][q],
            l: if a[2][q] > 0.0 { a[2][q] } else { 0.0 },
        };
    }
}

/// A triangle's attribute planes relative to one tile, in f32: `[c0, cx, cy]`, each four
/// attributes, with `c0` the value at the centre of the tile's top-left pixel, so that the
/// attribute at the centre of tile pixel `(x, y)` (integers below [`TILE`], exact in f32)
/// is `(c0 + cx·x) + cy·y`. Made once a triangle visit, in f64 from the [`Tri`]'s planes
/// (which are relative to the screen's origin), then rounded: issue 10 goal 3, 8 f32 lanes
/// a step in [`tri_segments`] where the screen-relative planes took two 4-lane f64 halves
/// and a conversion. The f32 planes are relative to the tile so that the terms stay the
/// size of the attribute's values over a tile (a screen-relative `c0` is the plane
/// extrapolated to pixel (0, 0), which can be far larger and would cancel). Error per
/// attribute: the roundings of `c0`, `cx`, `cy` and of the two fused multiply-adds (with
/// AVX2 and FMA; else two products and two sums), each half an ulp of its value, a few
/// `2⁻²⁴·max(|c0|, 64·|cx|, 64·|cy|)` (measured worst 4.7 unfused, 3.7 fused, on random
/// planes, bound 8: unit test `tile_planes_error_is_f32_rounding`), where the f64
/// planes gave one rounding of the value. On the real blunt fin under VTK's camera,
/// `poly2` 1280×960, the image moved by RMSE 7.7e-8, max 2.7e-5 (a pixel where the TF is
/// steep); `poly2`'s own RGBA RMSE on issue 10's bluntfin segments is of order 1e-2.
///
/// Where an attribute's terms could overflow f32 (a triangle's [`planes_fit_f32`] false:
/// scalars near f32's limits, whose values at the pixels may still fit), its visits' segments
/// come from the f64 planes instead ([`tri_segments_f64`], the screen-relative planes'
/// arithmetic before the f32 planes; unit test `tile_planes_error_is_f32_rounding`, and
/// `tests/hostile.rs`' scalars at ±3·10³⁸).
#[derive(Clone, Copy, Debug)]
struct TilePlanes {
    /// `[c0, cx, cy]`, each four attributes.
    pl: [[f32; 4]; 3],
}

impl TilePlanes {
    /// The largest term an attribute's f32 planes may hold: 2¹²⁵, so that the sum of three
    /// such terms stays below f32's overflow at 2¹²⁸.
    const MAX_TERM: f64 = (1u128 << 125) as f64;

    #[inline(always)]
    fn new(pl: &[[f64; 4]; 3], (ox, oy): (usize, usize)) -> TilePlanes {
        let (x, y) = (ox as f64 + 0.5, oy as f64 + 0.5);
        let mut c0 = [0.0f32; 4];
        for c in 0..4 {
            c0[c] = (pl[0][c] + pl[1][c] * x + pl[2][c] * y) as f32;
        }
        TilePlanes {
            pl: [c0, pl[1].map(|v| v as f32), pl[2].map(|v| v as f32)],
        }
    }
}

/// A triangle visit's segments ([`tri_segments`]'s) from the f32 tile planes where `f32`
/// (the triangle's [`planes_fit_f32`]), else from the f64 planes.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn visit_segments<V: RasterSimd>(
    pl: &[[f64; 4]; 3],
    lo: &[f32; 4],
    hi: &[f32; 4],
    idx: &[u16],
    out: &mut [Segment],
    o: (usize, usize),
    f32: bool,
) {
    if f32 {
        V::segments(&TilePlanes::new(pl, o), lo, hi, idx, out)
    } else {
        tri_segments_f64(pl, lo, hi, idx, out, o)
    }
}

/// [`tri_segments`] from the screen-relative f64 planes `pl` of the tile at `o`: each
/// attribute `c0 + cx·x + cy·y` at the pixel centre in f64, rounded to f32 and clamped as
/// [`block_segments`] does; for the visits whose terms would overflow f32 (rare: cold).
#[cold]
#[inline(never)]
fn tri_segments_f64(
    pl: &[[f64; 4]; 3],
    lo: &[f32; 4],
    hi: &[f32; 4],
    idx: &[u16],
    out: &mut [Segment],
    (ox, oy): (usize, usize),
) {
    let n = idx.len().min(out.len()) - LANES;
    for (&p, s) in idx[..n].iter().zip(&mut out[..n]) {
        let p = p as usize;
        let (x, y) = ((ox + p % TILE) as f64 + 0.5, (oy + p / TILE) as f64 + 0.5);
        let a: [f32; 3] = std::array::from_fn(|c| {
            clamp_attr(
                (pl[0][c] + pl[1][c] * x + pl[2][c] * y) as f32,
                lo[c],
                hi[c],
            )
        });
        *s = Segment {
            sf: a[0],
            sb: a[1],
            l: if a[2] > 0.0 { a[2] } else { 0.0 },
        };
    }
}

/// How an edge bounds a row's span.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum EdgeKind {
    /// `E` grows to the right: the span starts at the first `k` with `E(k) ≥ 0`.
    Left,
    /// `E` falls to the right: the span ends at the last `k` with `E(k) ≥ 0`.
    Right,
    /// `E` is constant along the row: all or nothing.
    #[default]
    Flat,
}

/// One integer edge function `E(k) = r + inc·k` (`k` pixels from the box's left column)
/// walked down the rows (`r` grows by `down` per row): the bound `k` it puts on the row's
/// span, kept exact by a quotient and a remainder (Bresenham), so a row costs a few adds
/// instead of an integer division per edge.
#[derive(Clone, Copy, Debug, Default)]
struct EdgeWalk {
    kind: EdgeKind,
    /// `Left`: the smallest k with E(k) ≥ 0, `−⌊r/inc⌋`; `Right`: the largest, `⌊r/−inc⌋`;
    /// `Flat`: `r` itself.
    k: i64,
    /// Remainder of `r` by `m` (in `[0, m)`).
    s: i64,
    /// `|inc|`.
    m: i64,
    /// `down = qd·m + rd`, `0 ≤ rd < m` (for `Flat`, `qd = down`).
    qd: i64,
    rd: i64,
}

impl EdgeWalk {
    fn new(r: i64, inc: i64, down: i64) -> Self {
        if inc == 0 {
            return EdgeWalk {
                kind: EdgeKind::Flat,
                k: r,
                qd: down,
                ..EdgeWalk::default()
            };
        }
        let m = inc.abs();
        let (q, s) = div_floor(r, m);
        let (qd, rd) = div_floor(down, m);
        let (kind, k) = if inc > 0 {
            (EdgeKind::Left, -q)
        } else {
            (EdgeKind::Right, q)
        };
        EdgeWalk {
            kind,
            k,
            s,
            m,
            qd,
            rd,
        }
    }

    /// Moves to the next row: `r += down`.
    #[inline(always)]
    fn next_row(&mut self) {
        if self.kind == EdgeKind::Flat {
            self.k += self.qd;
            return;
        }
        self.s += self.rd;
        let carry = (self.s >= self.m) as i64;
        self.s -= carry * self.m;
        let dq = self.qd + carry;
        if self.kind == EdgeKind::Left {
            self.k -= dq;
        } else {
            self.k += dq;
        }
    }
}

/// `(r.div_euclid(m), r.rem_euclid(m))` for `m > 0`, exactly. Where both are below 2⁵²
/// the quotient is estimated by an f64 division (pipelined, where the six 64-bit integer
/// divisions of a triangle's three edges waited on each other) and corrected by at most
/// one: `r` and `m` are exact in f64 and the rounded quotient is within one of the floor.
#[inline(always)]
fn div_floor(r: i64, m: i64) -> (i64, i64) {
    const EXACT: i64 = 1 << 52;
    if r.abs() < EXACT && m < EXACT {
        let mut q = (r as f64 / m as f64).floor() as i64;
        let mut s = r - q * m;
        if s < 0 {
            q -= 1;
            s += m;
        } else if s >= m {
            q += 1;
            s -= m;
        }
        (q, s)
    } else {
        (r.div_euclid(m), r.rem_euclid(m))
    }
}

/// A triangle's covered pixels per row, from its edge functions: four f64 lanes, lanes 0
/// and 1 the edges that bound a row's span on the left (`E` grows to the right, or is
/// constant along the row), lanes 2 and 3 those that bound it on the right (an edge twice
/// where there is one). Lane `i` holds `E` at the box's left column of the current row,
/// exactly (an integer below 2⁵² in magnitude), `d` its step a row and `m` its step a
/// pixel in magnitude (2⁻⁴⁰ for a constant `E`). A row's span is then `k0 =
/// max(−⌊E₀/m₀⌋, −⌊E₁/m₁⌋)`, `k1 = min(⌊E₂/m₂⌋, ⌊E₃/m₃⌋)` (the pixels `k` with `E + m·k
/// ≥ 0`, resp. `E − m·k ≥ 0`; a constant `E < 0` gives `k0 ≥ 2⁴⁰`, empty): one division
/// and a few vector operations a row for all its edges, where the 8-pixel block tests
/// cost ~14 instructions a block and ~23 a row, and a third of the rows of thin
/// triangles tested empty. Exact: `E` and `m` are integers (or `m` a power of two) below
/// 2⁵³, and the correctly rounded quotient of two such integers is never rounded across
/// an integer (a non-integer `E/m` is at least `1/m` from the next integer, more than half
/// its spacing there), so its floor is `⌊E/m⌋`; the implementations agree bit for bit
/// (unit test `raster_avx2_equals_raster_base`). With it, per build ([`RasterAvx2`],
/// [`RasterBase`]), the raster's other vector steps.
trait RasterSimd: Copy {
    /// The rows of the triangle with snapped vertices `xi`, `yi` (positive orientation,
    /// [`Tri`]'s) in a box whose top-left pixel centre is `(px0, py0)` (subpixels) and
    /// last column `kw` (from its left column): its edge functions as [`raster_tile_body`]
    /// defines them, top-left rule included. `None` where the lanes cannot hold them: an
    /// `|E|` at the left column of the box's first row not below 2⁵¹ (then all rows' are
    /// below 2⁵², the steps a row being below 2³⁸ in 64 rows), or no edge falling to the
    /// right or all three (no positive area); the caller walks those exactly
    /// ([`EdgeWalk`]).
    fn setup(xi: &[i32; 3], yi: &[i32; 3], px0: i32, py0: i32, kw: i32) -> Option<Self>;
    /// The current row's `(−k0, k1)`, `k0` clamped to `[0, kw + 1]` and `k1` to `[−1, kw]`
    /// (empty where `k0 > k1`); then moves to the next row.
    fn next_row(&mut self) -> (i32, i32);
    /// [`tri_segments`] as this raster's build calls it.
    fn segments(tp: &TilePlanes, lo: &[f32; 4], hi: &[f32; 4], idx: &[u16], out: &mut [Segment]);
    /// [`blend_over`] of each `src` onto its `d` (as many of each), in order.
    fn blend(d: &mut [[f32; 4]], src: &[[f32; 4]]);
    /// Sets `cov` to 1 at the pixels whose bits are set in `rows` (a mask a tile row).
    fn cover(cov: &mut [f32; TILE * TILE], rows: &[u64; TILE]);
}

/// [`RasterSimd::cover`] bit by bit.
#[inline(always)]
fn cover_bits(cov: &mut [f32; TILE * TILE], rows: &[u64; TILE]) {
    for (r, &m) in rows.iter().enumerate() {
        let mut m = m;
        while m != 0 {
            cov[r * TILE + m.trailing_zeros() as usize] = 1.0;
            m &= m - 1;
        }
    }
}

/// The divisor lane of an edge constant along a row: `E / 2⁻⁴⁰` is `E·2⁴⁰` exactly,
/// `≥ 0` where `E ≥ 0` (no bound, a left edge's `k0 ≤ 0`) and `≤ −2⁴⁰` where `E ≤ −1`.
const FLAT_STEP: f64 = 1.0 / (1u64 << 40) as f64;

/// For each combination of right-bounding edges (bit `e`: edge `e`'s `E` falls to the
/// right), the edges of the lanes of [`RasterSimd`]: the left-bounding ones (or constant)
/// first, each side's two lanes repeating an edge where there is one. No edge or all
/// three falling: no triangle of positive area (the fallback takes them).
const ROW_LANES: [[usize; 4]; 8] = [
    [0, 0, 0, 0],
    [1, 2, 0, 0],
    [0, 2, 1, 1],
    [2, 2, 0, 1],
    [0, 1, 2, 2],
    [1, 1, 0, 2],
    [0, 0, 1, 2],
    [0, 0, 0, 0],
];

/// [`ROW_LANES`] as `vpermps` indices (an f64 lane two f32 lanes).
#[cfg(target_arch = "x86_64")]
const ROW_PERM: [[i32; 8]; 8] = {
    let mut p = [[0i32; 8]; 8];
    let mut k = 0;
    while k < 8 {
        let mut i = 0;
        while i < 4 {
            p[k][2 * i] = 2 * ROW_LANES[k][i] as i32;
            p[k][2 * i + 1] = 2 * ROW_LANES[k][i] as i32 + 1;
            i += 1;
        }
        k += 1;
    }
    p
};

/// [`RasterSimd`] as one 256-bit AVX2 vector a quantity: used only by [`raster_tile_avx2`],
/// a function compiled for AVX2 and entered only where the CPU has it (its methods are
/// inlined there; each `unsafe` block below relies on that).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct RasterAvx2 {
    e: std::arch::x86_64::__m256d,
    d: std::arch::x86_64::__m256d,
    m: std::arch::x86_64::__m256d,
    lo: std::arch::x86_64::__m256d,
    hi: std::arch::x86_64::__m256d,
}

#[cfg(target_arch = "x86_64")]
impl RasterSimd for RasterAvx2 {
    /// The three edges in i32 lanes (coordinates below 2²⁹ in magnitude, so are their
    /// differences; `E` in i64 by `vpmuldq`), the lanes permuted by [`ROW_PERM`]: the
    /// same values as [`RasterBase`]'s scalar loop.
    #[inline(always)]
    fn setup(xi: &[i32; 3], yi: &[i32; 3], px0: i32, py0: i32, kw: i32) -> Option<Self> {
        use std::arch::x86_64::*;
        // SAFETY: only in `raster_tile_avx2`, on a CPU with AVX2 (see the type); register
        // operations, and a 32-byte load of a `[i32; 8]` of `ROW_PERM` (unaligned loads
        // allowed).
        #[allow(unsafe_code)]
        unsafe {
            let x = _mm_setr_epi32(xi[0], xi[1], xi[2], xi[0]);
            let y = _mm_setr_epi32(yi[0], yi[1], yi[2], yi[0]);
            // Edge e from vertex e + 1 to e + 2 (lane 3 from vertex 0 to itself: flat, E =
            // −1, never used).
            let (xa, xc) = (
                _mm_shuffle_epi32::<0b00_00_10_01>(x),
                _mm_shuffle_epi32::<0b00_01_00_10>(x),
            );
            let (ya, yc) = (
                _mm_shuffle_epi32::<0b00_00_10_01>(y),
                _mm_shuffle_epi32::<0b00_01_00_10>(y),
            );
            let (dx, dy) = (_mm_sub_epi32(xc, xa), _mm_sub_epi32(yc, ya));
            let zero = _mm_setzero_si128();
            let flat = _mm_cmpeq_epi32(dy, zero);
            // Bias 0 on top edges (dy = 0, dx > 0) and left edges (dy < 0), else −1.
            let own = _mm_or_si128(
                _mm_cmplt_epi32(dy, zero),
                _mm_and_si128(flat, _mm_cmpgt_epi32(dx, zero)),
            );
            let bias = _mm_xor_si128(own, _mm_set1_epi32(-1));
            let w = |v: __m128i| _mm256_cvtepi32_epi64(v);
            let (pxd, pyd) = (
                _mm_sub_epi32(_mm_set1_epi32(px0), xa),
                _mm_sub_epi32(_mm_set1_epi32(py0), ya),
            );
            let row = _mm256_add_epi64(
                _mm256_sub_epi64(
                    _mm256_mul_epi32(w(dx), w(pyd)),
                    _mm256_mul_epi32(w(dy), w(pxd)),
                ),
                w(bias),
            );
            const LIM: i64 = 1 << 51;
            let small = _mm256_and_si256(
                _mm256_cmpgt_epi64(_mm256_set1_epi64x(LIM), row),
                _mm256_cmpgt_epi64(row, _mm256_set1_epi64x(-LIM)),
            );
            let falls = (_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(dy, zero))) & 7) as usize;
            if _mm256_movemask_pd(_mm256_castsi256_pd(small)) & 7 != 7 || falls == 0 || falls == 7 {
                return None;
            }
            // `E` to f64 exactly (|E| < 2⁵¹): its bits added to those of 2⁵² + 2⁵¹ are
            // that number plus `E`, from which 2⁵² + 2⁵¹ is subtracted.
            const MAGIC: f64 = 6_755_399_441_055_744.0;
            let magic = _mm256_set1_pd(MAGIC);
            let e = _mm256_sub_pd(
                _mm256_castsi256_pd(_mm256_add_epi64(row, _mm256_castpd_si256(magic))),
                magic,
            );
            let step = _mm256_set1_pd(SUBPIXEL);
            let d = _mm256_mul_pd(_mm256_cvtepi32_pd(dx), step);
            let m = _mm256_blendv_pd(
                _mm256_mul_pd(_mm256_cvtepi32_pd(_mm_abs_epi32(dy)), step),
                _mm256_set1_pd(FLAT_STEP),
                _mm256_castsi256_pd(w(flat)),
            );
            let p = _mm256_loadu_si256(ROW_PERM[falls].as_ptr().cast::<__m256i>());
            let perm =
                |v: __m256d| _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), p));
            let kw = kw as f64;
            Some(RasterAvx2 {
                e: perm(e),
                d: perm(d),
                m: perm(m),
                // Lanes 0 and 1 bound `−k0`, 2 and 3 `k1`.
                lo: _mm256_setr_pd(-kw - 1.0, -kw - 1.0, -1.0, -1.0),
                hi: _mm256_setr_pd(0.0, 0.0, kw, kw),
            })
        }
    }

    #[inline(always)]
    fn next_row(&mut self) -> (i32, i32) {
        use std::arch::x86_64::*;
        // SAFETY: as in `setup`; register operations only.
        #[allow(unsafe_code)]
        unsafe {
            let q = _mm256_round_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(
                _mm256_div_pd(self.e, self.m),
            );
            self.e = _mm256_add_pd(self.e, self.d);
            // Each side's smaller floor (lanes 0 and 1: `−k0`, the larger `k0`), clamped.
            let q = _mm256_min_pd(q, _mm256_permute_pd::<0b0101>(q));
            let k = _mm256_cvttpd_epi32(_mm256_min_pd(_mm256_max_pd(q, self.lo), self.hi));
            (_mm_cvtsi128_si32(k), _mm_extract_epi32::<2>(k))
        }
    }

    #[inline(always)]
    fn segments(tp: &TilePlanes, lo: &[f32; 4], hi: &[f32; 4], idx: &[u16], out: &mut [Segment]) {
        // SAFETY: as in `setup` (this CPU has AVX2: no run-time check a triangle).
        #[allow(unsafe_code)]
        unsafe {
            tri_segments_lanes(tp, lo, hi, idx, out)
        }
    }

    /// Two pixels a 256-bit vector: per lane `1 − a` (the pixel's source alpha broadcast
    /// within its half), an unfused multiply and add, as [`blend_over`] does: same bits.
    #[inline(always)]
    fn blend(d: &mut [[f32; 4]], src: &[[f32; 4]]) {
        use std::arch::x86_64::*;
        assert_eq!(d.len(), src.len());
        let (d2, d1) = d.split_at_mut(d.len() & !1);
        let (s2, s1) = src.split_at(d2.len());
        for (d, s) in d2.chunks_exact_mut(2).zip(s2.chunks_exact(2)) {
            // SAFETY: as in `setup`; `d` and `s` are two `[f32; 4]`s each, 32 readable (and,
            // for `d`, writable) bytes; unaligned loads and stores are allowed.
            #[allow(unsafe_code)]
            unsafe {
                let sv = _mm256_loadu_ps(s.as_ptr().cast::<f32>());
                let t = _mm256_sub_ps(_mm256_set1_ps(1.0), _mm256_permute_ps::<0xff>(sv));
                let v = _mm256_add_ps(
                    sv,
                    _mm256_mul_ps(t, _mm256_loadu_ps(d.as_ptr().cast::<f32>())),
                );
                _mm256_storeu_ps(d.as_mut_ptr().cast::<f32>(), v);
            }
        }
        for (d, s) in d1.iter_mut().zip(s1) {
            blend_over(d, s);
        }
    }

    /// Eight pixels a masked store.
    #[inline(always)]
    fn cover(cov: &mut [f32; TILE * TILE], rows: &[u64; TILE]) {
        use std::arch::x86_64::*;
        for (c, &m) in cov.chunks_exact_mut(TILE).zip(rows) {
            if m == 0 {
                continue;
            }
            // SAFETY: as in `setup`; each store writes the lanes of 8 of the row's 64 f32
            // (`c` is the row, blocks `8b..8b + 8`, `b < 8`), where the mask is set.
            #[allow(unsafe_code)]
            unsafe {
                let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
                let one = _mm256_set1_ps(1.0);
                for b in 0..TILE / LANES {
                    let v = _mm256_and_si256(_mm256_set1_epi32((m >> (LANES * b)) as i32), bit);
                    let mask = _mm256_cmpeq_epi32(v, bit);
                    _mm256_maskstore_ps(c.as_mut_ptr().add(LANES * b), mask, one);
                }
            }
        }
    }
}

/// [`RasterSimd`] in the baseline, plain f64 arrays (the same floors: exact either way).
#[derive(Clone, Copy)]
struct RasterBase {
    e: [f64; 4],
    d: [f64; 4],
    m: [f64; 4],
    kw: i32,
}

impl RasterSimd for RasterBase {
    #[inline(always)]
    fn setup(xi: &[i32; 3], yi: &[i32; 3], px0: i32, py0: i32, kw: i32) -> Option<Self> {
        let (px0, py0) = (px0 as i64, py0 as i64);
        let step = SUBPIXEL_I;
        let mut row = [0i64; 3];
        let mut down = [0f64; 3];
        let mut m = [FLAT_STEP; 3];
        let mut falls = 0usize;
        let mut small = true;
        for e in 0..3 {
            let (a, c) = ((e + 1) % 3, (e + 2) % 3);
            let (xa, ya) = (xi[a] as i64, yi[a] as i64);
            let dx = xi[c] as i64 - xa;
            let dy = yi[c] as i64 - ya;
            let bias = if (dy == 0 && dx > 0) || dy < 0 { 0 } else { -1 };
            row[e] = dx * (py0 - ya) - dy * (px0 - xa) + bias;
            down[e] = (dx * step) as f64;
            if dy != 0 {
                m[e] = (dy.abs() * step) as f64;
            }
            falls |= ((dy > 0) as usize) << e;
            small &= row[e].unsigned_abs() < 1 << 51;
        }
        if !small || falls == 0 || falls == 7 {
            return None;
        }
        let l = ROW_LANES[falls];
        Some(RasterBase {
            e: l.map(|e| row[e] as f64),
            d: l.map(|e| down[e]),
            m: l.map(|e| m[e]),
            kw,
        })
    }

    #[inline(always)]
    fn next_row(&mut self) -> (i32, i32) {
        // Quotients beyond ±2⁴⁰ clamped first (the floor of the clamp is the clamp of the
        // floor, and every bound lies within): `floor_small` needs them below 2⁵².
        const BIG: f64 = (1u64 << 40) as f64;
        let q: [i64; 4] = std::array::from_fn(|i| {
            let v = self.e[i] / self.m[i];
            // (Never NaN: `E` is finite, `m > 0`.)
            floor_small(v.clamp(-BIG, BIG))
        });
        for i in 0..4 {
            self.e[i] += self.d[i];
        }
        let kw = self.kw as i64;
        (
            q[0].min(q[1]).clamp(-kw - 1, 0) as i32,
            q[2].min(q[3]).clamp(-1, kw) as i32,
        )
    }

    #[inline(always)]
    fn segments(tp: &TilePlanes, lo: &[f32; 4], hi: &[f32; 4], idx: &[u16], out: &mut [Segment]) {
        tri_segments(tp, lo, hi, idx, out)
    }

    #[inline(always)]
    fn blend(d: &mut [[f32; 4]], src: &[[f32; 4]]) {
        for (d, s) in d.iter_mut().zip(src) {
            blend_over(d, s);
        }
    }

    #[inline(always)]
    fn cover(cov: &mut [f32; TILE * TILE], rows: &[u64; TILE]) {
        cover_bits(cov, rows)
    }
}

/// A row-span closure, passed through so that it may carry `#[inline(always)]` (an
/// attribute allowed on a closure argument, not on a `let`'s).
#[inline(always)]
fn inline_span<F: FnMut(usize, i32, i32)>(f: F) -> F {
    f
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn raster_tile_body<S: Shader, const SCREEN: bool, V: RasterSimd, const F2B: bool>(
    ctx: &RasterCtx,
    ti: usize,
    list: &[u32],
    chunk: &Chunk,
    px: &mut [[f32; 4]],
    cov: &mut [f32],
    shader: &S,
    f: &mut Frags,
) -> u64 {
    let (ox, oy) = ((ti % ctx.tw) * TILE, (ti / ctx.tw) * TILE);
    let (ex, ey) = (
        (ox + TILE).min(ctx.w) as i32 - 1,
        (oy + TILE).min(ctx.h) as i32 - 1,
    );
    let cov: &mut [f32; TILE * TILE] = cov.try_into().expect("a tile's coverage");
    // The pixels covered by triangles, a mask per tile row (set into `cov` at the end: a
    // few operations per span instead of a fill).
    let mut rowcov = [0u64; TILE];
    let mut fragments = 0u64;
    let tris = &chunk.tris[..];
    for (n, &k) in list.iter().enumerate() {
        // The list is in visibility order, not screen order: fetch ahead to hide the
        // cache misses on triangle records (a third of the raster time without it).
        if let Some(&ahead) = list.get(n + 8) {
            prefetch(&tris[ahead as usize]);
        }
        let t = &tris[k as usize];
        let x0 = t.bbox[0].max(ox as i32);
        let y0 = t.bbox[1].max(oy as i32);
        let x1 = t.bbox[2].min(ex);
        let y1 = t.bbox[3].min(ey);
        if x0 > x1 || y0 > y1 {
            continue;
        }
        // Front to back: nothing to add where the box's pixels are all opaque.
        if F2B
            && box_opaque(
                &f.occ.opaque,
                x0 as usize - ox,
                x1 as usize - ox,
                y0 as usize - oy,
                y1 as usize - oy,
            )
        {
            f.occ.visits += 1;
            continue;
        }
        if t.near < NOT_NEAR_F64 {
            let cell = &chunk.near[t.near as usize];
            near_fragments::<S>(ctx, cell, t.tag, [x0, y0, x1, y1], (ox, oy), f, cov);
            if f.n >= FLUSH_FRAGMENTS {
                fragments += flush::<S, V, F2B>(ctx, shader, f, px);
            }
            continue;
        }
        // Edge e runs from vertex e+1 to e+2 (opposite vertex e): E(p) = dx·(py − ay) −
        // dy·(px − ax), ≥ 0 inside for positive orientation with y down. Top edges have
        // dy = 0 and dx > 0, left edges dy < 0; the others exclude their own points (bias −1).
        let step = SUBPIXEL_I;
        let (px0, py0) = (x0 as i64 * step + step / 2, y0 as i64 * step + step / 2);
        let kw = (x1 - x0) as i64;
        let pl = &t.plane;
        // (`raster_tile` picks SCREEN as `!S::RGBA && ctx.mode != AttrMode::Perspective`.)
        let screen = SCREEN;
        let start = f.n;
        // The counts and buffers as locals (in registers; through `f` every write to a
        // buffer reloaded them).
        let (mut n, mut ns) = (f.n, f.ns);
        let (spans, idx, tags) = (&mut *f.spans, &mut *f.idx, &mut *f.tags);
        let (segs, rgba) = (&mut *f.segs, &mut *f.rgba);
        let occ = &mut f.occ;
        // The fragments of row `j`'s covered span `[first, last]` (pixels from `x0`), `bits`
        // the same pixels as a mask (bit `k`: pixel `x0 + k`; the 8-lane path's row mask as
        // it is, one shift into the tile row's coverage instead of a mask made per span).
        let cx0 = x0 as usize - ox;
        let mut span = inline_span(
            #[inline(always)]
            |r: usize, first: i32, last: i32| {
                // (`r < TILE`: the mask only spares a bounds check.)
                let r = r & (TILE - 1);
                // Front to back: the span without its opaque ends (none left: no span).
                let (first, last) = if F2B {
                    match trim_span(occ, r, cx0, first, last) {
                        Some(fl) => fl,
                        None => return,
                    }
                } else {
                    (first, last)
                };
                let len = (last - first + 1) as usize;
                let c = cx0 + first as usize;
                let base = r * TILE + c;
                rowcov[r] |= (u64::MAX >> (63 - (last - first) as u32)) << c;
                let n0 = n;
                spans[ns] = Span {
                    base: base as u16,
                    len: len as u16,
                };
                ns += 1;
                if S::TAGGED {
                    tags[n0..n0 + len].fill(t.tag);
                }
                if screen {
                    // Screen-linear (Sf, Sb, l): computed below for the whole triangle, from
                    // the pixel indices, written LANES at a time (a fixed-size block the
                    // compiler stores as one vector; the last block's slack is overwritten
                    // by the next span or never read).
                    // (A block at least: a loop tested at its end.)
                    let mut q = 0;
                    loop {
                        let d: &mut [u16; IDX_STEP] = (&mut idx[n0 + q..n0 + q + IDX_STEP])
                            .try_into()
                            .expect("IDX_STEP");
                        for (i, d) in d.iter_mut().enumerate() {
                            *d = (base + q + i) as u16;
                        }
                        q += IDX_STEP;
                        if q >= len {
                            break;
                        }
                    }
                } else {
                    let xs = x0 + first;
                    let yc = (r + oy) as f64 + 0.5;
                    for q in 0..len {
                        let xc = (xs + q as i32) as f64 + 0.5;
                        let mut a = [0.0f32; 4];
                        for c in 0..4 {
                            let v = pl[0][c] + pl[1][c] * xc + pl[2][c] * yc;
                            a[c] = (v as f32).max(t.lo[c]).min(t.hi[c]);
                        }
                        if S::RGBA {
                            rgba[n0 + q] = a;
                        } else {
                            let (zf, zb) = (1.0 / a[0] as f64, 1.0 / a[2] as f64);
                            let cos = ctx.cam.ray_at(xc, yc).dir.dot(ctx.cam.forward);
                            segs[n0 + q] = Segment {
                                sf: (a[1] as f64 * zf) as f32,
                                sb: (a[3] as f64 * zb) as f32,
                                l: ((zb - zf) / cos).max(0.0) as f32,
                            };
                        }
                    }
                }
                n = n0 + len;
            },
        );
        // (The box's pixel centres are on screen: in i32, far below 2³⁰ subpixels.)
        if let Some(mut rows) = V::setup(&t.xi, &t.yi, px0 as i32, py0 as i32, kw as i32) {
            // Each row's span from its edges' floors (`RasterSimd`), no pixel tested.
            // (`y1 < h`: no overflow; an exclusive range, fewer instructions a row.)
            for r in y0 as usize - oy..y1 as usize - oy + 1 {
                let (nk0, k1) = rows.next_row();
                if k1 + nk0 >= 0 {
                    span(r, -nk0, k1);
                }
            }
        } else {
            // Edge e runs from vertex e+1 to e+2 (opposite vertex e): E(p) = dx·(py − ay) −
            // dy·(px − ax), ≥ 0 inside for positive orientation with y down. Top edges have
            // dy = 0 and dx > 0, left edges dy < 0; the others exclude their own points
            // (bias −1). Each edge's E at the box's top-left pixel, per pixel right
            // (−dy·step) and per row down (dx·step).
            let mut row = [0i64; 3];
            let mut inc = [0i64; 3];
            let mut down = [0i64; 3];
            for e in 0..3 {
                let (a, c) = ((e + 1) % 3, (e + 2) % 3);
                let (xa, ya) = (t.xi[a] as i64, t.yi[a] as i64);
                let dx = t.xi[c] as i64 - xa;
                let dy = t.yi[c] as i64 - ya;
                let bias = if (dy == 0 && dx > 0) || dy < 0 { 0 } else { -1 };
                row[e] = dx * (py0 - ya) - dy * (px0 - xa) + bias;
                inc[e] = -dy * step;
                down[e] = dx * step;
            }
            let mut walk: [EdgeWalk; 3] =
                std::array::from_fn(|e| EdgeWalk::new(row[e], inc[e], down[e]));
            for j in y0..=y1 {
                // The covered span of this row, [k0, k1] from x0.
                let (mut k0, mut k1) = (0i64, kw);
                for w in &walk {
                    match w.kind {
                        EdgeKind::Left => k0 = k0.max(w.k),
                        EdgeKind::Right => k1 = k1.min(w.k),
                        EdgeKind::Flat => {
                            if w.k < 0 {
                                k1 = -1;
                            }
                        }
                    }
                }
                for w in &mut walk {
                    w.next_row();
                }
                if k0 <= k1 {
                    span(j as usize - oy, k0 as i32, k1 as i32);
                }
            }
        }
        if screen {
            // The triangle's fragments LANES at a time, whatever its rows' lengths (thin
            // triangles have rows of one or two pixels).
            visit_segments::<V>(
                pl,
                &t.lo,
                &t.hi,
                &idx[start..n + LANES],
                &mut segs[start..n + LANES],
                (ox, oy),
                t.near == NOT_NEAR,
            );
        }
        (f.n, f.ns) = (n, ns);
        // Fragments of several triangles are shaded together (shading does not read the
        // framebuffer) and blended in order, which keeps batches long for small triangles.
        if f.n >= FLUSH_FRAGMENTS {
            fragments += flush::<S, V, F2B>(ctx, shader, f, px);
        }
    }
    fragments += flush::<S, V, F2B>(ctx, shader, f, px);
    V::cover(cov, &rowcov);
    fragments
}

#[cfg(test)]
mod unit {
    use super::{
        AttrMode, CHUNK_TETS, Chunk, EXACT_INT, Frame, Prepass, PtOptions, Shading, ceil_small,
        centroid_order, cull_and_classify, div_floor, floor_small, make_tri, project_chunk, render,
        round_small,
    };
    use crate::camera::Camera;
    use crate::source::{MeshSource, load};
    use glam::DVec3;

    /// The tests' xorshift64 stream (fixed seed: the same cases every run).
    fn xorshift() -> impl FnMut() -> u64 {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }

    /// The hot projection path (`project_chunk`: prepass records, prefetches, the
    /// multiversioned loop) gives every tetrahedron the primitives of the shared path
    /// (`cull_and_classify` from the mesh, then `make_tri`), bit for bit, and the raster
    /// covers exactly the pixel centres inside the snapped triangles by their edge
    /// functions (counted by brute force). Regression test for issue 10 step 0: with the
    /// loop inlined into its AVX2 build, LLVM 22.1.2 (rustc 1.95.0) zeroed the thick vertex's
    /// `y` of the second triangle of some class 1 fans (2.4× the prototype's fragments).
    #[test]
    fn project_chunk_equals_the_shared_path_and_the_raster_the_edge_functions() {
        use crate::camera::Projection;
        let src = MeshSource::parse("prototype", None, None).unwrap();
        let mesh = load(&src, None, crate::generate::DEFAULT_SEED).unwrap();
        let b = mesh.bounds();
        let (w, h) = (160u32, 120u32);
        let (lo, hi) = (DVec3::from(b.min), DVec3::from(b.max));
        let framing = Camera::framing(lo, hi, w, h).unwrap();
        check_project_chunk(&mesh, &framing, AttrMode::Screen, true);
        // Perspective, close enough that part of the mesh is off the image (and some tets
        // are cut by the near plane or behind it: not compared, see below).
        let c = (lo + hi) * 0.5;
        let eye = c + (hi - lo) * DVec3::new(0.3, -0.45, 0.2);
        let persp = Projection::Perspective { fov_deg: 50.0 };
        let cam = Camera::look_at(eye, c, DVec3::Z, persp, w, h).unwrap();
        check_project_chunk(&mesh, &cam, AttrMode::Perspective, false);
        check_project_chunk(&mesh, &cam, AttrMode::Screen, false);
    }

    /// [`project_chunk_equals_the_shared_path_and_the_raster_the_edge_functions`] for one
    /// camera and attribute mode (`full`: also that tets of every kind are exercised and
    /// that the render's fragments are the edge functions'). Tets not in front of the near
    /// plane (their primitives from `near_cell`, which the shared path does not make) are
    /// left out of the comparison.
    fn check_project_chunk(mesh: &crate::mesh::Mesh, cam: &Camera, mode: AttrMode, full: bool) {
        let tf = fits::tf::builtin("smooth").unwrap();
        let (w, h) = (cam.width as usize, cam.height as usize);
        let perspective = matches!(
            cam.projection,
            crate::camera::Projection::Perspective { .. }
        );
        let order = centroid_order(mesh, cam);
        let pre = Prepass::new(mesh, &tf, cam);
        let shading = Shading::Constant([0.1, 0.1, 0.1, 0.1]);
        let (tw, th) = (w.div_ceil(super::TILE), h.div_ceil(super::TILE));
        let fr = Frame {
            mesh,
            tf: &tf,
            cam,
            pre: &pre,
            perspective,
            mode,
            shading: &shading,
            w,
            h,
            tw,
            th,
        };
        let (mut got, mut got_empty) = (vec![], 0);
        let mut codes = [0usize; 6];
        for c in order.tets.chunks(CHUNK_TETS) {
            let (counts, chunk) = project_chunk(&fr, c);
            got.extend(
                chunk
                    .tris
                    .into_iter()
                    .filter(|t| t.near >= super::NOT_NEAR_F64),
            );
            got_empty += chunk.empty;
            for (a, b) in codes.iter_mut().zip(counts.code) {
                *a += b;
            }
        }
        // The portable loop (CPUs without AVX2) gives the same primitives and codes.
        let (mut port, mut port_codes) = (vec![], [0usize; 6]);
        for c in order.tets.chunks(CHUNK_TETS) {
            let (mut counts, mut chunk) = (super::Counts::default(), Chunk::new(0, tw, th));
            super::project_chunk_portable(&fr, c, &mut chunk, &mut counts);
            port.extend(
                chunk
                    .tris
                    .into_iter()
                    .filter(|t| t.near >= super::NOT_NEAR_F64),
            );
            for (a, b) in port_codes.iter_mut().zip(counts.code) {
                *a += b;
            }
        }
        assert_eq!(port_codes, codes, "portable codes");
        assert_eq!(port.len(), got.len(), "portable triangles");
        for (k, (g, e)) in got.iter().zip(&port).enumerate() {
            assert!(
                g.xi == e.xi && g.yi == e.yi && g.bbox == e.bbox && g.tag == e.tag,
                "triangle {k}: {g:?}, portable {e:?}"
            );
            let bits = |t: &super::Tri| {
                let mut v: Vec<u64> = t.plane.iter().flatten().map(|x| x.to_bits()).collect();
                v.extend(t.lo.iter().chain(&t.hi).map(|x| x.to_bits() as u64));
                v
            };
            assert_eq!(bits(g), bits(e), "triangle {k}: {g:?}, portable {e:?}");
        }
        let mut want = Chunk::new(0, tw, th);
        let (mut class1, mut empty) = (0, vec![]);
        let mut want_codes = [0usize; 6];
        for &t in &order.tets {
            let near = super::near_cell(mesh, cam, t as usize, perspective, false);
            if !matches!(near, super::Near::Front) {
                continue;
            }
            let fan = match cull_and_classify(mesh, &tf, cam, t as usize, perspective, w, h) {
                Ok(fan) => fan,
                Err(c) => {
                    want_codes[c as usize] += 1;
                    continue;
                }
            };
            want_codes[match fan.class {
                super::Class::One => 2,
                super::Class::Two => 3,
                super::Class::Degenerate => 4,
            }] += 1;
            class1 += (fan.class == super::Class::One) as usize;
            for tri in fan.tris() {
                let attr = tri.map(|v| mode.vertex(&v));
                if let Some(t) = make_tri(&tri, attr, mode, 0, w, h) {
                    if t.bbox[0] > t.bbox[2] || t.bbox[1] > t.bbox[3] {
                        empty.push(t);
                    } else {
                        want.push(t);
                    }
                }
            }
        }
        // (Codes 0 and 1 also come from tets not in front of the near plane.)
        assert_eq!(codes[2..5], want_codes[2..5], "codes");
        if full {
            assert!(class1 > 1000, "class 1 fans are exercised ({class1})");
            assert!(
                !empty.is_empty(),
                "triangles covering no pixel centre are exercised"
            );
        } else {
            assert!(codes[1] > 1000, "off-screen tets are exercised ({codes:?})");
        }
        assert_eq!(got.len(), want.tris.len(), "triangles");
        assert_eq!(got_empty, empty.len(), "triangles covering no pixel centre");
        // The pixel centres inside `e` by its edge functions, over the pixels around its
        // snapped vertices (not its box: each must lie in the box).
        let inside = |e: &super::Tri| {
            let lo = |c: &[i32; 3]| (c.iter().min().unwrap() >> 8) as i64 - 1;
            let hi = |c: &[i32; 3]| (c.iter().max().unwrap() >> 8) as i64 + 1;
            let mut n = 0u64;
            for j in lo(&e.yi).max(0)..=hi(&e.yi).min(h as i64 - 1) {
                for i in lo(&e.xi).max(0)..=hi(&e.xi).min(w as i64 - 1) {
                    let (px, py) = (i * 256 + 128, j * 256 + 128);
                    let c = (0..3).all(|v| {
                        let (a, c) = ((v + 1) % 3, (v + 2) % 3);
                        let (xa, ya) = (e.xi[a] as i64, e.yi[a] as i64);
                        let (dx, dy) = (e.xi[c] as i64 - xa, e.yi[c] as i64 - ya);
                        let bias = if (dy == 0 && dx > 0) || dy < 0 { 0 } else { -1 };
                        dx * (py - ya) - dy * (px - xa) + bias >= 0
                    });
                    let b = e.bbox.map(|v| v as i64);
                    assert!(
                        !c || (b[0]..=b[2]).contains(&i) && (b[1]..=b[3]).contains(&j),
                        "pixel ({i}, {j}) covered outside the box: {e:?}"
                    );
                    n += c as u64;
                }
            }
            n
        };
        for e in &empty {
            assert_eq!(
                inside(e),
                0,
                "a triangle with an empty box covers nothing: {e:?}"
            );
        }
        let mut covered = 0u64;
        for (k, (g, e)) in got.iter().zip(&want.tris).enumerate() {
            assert!(
                g.xi == e.xi && g.yi == e.yi && g.bbox == e.bbox,
                "triangle {k}: {g:?}, shared path {e:?}"
            );
            assert!(
                g.plane == e.plane && g.lo == e.lo && g.hi == e.hi,
                "triangle {k}: {g:?}, shared path {e:?}"
            );
            covered += inside(e);
        }
        if full {
            let (_, stats) = render(mesh, &tf, cam, &order, &shading, &PtOptions::default());
            assert_eq!(
                stats.fragments, covered,
                "fragments against the edge functions"
            );
        }
    }

    /// `fan_tests` against the scalar tests it replaced (the loop over `k < n` with the
    /// ring's next vertex, the snapped test and the i64 area), on random rings and
    /// coordinates up to the snapping's bound, equal ones among them.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fan_tests_equal_the_scalar_tests() {
        use std::arch::x86_64::*;
        if !fits::simd::avx2_fma() {
            return;
        }
        let mut rng = xorshift();
        const B: i64 = 256_000_000;
        for it in 0..200_000 {
            let mut c = || -> i32 {
                match rng() % 4 {
                    0 => (rng() % 7) as i32 - 3,
                    1 => [B, -B][(rng() % 2) as usize] as i32,
                    _ => ((rng() % (2 * B as u64 + 1)) as i64 - B) as i32,
                }
            };
            let (xs, ys): ([i32; 4], [i32; 4]) =
                (std::array::from_fn(|_| c()), std::array::from_fn(|_| c()));
            let (txi, tyi) = (c(), c());
            let ok = (rng() % 16) as i32 | if it % 2 == 0 { 15 } else { 0 };
            let (ring, n) = if it % 3 == 0 {
                let mut p = [0u8, 1, 2, 3];
                p.swap(0, (rng() % 4) as usize);
                p.swap(1, 1 + (rng() % 3) as usize);
                (p, 4)
            } else {
                let (a, b, c) = ((rng() % 4) as u8, (rng() % 4) as u8, (rng() % 4) as u8);
                ([a, b, c, a], 3)
            };
            let (mut draw, mut neg) = (0u32, 0u32);
            for k in 0..n {
                let a = ring[k] as usize & 3;
                let b = ring[if k + 1 == n { 0 } else { k + 1 }] as usize & 3;
                if (ok >> a) & (ok >> b) & 1 == 0 {
                    continue;
                }
                let (xt, yt) = (txi as i64, tyi as i64);
                let (xa, ya, xb, yb) = (xs[a] as i64, ys[a] as i64, xs[b] as i64, ys[b] as i64);
                let area = (xa - xt) * (yb - yt) - (ya - yt) * (xb - xt);
                if area != 0 {
                    draw |= 1 << k;
                    neg |= ((area < 0) as u32) << k;
                }
            }
            // SAFETY: the CPU has AVX2 and FMA (checked above); the loads read the
            // arrays' 16 bytes (unaligned loads are allowed).
            #[allow(unsafe_code)]
            let (d, g) = unsafe {
                let (xi, yi) = (
                    _mm_loadu_si128(xs.as_ptr().cast()),
                    _mm_loadu_si128(ys.as_ptr().cast()),
                );
                super::fan_tests(ring, ok, xi, yi, txi, tyi, n)
            };
            assert_eq!(d, draw, "{ring:?} {ok} {xs:?} {ys:?} {txi} {tyi}");
            assert_eq!(g & d, neg, "{ring:?} {ok} {xs:?} {ys:?} {txi} {tyi}");
        }
    }

    /// `Rays::at` (the camera's constants made once) gives `Camera::ray_at`'s rays bit
    /// for bit, under both projections, over and beyond the image.
    #[test]
    fn rays_equal_ray_at() {
        use crate::camera::Projection;
        let mut bits = xorshift();
        let mut rnd = move || (bits() >> 11) as f64 / (1u64 << 53) as f64;
        for proj in [
            Projection::Orthographic { height: 3.7 },
            Projection::Perspective { fov_deg: 30.0 },
            Projection::Perspective { fov_deg: 71.3 },
        ] {
            let eye = DVec3::new(2.35, -4.07, 2.19);
            let cam = Camera::look_at(eye, DVec3::ZERO, DVec3::Z, proj, 1280, 960).unwrap();
            let rays = super::classify::Rays::new(&cam);
            for _ in 0..20_000 {
                let (x, y) = (rnd() * 2000.0 - 300.0, rnd() * 1500.0 - 200.0);
                let (a, b) = (rays.at(x, y), cam.ray_at(x, y));
                assert_eq!(
                    a.origin.to_array().map(f64::to_bits),
                    b.origin.to_array().map(f64::to_bits)
                );
                assert_eq!(
                    a.dir.to_array().map(f64::to_bits),
                    b.dir.to_array().map(f64::to_bits)
                );
            }
        }
    }

    /// `pick_avx2` (the hot path's class tests, lanes at once) picks `pick_scalar`'s
    /// candidate: random projections, and coincident, collinear, axis-aligned and
    /// integer-grid ones (zero and tied areas), huge and tiny coordinates.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn pick_avx2_equals_pick_scalar() {
        use super::classify::{Pick, pick_avx2, pick_scalar};
        if !fits::simd::avx2_fma() {
            return;
        }
        let mut bits = xorshift();
        let mut rnd = move || (bits() >> 11) as f64 / (1u64 << 53) as f64;
        let mut seen = [0usize; 3];
        for case in 0..200_000 {
            let mut q = [(0.0, 0.0); 4];
            for p in &mut q {
                *p = match case % 6 {
                    // Small integer grid: many zero and tied areas.
                    0 | 1 => ((rnd() * 4.0).floor(), (rnd() * 4.0).floor()),
                    2 => (rnd() * 1e6 - 5e5, rnd() * 1e-9),
                    _ => (rnd() * 200.0 - 50.0, rnd() * 200.0 - 50.0),
                };
            }
            match case % 7 {
                1 => q[3] = q[(case / 7) % 3],
                2 => q[2] = (2.0 * q[1].0 - q[0].0, 2.0 * q[1].1 - q[0].1),
                3 => q[1].1 = q[0].1,
                4 => q = [q[0]; 4],
                _ => {}
            }
            let ext = {
                let (mut lo, mut hi) = (
                    (f64::INFINITY, f64::INFINITY),
                    (-f64::INFINITY, -f64::INFINITY),
                );
                for v in q {
                    lo = (lo.0.min(v.0), lo.1.min(v.1));
                    hi = (hi.0.max(v.0), hi.1.max(v.1));
                }
                ((hi.0 - lo.0).powi(2) + (hi.1 - lo.1).powi(2)).max(1e-300)
            };
            let want = pick_scalar(&q, ext);
            // SAFETY: the CPU supports AVX2 and FMA (checked above).
            #[allow(unsafe_code)]
            let got = unsafe { pick_avx2(&q, ext) };
            assert_eq!(got, want, "case {case}: {q:?}");
            seen[match want {
                Pick::One(_) => 0,
                Pick::Two(_) => 1,
                Pick::Neither => 2,
            }] += 1;
        }
        assert!(
            seen.iter().all(|&n| n > 10_000),
            "every outcome exercised: {seen:?}"
        );
    }

    /// `tri_planes_avx2` (the hot projection path on AVX2 CPUs) gives `tri_planes`'s
    /// triangles bit for bit in every attribute mode: random triangles and attributes, and
    /// the edge cases of its lane operations: zero determinants (coincident and collinear
    /// vertices), vertices at the snapping's limits (what `tri_planes` is given: `snap_tri`
    /// accepts only finite coordinates below `MAX_COORD`), signed zeros, NaN, infinite,
    /// huge, tiny and subnormal attributes (the clamp range's `min`/`max`, f32 conversion
    /// and `next_down`/`next_up`, NaNs' signs included), ties among the vertices'
    /// attributes.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn tri_planes_avx2_equals_tri_planes() {
        use super::{FanVertex, SnappedTri, Tri, tri_planes, tri_planes_avx2};
        if !fits::simd::avx2_fma() {
            return;
        }
        let mut bits = xorshift();
        let mut rnd = move || (bits() >> 11) as f64 / (1u64 << 53) as f64;
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            1e-300,
            -1e-300,
            1e300,
            -1e300,
            3.4e38,
            -3.5e38,
            1e-40,
            1e-46,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        let bits = |t: &Tri| {
            let mut v: Vec<u64> = t.plane.iter().flatten().map(|x| x.to_bits()).collect();
            v.extend(t.lo.iter().chain(&t.hi).map(|x| x.to_bits() as u64));
            v.extend(t.xi.iter().chain(&t.yi).chain(&t.bbox).map(|&x| x as u64));
            v.extend([t.tag as u64, t.near as u64]);
            v
        };
        let (mut checked, mut nan) = (0, 0);
        for case in 0..20_000 {
            let mut pos = [[0.0f64; 2]; 3];
            for p in &mut pos {
                *p = [rnd() * 200.0 - 50.0, rnd() * 200.0 - 50.0];
            }
            let edge = [0.0, -0.0, 1e-300, -1e-300, 0.5, 9.99e5, -9.99e5, 1e-9];
            match case % 8 {
                // Coincident, collinear and far vertices.
                1 => pos[2] = pos[1],
                2 => pos[2] = [2.0 * pos[1][0] - pos[0][0], 2.0 * pos[1][1] - pos[0][1]],
                3 => pos[1] = [9.99e5, -9.99e5],
                4 => pos[2][0] = edge[case / 8 % edge.len()],
                5 => pos[0] = [edge[case / 8 % edge.len()], edge[case / 64 % edge.len()]],
                _ => {}
            }
            let mut attr = [[0.0f64; 4]; 3];
            for a in attr.iter_mut().flatten() {
                *a = match case % 5 {
                    0 => special[(rnd() * special.len() as f64) as usize % special.len()],
                    1 => (rnd() - 0.5) * 1e-3,
                    _ => rnd() * 4.0 - 1.0,
                };
            }
            if case % 7 == 0 {
                // Ties: a vertex's attributes equal to another's.
                attr[2] = attr[case % 2];
            }
            let v: Vec<FanVertex> = pos
                .iter()
                .map(|p| FanVertex {
                    x: p[0],
                    y: p[1],
                    sf: 0.0,
                    sb: 0.0,
                    l: 0.0,
                    zf: 1.0,
                    zb: 1.0,
                })
                .collect();
            let vr = [&v[0], &v[1], &v[2]];
            let sn = || SnappedTri {
                xi: [case as i64, -7, 1 << 20],
                yi: [3, -(case as i64), 99],
                raster: [1, 2, 3, case as i64],
            };
            for mode in [AttrMode::Screen, AttrMode::Perspective, AttrMode::Rgba] {
                let tag = case as u32 & 3;
                let want = tri_planes(vr, attr, mode, tag, sn());
                // SAFETY: the CPU supports AVX2 and FMA (checked above).
                #[allow(unsafe_code)]
                let got = unsafe { tri_planes_avx2(vr, attr, mode, tag, sn()) };
                assert_eq!(
                    bits(&got),
                    bits(&want),
                    "case {case}, {mode:?}: {got:?}, scalar {want:?}"
                );
                checked += 1;
                nan += want.plane.iter().flatten().any(|x| x.is_nan()) as usize;
            }
        }
        assert_eq!(checked, 60_000);
        assert!(
            nan > 1000 && nan < 30_000,
            "NaN planes exercised, not most ({nan})"
        );
    }

    /// The f32 tile planes' attributes at the pixel centres are the f64 planes' within
    /// [`TilePlanes`]' error bound, fused and unfused, and the AVX2 `tri_segments` gives the
    /// portable fused one's bits (clamps, NaN and infinite planes included): random planes
    /// over six decades of value and gradient, tiles anywhere on a 4096² screen.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn tile_planes_error_is_f32_rounding() {
        use super::{
            LANES, RasterBase, TILE, TilePlanes, clamp_attr, tri_segments_portable, visit_segments,
        };
        use fits::Segment;
        // The bound, in units of `2⁻²⁴·max(|c0|, 64·|cx|, 64·|cy|)` of the tile planes: 4
        // by the rounding count in `TilePlanes`' docs, doubled for the sums' larger
        // intermediate terms (measured worst 4.7: printed).
        const ULPS: f64 = 8.0;
        let mut next = xorshift();
        let mut unit = move || (next() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut worst, mut wide) = ([0.0f64; 2], 0usize);
        let idx: Vec<u16> = (0..(TILE * TILE + LANES) as u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) % (TILE * TILE) as u32) as u16)
            .collect();
        for case in 0..400 {
            let (ox, oy) = (
                TILE * (unit() * 64.0) as usize,
                TILE * (unit() * 64.0) as usize,
            );
            let (x0, y0) = (ox as f64 + 0.5, oy as f64 + 0.5);
            let mut pl = [[0.0f64; 4]; 3];
            // One case in five near f32's limits: terms that overflow f32.
            let huge = case % 5 == 4;
            for c in 0..4 {
                let a = if huge {
                    1.0e38 * 10f64.powf(-unit())
                } else {
                    10f64.powf(6.0 * unit() - 3.0)
                };
                let g = a * 10f64.powf(3.0 * unit() - 3.0);
                let v = a * (2.0 * unit() - 1.0);
                pl[1][c] = g * (2.0 * unit() - 1.0);
                pl[2][c] = g * (2.0 * unit() - 1.0);
                pl[0][c] = v - pl[1][c] * x0 - pl[2][c] * y0;
            }
            if case % 50 == 7 {
                pl[1][1] = f64::NAN;
            }
            if case % 50 == 9 {
                pl[0][0] = f64::INFINITY;
            }
            let (lo, hi) = if case % 2 == 0 {
                ([f32::NEG_INFINITY; 4], [f32::INFINITY; 4])
            } else {
                // Clamps that bind on part of the tile.
                let c0 = |c: usize| pl[0][c] + pl[1][c] * x0 + pl[2][c] * y0;
                let lo = std::array::from_fn(|c| (c0(c) - (pl[1][c] * 16.0).abs()) as f32);
                let hi = std::array::from_fn(|c| (c0(c) + (pl[2][c] * 16.0).abs()) as f32);
                (lo, hi)
            };
            let seg0 = Segment {
                sf: 0.0,
                sb: 0.0,
                l: 0.0,
            };
            let mut got = vec![seg0; idx.len()];
            // The f32 planes where the terms at this tile fit (the per-triangle test,
            // `planes_fit_f32`, bounds them over the tiles with fragments).
            let fits = (0..3).all(|c| {
                let c0 = pl[0][c] + pl[1][c] * x0 + pl[2][c] * y0;
                let m = c0
                    .abs()
                    .max(64.0 * pl[1][c].abs())
                    .max(64.0 * pl[2][c].abs());
                m <= TilePlanes::MAX_TERM
            });
            let tp = fits.then(|| TilePlanes::new(&pl, (ox, oy)));
            // The machine's path (AVX2 and FMA here, where the CPU has them), and where the
            // f32 planes are taken the portable loop fused and unfused.
            visit_segments::<RasterBase>(&pl, &lo, &hi, &idx, &mut got, (ox, oy), fits);
            let portable = |fused: bool| {
                let tp = tp.as_ref()?;
                let mut v = vec![seg0; idx.len()];
                if fused {
                    tri_segments_portable::<true>(tp, &lo, &hi, &idx, &mut v);
                } else {
                    tri_segments_portable::<false>(tp, &lo, &hi, &idx, &mut v);
                }
                Some(v)
            };
            let (fused, unfused) = (portable(true), portable(false));
            let bits = |s: &Segment| [s.sf, s.sb, s.l].map(f32::to_bits);
            #[cfg(target_arch = "x86_64")]
            if fits::simd::avx2_fma() {
                let mut avx = vec![seg0; idx.len()];
                visit_segments::<super::RasterAvx2>(&pl, &lo, &hi, &idx, &mut avx, (ox, oy), fits);
                // The raster's and the dispatching path's bits, and with the f32 planes the
                // portable fused loop's.
                let want = fused.as_ref().unwrap_or(&got);
                for (k, ((a, b), c)) in avx.iter().zip(&got).zip(want).enumerate() {
                    if k + LANES >= idx.len() {
                        break;
                    }
                    assert_eq!(
                        bits(a),
                        bits(b),
                        "case {case}, fragment {k}: {a:?} vs {b:?}"
                    );
                    assert_eq!(
                        bits(a),
                        bits(c),
                        "case {case}, fragment {k}: {a:?} vs {c:?}"
                    );
                }
            }
            assert!(
                huge || case % 50 == 9 || fits,
                "case {case}: no tile planes"
            );
            if tp.is_none() {
                for (k, s) in got.iter().enumerate().take(idx.len() - LANES) {
                    let p = idx[k] as usize;
                    let (x, y) = ((ox + p % TILE) as f64 + 0.5, (oy + p / TILE) as f64 + 0.5);
                    for (c, g) in [s.sf, s.sb, s.l].into_iter().enumerate() {
                        // The f64 planes: the value rounded once, clamped (a NaN plane's NaN
                        // clamped to `lo`).
                        let v = pl[0][c] + pl[1][c] * x + pl[2][c] * y;
                        let want = clamp_attr(v as f32, lo[c], hi[c]);
                        let want = if c == 2 {
                            if want > 0.0 { want } else { 0.0 }
                        } else {
                            want
                        };
                        assert_eq!(g.to_bits(), want.to_bits(), "case {case}, pixel {p}");
                        wide += 1;
                    }
                }
                continue;
            }
            let tp = tp.unwrap();
            for (variant, segs) in [fused.unwrap(), unfused.unwrap()].iter().enumerate() {
                for (k, s) in segs.iter().enumerate().take(idx.len() - LANES) {
                    let p = idx[k] as usize;
                    let (x, y) = ((ox + p % TILE) as f64 + 0.5, (oy + p / TILE) as f64 + 0.5);
                    for (c, g) in [s.sf, s.sb, s.l].into_iter().enumerate() {
                        let v = pl[0][c] + pl[1][c] * x + pl[2][c] * y;
                        if v.is_nan() {
                            // A NaN plane's NaN clamped to `lo`, by either planes.
                            let want = clamp_attr(v as f32, lo[c], hi[c]);
                            let want = if c == 2
                                && want.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
                            {
                                0.0
                            } else {
                                want
                            };
                            assert_eq!(g.to_bits(), want.to_bits(), "case {case}, pixel {p}");
                            continue;
                        }
                        let want = v.clamp(lo[c] as f64, hi[c] as f64);
                        let want = if c == 2 { want.max(0.0) } else { want };
                        let m = (tp.pl[0][c].abs() as f64)
                            .max(64.0 * tp.pl[1][c].abs() as f64)
                            .max(64.0 * tp.pl[2][c].abs() as f64);
                        let ulps = (g as f64 - want).abs() / (m * 2f64.powi(-24));
                        worst[variant] = worst[variant].max(ulps);
                        assert!(
                            ulps <= ULPS,
                            "case {case}, pixel {p}, attribute {c}, fused {}: {g} against \
                             {want}, {ulps:.2} units (bound {ULPS})",
                            variant == 0
                        );
                    }
                }
            }
        }
        assert!(
            worst.iter().all(|&w| w > 0.5),
            "the cases exercise rounding (worst {worst:.2?} units)"
        );
        assert!(wide > 100_000, "the f64 planes exercised ({wide} values)");
        eprintln!("tile planes: worst error {worst:.3?} units of 2^-24·max term (fused, unfused)");
    }

    /// The inline roundings equal std's on halves, integers, their neighbours and at
    /// random, up to 2⁵².
    /// `RasterBase`'s row spans are the pixels inside the three edge functions (brute force,
    /// the i64 edge functions of `raster_tile_body`'s exact walk) on random triangles of
    /// either orientation, small, thin, flat-edged, huge and near the lanes' 2⁵¹ limit, and
    /// `RasterAvx2` (the AVX2 raster's) gives the same setups, spans, blends and coverage.
    #[test]
    fn raster_avx2_equals_raster_base() {
        use super::{RasterBase, RasterSimd, SUBPIXEL_I, TILE};
        #[cfg(target_arch = "x86_64")]
        let avx2 = fits::simd::avx2_fma();
        let mut next = xorshift();
        let (mut some, mut none, mut spans, mut empty) = (0, 0, 0, 0);
        for i in 0..40_000u32 {
            let (bx, by) = ((next() % 2000) as i64, (next() % 2000) as i64);
            let kw = (next() % TILE as u64) as i32;
            let rows = 1 + (next() % TILE as u64) as usize;
            let (px0, py0) = (bx * SUBPIXEL_I + 128, by * SUBPIXEL_I + 128);
            // Vertices around the box (small and thin triangles), at the snapping's limits,
            // or at distances where |E| is near 2⁵¹.
            let spread: i64 = match i % 8 {
                0 => 255_000_000,
                1 => 1 << 25,
                2 => 1 << 24,
                3 => 600,
                _ => 20_000,
            };
            let mut c = |o: i64| {
                (o + (next() % (2 * spread as u64 + 1)) as i64 - spread)
                    .clamp(-255_000_000, 255_000_000) as i32
            };
            let mut xi = [c(px0), c(px0), c(px0)];
            let mut yi = [c(py0), c(py0), c(py0)];
            match next() % 8 {
                // A flat edge, a vertical one, a degenerate triangle.
                0 => yi[1] = yi[0],
                1 => xi[2] = xi[1],
                2 => yi = [yi[0]; 3],
                _ => {}
            }
            let (x, y) = (&xi, &yi);
            let got = RasterBase::setup(x, y, px0 as i32, py0 as i32, kw);
            #[cfg(target_arch = "x86_64")]
            let mut got2 = if avx2 {
                let r = super::RasterAvx2::setup(x, y, px0 as i32, py0 as i32, kw);
                assert_eq!(r.is_some(), got.is_some(), "{x:?} {y:?}");
                r
            } else {
                None
            };
            let Some(mut rb) = got else {
                none += 1;
                continue;
            };
            some += 1;
            for r in 0..rows as i64 {
                let (nk0, k1) = rb.next_row();
                #[cfg(target_arch = "x86_64")]
                if let Some(ra) = &mut got2 {
                    assert_eq!(ra.next_row(), (nk0, k1), "row {r}: {x:?} {y:?}");
                }
                // Brute force.
                let inside = |k: i64| {
                    (0..3).all(|e| {
                        let (a, c) = ((e + 1) % 3, (e + 2) % 3);
                        let (xa, ya) = (xi[a] as i64, yi[a] as i64);
                        let (dx, dy) = (xi[c] as i64 - xa, yi[c] as i64 - ya);
                        let bias = if (dy == 0 && dx > 0) || dy < 0 { 0 } else { -1 };
                        let (qx, qy) = (px0 + k * SUBPIXEL_I, py0 + r * SUBPIXEL_I);
                        dx * (qy - ya) - dy * (qx - xa) + bias >= 0
                    })
                };
                let ks: Vec<i64> = (0..=kw as i64).filter(|&k| inside(k)).collect();
                if let (Some(&a), Some(&b)) = (ks.first(), ks.last()) {
                    assert_eq!(b - a + 1, ks.len() as i64, "an interval");
                    assert_eq!((-nk0 as i64, k1 as i64), (a, b), "row {r}: {x:?} {y:?}");
                    spans += 1;
                } else {
                    assert!(k1 + nk0 < 0, "row {r} empty: {x:?} {y:?} {nk0} {k1}");
                    empty += 1;
                }
            }
        }
        assert!(
            some > 10_000 && none > 2_000 && spans > 100_000 && empty > 100_000,
            "setups {some}, fallbacks {none}, spans {spans}, empty rows {empty}"
        );
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            use super::RasterAvx2;
            let mut f = || (next() % 1000) as f32 / 999.0;
            for len in 0..12 {
                let src: Vec<[f32; 4]> = (0..len).map(|_| [f(), f(), f(), f()]).collect();
                let d0: Vec<[f32; 4]> = (0..len).map(|_| [f(), f(), f(), f()]).collect();
                let (mut a, mut b) = (d0.clone(), d0);
                RasterBase::blend(&mut a, &src);
                RasterAvx2::blend(&mut b, &src);
                let bits =
                    |v: &[[f32; 4]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "blend of {len}");
            }
            for _ in 0..200 {
                let mut rows = [0u64; TILE];
                for r in &mut rows {
                    *r = match next() % 4 {
                        0 => 0,
                        1 => u64::MAX,
                        _ => next() & next(),
                    };
                }
                let start: Vec<f32> = (0..TILE * TILE)
                    .map(|k| (k % 3 == 0) as u8 as f32 * 0.5)
                    .collect();
                let (mut a, mut b) = (start.clone(), start);
                let a4: &mut [f32; TILE * TILE] = (&mut a[..]).try_into().unwrap();
                RasterBase::cover(a4, &rows);
                let b4: &mut [f32; TILE * TILE] = (&mut b[..]).try_into().unwrap();
                RasterAvx2::cover(b4, &rows);
                assert_eq!(a, b, "cover");
            }
        }
    }

    #[test]
    fn small_roundings_equal_std() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
        ];
        for k in [
            0.0f64,
            1.0,
            2.0,
            3.0,
            255.0,
            256.0,
            1e6,
            2.6e8,
            EXACT_INT / 2.0,
        ] {
            for h in [0.0, 0.5] {
                let v = k + h;
                for x in [v, -v] {
                    xs.extend([x, x.next_up(), x.next_down()]);
                }
            }
        }
        xs.push(EXACT_INT.next_down());
        xs.push(-EXACT_INT.next_down());
        let mut u = 0x2545_F491_4F6C_DD1Du64;
        for _ in 0..100_000 {
            u ^= u << 13;
            u ^= u >> 7;
            u ^= u << 17;
            let m = (u >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            xs.push(m * 2f64.powi((u % 53) as i32));
        }
        for x in xs {
            assert!(x.abs() < EXACT_INT);
            assert_eq!(round_small(x), x.round() as i64, "round {x}");
            assert_eq!(floor_small(x), x.floor() as i64, "floor {x}");
            assert_eq!(ceil_small(x), x.ceil() as i64, "ceil {x}");
        }
    }

    /// The f64 estimate's result is the integer division's, at the ends of its range, on
    /// both sides of multiples and at random.
    #[test]
    fn div_floor_equals_div_euclid() {
        let mut cases = vec![];
        let big = (1i64 << 52) - 1;
        for m in [1, 2, 3, 7, 255, 256, 65_536, 1 << 26, (1 << 40) + 3, big] {
            for r in [
                0,
                1,
                -1,
                m - 1,
                m,
                m + 1,
                -m,
                -m - 1,
                -m + 1,
                big,
                -big,
                big - 1,
            ] {
                cases.push((r, m));
            }
            for k in [-(big / m), big / m, 12_345] {
                for d in -2..=2 {
                    // (12,345·m overflows i64 for the largest m: skipped, not wrapped.)
                    if let Some(r) = k.checked_mul(m).and_then(|v| v.checked_add(d)) {
                        cases.push((r, m));
                    }
                }
            }
        }
        // Beyond 2⁵²: the integer path.
        cases.push((1 << 60, 3));
        cases.push((-(1 << 60) - 1, 1 << 53));
        let mut next = xorshift();
        for _ in 0..100_000 {
            let x = next();
            let r = (x as i64) >> (x % 40);
            let m = ((x >> 20) as i64 >> (x % 50 + 14)).max(1);
            cases.push((r, m));
        }
        for (r, m) in cases {
            assert_eq!(
                div_floor(r, m),
                (r.div_euclid(m), r.rem_euclid(m)),
                "{r} / {m}"
            );
        }
    }
}
