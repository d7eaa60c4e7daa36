// The GPU table build's first slice (CPU twin: fits::tables::slices' doubling, whose first
// slice is computed directly): one fragment per table entry (i, j) of the n × n target,
// the segment s_i → s_j of thickness δ integrated by the f32 `analytic` (analytic.wgsl +
// pieces.wgsl, prepended with common.wgsl), written (and rounded) by the render target of
// the table's format. The grid scalars are the CPU's (fits::tables::slices::grid_scalar in
// f64, rounded to f32).

// Must be kept in sync with `BaseParams` in `renderers/src/gpu/build.rs`.
struct BaseParams {
    l: f32,
    pad0: f32,
    pad1: f32,
    pad2: f32,
};

@group(0) @binding(0) var<uniform> B: BaseParams;
@group(0) @binding(1) var<storage, read> grid: array<f32>;

@vertex
fn vs_main(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    // One triangle covering the target.
    let x = f32((v << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(v & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 0.5, 1.0);
}

@fragment
fn fs_base(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let i = u32(pos.x);
    let j = u32(pos.y);
    return integrate(grid[i], grid[j], B.l);
}
