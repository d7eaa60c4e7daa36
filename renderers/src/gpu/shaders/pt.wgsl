// Projected tetrahedra on the GPU: the vertex stage passes the fan vertices through
// (positions are in clip space already, w = 1), the rasteriser interpolates the four
// attributes screen-linearly, and the fragment stage turns them into a segment and calls
// the method's `integrate` (prepended to this file with the constant ATTR and the shared
// helpers of common.wgsl). Blending (premultiplied over, back to front) is fixed-function.
//
// CPU twin: `renderers::pt` (rasteriser) and `renderers::gpu::fans` (vertex buffer).

// Must be kept in sync with `FrameParams` in `renderers/src/gpu/mod.rs`.
struct Frame {
    width: f32,
    height: f32,
    // tan(fov/2) of a perspective camera (0 for orthographic).
    half_tan: f32,
    aspect: f32,
};

@group(0) @binding(0) var<uniform> frame: Frame;

// Must be kept in sync with `GpuVertex` in `renderers/src/gpu/fans.rs`.
struct VertexIn {
    @location(0) pos: vec2<f32>,
    @location(1) attr: vec4<f32>,
};

struct VertexOut {
    @builtin(position) pos: vec4<f32>,
    // Screen-linear: the 2002 hardware's behaviour; `--interp perspective` interpolates
    // 1/z and S/z of the entry and exit surfaces screen-linearly and divides here, as the
    // CPU renderer does.
    @location(0) @interpolate(linear) attr: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var o: VertexOut;
    o.pos = vec4<f32>(v.pos, 0.5, 1.0);
    o.attr = v.attr;
    return o;
}

struct FragOut {
    @location(0) color: vec4<f32>,
    @location(1) cover: vec4<f32>,
};

@fragment
fn fs_main(in: VertexOut) -> FragOut {
    let a = in.attr;
    var c: vec4<f32>;
    if ATTR == 2u {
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
