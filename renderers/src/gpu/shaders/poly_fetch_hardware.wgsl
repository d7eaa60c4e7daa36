// Unit b of `poly.wgsl` filtered by the sampler (clamp to edge, linear, at the texel
// coordinate of the CPU lookup); the decode is linear (12-bit values without the rounding
// to their levels), so it commutes with the filtering.
@group(1) @binding(3) var samp: sampler;

fn unit(b: u32, c: Coord) -> vec4<f32> {
    let raw = textureSampleLevel(coef, samp, c.uv, i32(b), 0.0);
    var q = raw;
    if P.decode12 != 0u {
        q = raw * (65535.0 / 16.0 / 4095.0);
    }
    return P.bias[b] + P.scale[b] * q;
}

// The `1 − exp` table, an `exp_len × 1` 2D texture (WGSL has no explicit-level sampling of
// 1D textures), filtered by the sampler at the CPU lookup's texel coordinate t, i.e. at
// ((t + ½)/exp_len, ½); the 12-bit decode is linear, as above (CPU twin at u8:
// fits::tables::ExpTable::lookup_hw_u8).
@group(1) @binding(2) var exp_lut: texture_2d<f32>;

fn exp_lookup(x: f32) -> f32 {
    let t = min(max(x * P.exp_inv_dx, 0.0), P.exp_last);
    let u = (t + 0.5) / f32(P.exp_len);
    let raw = textureSampleLevel(exp_lut, samp, vec2<f32>(u, 0.5), 0.0).x;
    if P.exp_decode12 != 0u {
        return raw * (65535.0 / 16.0 / 4095.0);
    }
    return raw;
}
