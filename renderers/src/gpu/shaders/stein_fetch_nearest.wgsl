// `stein_fetch` of `stein.wgsl` at the nearest texel (`--stein-filter nearest`, whatever
// `--gpu-filter`): the CPU's texel coordinate, clamped to [0, n − 1], rounded to the
// nearest integer with ties to even (WGSL's `round`, as the CPU's `x + 1.5·2²³`), the texel
// read as it is (fits::stein::Stein's nearest lookup).
@group(1) @binding(1) var lut: texture_1d<f32>;

fn stein_fetch(s: f32) -> vec4<f32> {
    let x = min(max((s - P.s0) * P.inv_ds, 0.0), P.top);
    return textureLoad(lut, i32(round(x)), 0);
}
