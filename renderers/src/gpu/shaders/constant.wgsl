// The speed of light (CPU twin: the CPU renderer's `ConstantMethod`): a constant RGBA,
// made to depend on l as on the CPU. Also bound, unused, by vertex-linear.

// Must be kept in sync with `ConstParams` in `renderers/src/gpu/tables.rs`.
struct ConstParams {
    color: vec4<f32>,
};

@group(1) @binding(0) var<uniform> P: ConstParams;

fn integrate(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    return select(vec4<f32>(0.0), P.color, l >= 0.0);
}
