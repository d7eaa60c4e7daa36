// Unit b of `poly.wgsl` filtered in the shader: the four texels with the CPU's weights, in
// the CPU's order of operations (fits::tables::PolyMethod's stage 2).
fn unit(b: u32, c: Coord) -> vec4<f32> {
    var v = c.w.x * texel(c.i, c.j, b) + c.w.y * texel(c.i + 1u, c.j, b);
    v = v + c.w.z * texel(c.i, c.j + 1u, b);
    return v + c.w.w * texel(c.i + 1u, c.j + 1u, b);
}

// The `1 − exp` table, a 1D texture, filtered in the shader (fits::tables::ExpTable::lookup).
@group(1) @binding(2) var exp_lut: texture_1d<f32>;

fn exp_entry(k: u32) -> f32 {
    let raw = textureLoad(exp_lut, i32(k), 0).x;
    if P.exp_decode12 != 0u {
        return round(raw * (65535.0 / 16.0)) / 4095.0;
    }
    return raw;
}

fn exp_lookup(x: f32) -> f32 {
    let t = min(max(x * P.exp_inv_dx, 0.0), P.exp_last);
    let k = min(u32(t), P.exp_len - 2u);
    let f = t - f32(k);
    let a = exp_entry(k);
    let b = exp_entry(k + 1u);
    return a + (b - a) * f;
}
