// Projected tetrahedra on the GPU: the vertex stage passes the fan vertices through
// (positions are in clip space already, w = 1), the rasteriser interpolates the four
// attributes screen-linearly, and the fragment stage turns them into a segment and calls
// the method's `integrate` (prepended to this file with the constant ATTR and the shared
// helpers of common.wgsl). Blending (premultiplied over, back to front) is fixed-function.
// A quad that carries a cell (a tetrahedron cut by the near plane) intersects instead each
// pixel's ray with that cell, from the near plane on, and discards the pixels it misses.
//
// CPU twin: `renderers::pt` (rasteriser), `renderers::pt::near` (the near-plane cells) and
// `renderers::gpu::fans` (vertex buffer).

// Must be kept in sync with `FrameParams` in `renderers/src/gpu/mod.rs`.
struct Frame {
    width: f32,
    height: f32,
    // tan(fov/2) of a perspective camera (0 for orthographic).
    half_tan: f32,
    aspect: f32,
    forward: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    // Half the image plane's height: tan(fov/2) (perspective) or the orthographic height / 2.
    half: f32,
    perspective: u32,
    pad0: u32,
    pad1: u32,
};

@group(0) @binding(0) var<uniform> frame: Frame;
// The near-plane cells: vertex positions minus the eye (scalar in w) and four vertex
// indices per cell (the mesh's own on the compute path, `fans::NearCells` on the CPU's).
@group(0) @binding(1) var<storage, read> near_points: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> near_tets: array<vec4<u32>>;

const NO_CELL: u32 = 0xffffffffu;

// Must be kept in sync with `GpuVertex` in `renderers/src/gpu/fans.rs`.
struct VertexIn {
    @location(0) pos: vec2<f32>,
    @location(1) attr: vec4<f32>,
    @location(2) cell: u32,
};

struct VertexOut {
    @builtin(position) pos: vec4<f32>,
    // Screen-linear: the 2002 hardware's behaviour; `--interp perspective` interpolates
    // 1/z and S/z of the entry and exit surfaces screen-linearly and divides here, as the
    // CPU renderer does.
    @location(0) @interpolate(linear) attr: vec4<f32>,
    @location(1) @interpolate(flat) cell: u32,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var o: VertexOut;
    o.pos = vec4<f32>(v.pos, 0.5, 1.0);
    o.attr = v.attr;
    o.cell = v.cell;
    return o;
}

// renderers::pt::near::NearCell::segment, in f32 relative to the eye: the segment
// (sf, sb, l) of the ray through pixel position `px` inside cell `c` with t ≥ 0, in xyz,
// and w = 1 where there is one (w = 0: the ray misses the cell). Barycentric coordinates
// λ(o + t·u) = a + t·b from the inverse of the edge matrix (its adjugate over the
// determinant), so no face orientation is needed.
fn near_segment(c: u32, px: vec2<f32>) -> vec4<f32> {
    let ix = near_tets[c];
    let q0 = near_points[ix.x];
    let q1 = near_points[ix.y];
    let q2 = near_points[ix.z];
    let q3 = near_points[ix.w];
    let e1 = q1.xyz - q0.xyz;
    let e2 = q2.xyz - q0.xyz;
    let e3 = q3.xyz - q0.xyz;
    let c1 = cross(e2, e3);
    let c2 = cross(e3, e1);
    let c3 = cross(e1, e2);
    let det = dot(e1, c1);
    if det == 0.0 {
        return vec4<f32>(0.0);
    }
    // renderers::camera::Camera::ray_at (plane coordinates u, v of the pixel position).
    let pu = (px.x / frame.width - 0.5) * 2.0 * frame.half * frame.aspect;
    let pv = (0.5 - px.y / frame.height) * 2.0 * frame.half;
    var o = vec3<f32>(0.0);
    var d = frame.forward.xyz;
    if frame.perspective != 0u {
        d = normalize(frame.forward.xyz + pu * frame.right.xyz + pv * frame.up.xyz);
    } else {
        o = pu * frame.right.xyz + pv * frame.up.xyz;
    }
    let w = o - q0.xyz;
    let a3 = vec3<f32>(dot(c1, w), dot(c2, w), dot(c3, w)) / det;
    let b3 = vec3<f32>(dot(c1, d), dot(c2, d), dot(c3, d)) / det;
    let a = vec4<f32>(1.0 - a3.x - a3.y - a3.z, a3.x, a3.y, a3.z);
    let b = vec4<f32>(-b3.x - b3.y - b3.z, b3.x, b3.y, b3.z);
    var t0 = 0.0;
    var t1 = 3.0e38;
    for (var k = 0u; k < 4u; k = k + 1u) {
        if b[k] > 0.0 {
            t0 = max(t0, -a[k] / b[k]);
        } else if b[k] < 0.0 {
            t1 = min(t1, -a[k] / b[k]);
        } else if a[k] < 0.0 {
            return vec4<f32>(0.0);
        }
    }
    if !(t1 > t0) {
        return vec4<f32>(0.0);
    }
    let s = vec4<f32>(q0.w, q1.w, q2.w, q3.w);
    let sf = dot(a + b * t0, s);
    let sb = dot(a + b * t1, s);
    return vec4<f32>(sf, sb, t1 - t0, 1.0);
}

struct FragOut {
    @location(0) color: vec4<f32>,
    @location(1) cover: vec4<f32>,
};

@fragment
fn fs_main(in: VertexOut) -> FragOut {
    let a = in.attr;
    var c: vec4<f32>;
    if in.cell != NO_CELL {
        // A near-plane cell: its exact segment along the pixel's ray, whatever the
        // interpolation mode (vertex-linear too: the cell has no thick vertex).
        let seg = near_segment(in.cell, in.pos.xy);
        if seg.w == 0.0 {
            discard;
        }
        c = integrate(seg.x, seg.y, seg.z);
    } else if ATTR == 2u {
        // vertex-linear: the attributes are the premultiplied RGBA.
        c = a;
    } else if ATTR == 1u {
        // Perspective-correct: a = [1/zf, sf/zf, 1/zb, sb/zb]; l along the pixel's ray.
        let zf = 1.0 / a.x;
        let zb = 1.0 / a.z;
        let u = (in.pos.x / frame.width - 0.5) * 2.0 * frame.half_tan * frame.aspect;
        let v = (0.5 - in.pos.y / frame.height) * 2.0 * frame.half_tan;
        let cosv = 1.0 / sqrt(1.0 + u * u + v * v);
        c = integrate(a.y * zf, a.w * zb, max((zb - zf) / cosv, 0.0));
    } else {
        c = integrate(a.x, a.y, max(a.z, 0.0));
    }
    var o: FragOut;
    o.color = c;
    o.cover = vec4<f32>(1.0);
    return o;
}
