// The GPU table build's composition passes (CPU twin: fits::tables::slices::compose and
// thin_fraction, the doubling build's two operations), drawn into an n × n render target
// of the table's format, texel (i, j) = (Sf = s_i, Sb = s_j), so that every result is
// rounded as that format rounds it.
//
// Composition (the generalised rule, SPEC §1): the entry of thickness la + lb is its front
// part of length la from s_i to s_m followed by its back part from s_m to s_j, where the
// split lies at grid coordinate m = i + frac·(j − i), frac = la/(la + lb). Two instances
// of one full-target triangle: instance 0 writes the back part back(s_m, s_j),
// interpolated along Sf between the texels either side of m; instance 1 the front part
// front(s_i, s_m), interpolated along Sb, blended over it by the fixed-function
// premultiplied "over" (dst = src + (1 − α_src)·dst): front ⊕ back.

// Must be kept in sync with `ComposeParams` in `renderers/src/gpu/build.rs`.
struct ComposeParams {
    n: u32,
    frac: f32,
    // thin_fraction's f.
    f: f32,
    pad: f32,
};

@group(0) @binding(0) var<uniform> C: ComposeParams;
@group(0) @binding(1) var front: texture_2d<f32>;
@group(0) @binding(2) var back: texture_2d<f32>;

struct VOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) @interpolate(flat) part: u32,
};

@vertex
fn vs_main(@builtin(vertex_index) v: u32, @builtin(instance_index) inst: u32) -> VOut {
    let x = f32((v << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(v & 2u) * 2.0 - 1.0;
    var o: VOut;
    o.pos = vec4<f32>(x, y, 0.5, 1.0);
    o.part = inst;
    return o;
}

fn tex(t: texture_2d<f32>, i: u32, j: u32) -> vec4<f32> {
    return textureLoad(t, vec2<i32>(i32(i), i32(j)), 0);
}

@fragment
fn fs_compose(in: VOut) -> @location(0) vec4<f32> {
    let i = u32(in.pos.x);
    let j = u32(in.pos.y);
    let m = f32(i) + C.frac * (f32(j) - f32(i));
    let m0 = min(u32(max(floor(m), 0.0)), C.n - 2u);
    let t = m - f32(m0);
    if in.part == 0u {
        let a = tex(back, m0, j);
        let b = tex(back, m0 + 1u, j);
        return a + (b - a) * t;
    }
    let a = tex(front, i, m0);
    let b = tex(front, i, m0 + 1u);
    return a + (b - a) * t;
}

// ln(1 + x) for x > −1, accurate for small |x| (Kahan's trick: the rounding of 1 + x is
// compensated by dividing by the rounded argument).
fn log1p_f32(x: f32) -> f32 {
    let u = 1.0 + x;
    if u == 1.0 {
        return x;
    }
    return log(u) * x / (u - 1.0);
}

// e^y − 1, accurate for small |y| (Kahan's trick).
fn expm1_f32(y: f32) -> f32 {
    let u = exp(y);
    if u == 1.0 {
        return y;
    }
    let um1 = u - 1.0;
    if um1 == -1.0 {
        return -1.0;
    }
    return um1 * y / log(u);
}

// fits::tables::slices::thin_fraction: the slice of thickness f·δ from the slice of δ
// (read from `front`): the opacity exactly, 1 − (1 − α)^f, the colour scaled by the same
// factor.
@fragment
fn fs_thin(in: VOut) -> @location(0) vec4<f32> {
    let e = tex(front, u32(in.pos.x), u32(in.pos.y));
    var a = 1.0;
    if e.a < 1.0 {
        a = -expm1_f32(C.f * log1p_f32(-e.a));
    }
    var s = C.f;
    if e.a > 0.0 {
        s = a / e.a;
    }
    return vec4<f32>(e.rgb * s, a);
}
