//! The segment: premultiplied RGBA of one ray segment, its composition rule, and the
//! [`SegmentMethod`] trait that every approximation implements (SPEC §1–2).

/// Premultiplied RGBA of one segment (or of a composited run of segments), in f64.
///
/// `r, g, b` are the emitted colour already multiplied by opacity (SPEC §1's `C`),
/// `a` is the opacity `α = 1 − exp(−τ)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rgba {
    /// Red, premultiplied.
    pub r: f64,
    /// Green, premultiplied.
    pub g: f64,
    /// Blue, premultiplied.
    pub b: f64,
    /// Opacity.
    pub a: f64,
}

impl Rgba {
    /// Fully transparent.
    pub const ZERO: Rgba = Rgba {
        r: 0.0,
        g: 0.0,
        b: 0.0,
        a: 0.0,
    };

    /// Builds from components.
    pub const fn new(r: f64, g: f64, b: f64, a: f64) -> Self {
        Rgba { r, g, b, a }
    }

    /// The four channels as an array `[r, g, b, a]`.
    pub const fn to_array(self) -> [f64; 4] {
        [self.r, self.g, self.b, self.a]
    }

    /// From an array `[r, g, b, a]`.
    pub const fn from_array(v: [f64; 4]) -> Self {
        Rgba {
            r: v[0],
            g: v[1],
            b: v[2],
            a: v[3],
        }
    }

    /// Rounded to f32 channels.
    pub fn to_f32(self) -> [f32; 4] {
        [self.r as f32, self.g as f32, self.b as f32, self.a as f32]
    }

    /// From f32 channels.
    pub fn from_f32(v: [f32; 4]) -> Self {
        Rgba::new(v[0] as f64, v[1] as f64, v[2] as f64, v[3] as f64)
    }

    /// `self` in front, `back` behind: `C = C_A + (1 − α_A)·C_B`,
    /// `α = 1 − (1 − α_A)(1 − α_B)` (SPEC §1). The transmittance product form keeps
    /// `α` exact when both are tiny.
    #[inline]
    pub fn over(self, back: Rgba) -> Rgba {
        let t = 1.0 - self.a;
        Rgba {
            r: self.r + t * back.r,
            g: self.g + t * back.g,
            b: self.b + t * back.b,
            a: self.a + t * back.a,
        }
    }

    /// Largest absolute channel difference.
    pub fn max_abs_diff(self, o: Rgba) -> f64 {
        (self.r - o.r)
            .abs()
            .max((self.g - o.g).abs())
            .max((self.b - o.b).abs())
            .max((self.a - o.a).abs())
    }

    /// True when every channel is finite.
    pub fn is_finite(self) -> bool {
        self.r.is_finite() && self.g.is_finite() && self.b.is_finite() && self.a.is_finite()
    }
}

/// One segment as the render path carries it: front scalar, back scalar, length.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Segment {
    /// Scalar where the ray enters the cell.
    pub sf: f32,
    /// Scalar where the ray leaves the cell.
    pub sb: f32,
    /// Length of the segment in world units.
    pub l: f32,
}

/// A segment method: a function of `(Sf, Sb, l)` giving premultiplied RGBA (SPEC §2).
///
/// Only [`integrate`](SegmentMethod::integrate) is required. Table-backed methods override
/// [`integrate_f32`](SegmentMethod::integrate_f32) (their native path, the one a renderer
/// and a texture use) and make `integrate` its widening. The batch call is what hot loops
/// use; it is generic-dispatched (see [`crate::methods::Method`]) so the per-segment call
/// is monomorphised, never virtual.
pub trait SegmentMethod: Sync + Send {
    /// RGBA of the segment from scalar `sf` to `sb` over length `l` (world units).
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba;

    /// The f32 path: what a fragment program would compute.
    #[inline]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.integrate(sf as f64, sb as f64, l as f64).to_f32()
    }

    /// Many segments at once; `out.len()` must equal `segs.len()`.
    /// The default runs [`integrate_f32`](SegmentMethod::integrate_f32) in a loop compiled
    /// for the best instruction set of the CPU ([`crate::simd::batch`]).
    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        crate::simd::batch(self, segs, out)
    }

    /// [`integrate`](SegmentMethod::integrate) of many f64 segments `[sf, sb, l]`, bit for bit
    /// (the ray caster's segments along a ray); `out.len()` must equal `segs.len()`. The
    /// default is that loop; `analytic` runs its staged batch in f64.
    fn integrate_batch_f64(&self, segs: &[[f64; 3]], out: &mut [Rgba]) {
        assert_eq!(
            segs.len(),
            out.len(),
            "integrate_batch_f64: length mismatch"
        );
        for (s, o) in segs.iter().zip(out.iter_mut()) {
            *o = self.integrate(s[0], s[1], s[2]);
        }
    }

    /// True for a method that chooses its path per primitive (`adaptive`): a renderer asks
    /// [`primitive_tag`](SegmentMethod::primitive_tag) once per tetrahedron and passes each
    /// fragment's tag to [`integrate_tagged`](SegmentMethod::integrate_tagged). A constant,
    /// so the renderer's loops for every other method carry no tags at all.
    const TAGGED: bool = false;

    /// The path for every segment of a primitive whose scalars lie in `[lo, hi]` and whose
    /// segments are at most `l_max` long (only read where [`Self::TAGGED`]).
    #[inline]
    fn primitive_tag(&self, _lo: f64, _hi: f64, _l_max: f64) -> u32 {
        0
    }

    /// [`integrate_batch`](SegmentMethod::integrate_batch) with one tag per segment, each
    /// from [`primitive_tag`](SegmentMethod::primitive_tag) of a range that holds the
    /// segment; methods without tags ignore them.
    fn integrate_tagged(&self, segs: &[Segment], tags: &[u32], out: &mut [[f32; 4]]) {
        debug_assert!(tags.is_empty() || tags.len() == segs.len());
        self.integrate_batch(segs, out)
    }
}
