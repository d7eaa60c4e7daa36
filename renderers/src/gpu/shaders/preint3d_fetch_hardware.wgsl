// The trilinear filter of `preint3d.wgsl` by the sampler (clamp to edge, linear, at the
// texture coordinate of the CPU's texel coordinate (x, y, z): `(x + ½)/n` per axis); the
// decode is linear (12-bit values without the rounding to their levels), so it commutes
// with the filtering.
@group(1) @binding(2) var samp: sampler;

fn filter3(x: f32, y: f32, z: f32) -> vec4<f32> {
    let size = vec3<f32>(f32(P.n), f32(P.n), f32(P.nl));
    let raw = textureSampleLevel(table, samp, (vec3<f32>(x, y, z) + 0.5) / size, 0.0);
    var q = raw;
    if P.decode12 != 0u {
        q = raw * (65535.0 / 16.0 / 4095.0);
    }
    return P.bias + P.scale * q;
}
