// `stein_fetch` of `stein.wgsl` filtered in the shader: the CPU's texel coordinate,
// clamped to [0, n − 1], and the linear lookup v_i + f·(v_{i+1} − v_i) of the 1D table
// (fits::stein::Stein's lookup).
@group(1) @binding(1) var lut: texture_1d<f32>;

fn stein_fetch(s: f32) -> vec4<f32> {
    let x = min(max((s - P.s0) * P.inv_ds, 0.0), P.top);
    let i = floor_index(x) & (P.n - 1u);
    let f = x - f32(i32(i));
    let v0 = textureLoad(lut, i32(i), 0);
    let v1 = textureLoad(lut, i32(min(i + 1u, P.n - 1u)), 0);
    return v0 + f * (v1 - v0);
}
