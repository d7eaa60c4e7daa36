// The trilinear filter of `preint3d.wgsl` in the shader: the eight texels with the CPU's
// fractions, in the CPU's order of operations (fits::tables::Preint3dMethod's `blend`).
fn tex3(i: u32, j: u32, k: u32) -> vec4<f32> {
    let raw = textureLoad(table, vec3<i32>(i32(i), i32(j), i32(k)), 0);
    return decode(raw, P.decode12, P.scale, P.bias);
}

fn lerp4(a: vec4<f32>, b: vec4<f32>, w: f32) -> vec4<f32> {
    return a + (b - a) * w;
}

fn filter3(x: f32, y: f32, z: f32) -> vec4<f32> {
    let i = min(floor_index(x), P.n - 2u);
    let j = min(floor_index(y), P.n - 2u);
    let k = min(floor_index(z), P.nl - 2u);
    let fx = x - f32(i32(i));
    let fy = y - f32(i32(j));
    let fz = z - f32(i32(k));
    let c00 = lerp4(tex3(i, j, k), tex3(i + 1u, j, k), fx);
    let c10 = lerp4(tex3(i, j + 1u, k), tex3(i + 1u, j + 1u, k), fx);
    let c01 = lerp4(tex3(i, j, k + 1u), tex3(i + 1u, j, k + 1u), fx);
    let c11 = lerp4(tex3(i, j + 1u, k + 1u), tex3(i + 1u, j + 1u, k + 1u), fx);
    let c0 = lerp4(c00, c10, fy);
    let c1 = lerp4(c01, c11, fy);
    return lerp4(c0, c1, fz);
}
