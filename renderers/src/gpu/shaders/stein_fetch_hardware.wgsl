// `stein_fetch` of `stein.wgsl` filtered by the sampler (clamp to edge, linear) at the CPU's
// texel coordinate x, i.e. at (x + ½)/n. The table is an n × 1 2D texture here (WGSL has no
// explicit-level sampling of 1D textures); the sampler lerps Rgba32Float in f32, so the
// plain CPU lookup is its twin up to the sampler's weight rounding (FLOAT_FILTER_MAX in
// tests/gpu.rs).
@group(1) @binding(1) var lut: texture_2d<f32>;
@group(1) @binding(2) var samp: sampler;

fn stein_fetch(s: f32) -> vec4<f32> {
    let x = min(max((s - P.s0) * P.inv_ds, 0.0), P.top);
    let u = (x + 0.5) / f32(P.n);
    return textureSampleLevel(lut, samp, vec2<f32>(u, 0.5), 0.0);
}
