// Unit b of `poly.wgsl` filtered in the shader: the four texels with the CPU's weights, in
// the CPU's order of operations (fits::tables::PolyMethod's stage 2).
fn unit(b: u32, c: Coord) -> vec4<f32> {
    var v = c.w.x * texel(c.i, c.j, b) + c.w.y * texel(c.i + 1u, c.j, b);
    v = v + c.w.z * texel(c.i, c.j + 1u, b);
    return v + c.w.w * texel(c.i + 1u, c.j + 1u, b);
}
