// `psi_fetch` of `partial.wgsl` filtered by the sampler (clamp to edge, linear) at the
// texel coordinate (x, y) of the CPU lookup, i.e. at ((x + ½)/n, (y + ½)/n); the u12 decode
// is linear (the 12-bit value without the rounding to its level), so it commutes with the
// filtering. CPU emulation at u8: fits::partial::PsiTable::fetch_hw_u8.
@group(1) @binding(4) var samp: sampler;

fn psi_fetch(x: f32, y: f32) -> f32 {
    let size = f32(P.n);
    let uv = (vec2<f32>(x, y) + 0.5) / size;
    let raw = textureSampleLevel(psi_table, samp, uv, 0.0).x;
    if P.decode12 != 0u {
        return raw * (65535.0 / 16.0 / 4095.0);
    }
    return raw;
}
