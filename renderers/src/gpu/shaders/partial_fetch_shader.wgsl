// `psi_fetch` of `partial.wgsl` filtered in the shader: fits::partial::PsiTable::fetch, the
// cell of the texel coordinate (x, y) (clamped to the last, n − 2) and the bilinear
// interpolation in it with the CPU's fractions, on texels read with textureLoad.
fn psi_texel(i: u32, j: u32) -> f32 {
    let raw = textureLoad(psi_table, vec2<i32>(i32(i), i32(j)), 0).x;
    if P.decode12 != 0u {
        return round(raw * (65535.0 / 16.0)) / 4095.0;
    }
    return raw;
}

fn psi_fetch(x: f32, y: f32) -> f32 {
    let last = P.n - 2u;
    let i = min(u32(floor(x)), last);
    let j = min(u32(floor(y)), last);
    let fx = x - f32(i);
    let fy = y - f32(j);
    let a = psi_texel(i, j);
    let b = psi_texel(i + 1u, j);
    let c = psi_texel(i, j + 1u);
    let d = psi_texel(i + 1u, j + 1u);
    let lo = a + (b - a) * fx;
    let hi = c + (d - c) * fx;
    return lo + (hi - lo) * fy;
}
