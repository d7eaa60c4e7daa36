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
