// `stein` (CPU twin: fits::stein::Stein::integrate_f32): the 1D table of [r, g, b, ρ],
// linear lookup v_i + f·(v_{i+1} − v_i) at both ends, α = 1 − exp(−(l/2)·(ρf + ρb)),
// C = (α/2)·(κf + κb).

// Must be kept in sync with `SteinParams` in `renderers/src/gpu/tables.rs`.
struct SteinParams {
    s0: f32,
    inv_ds: f32,
    // Last texel index, n − 1.
    top: f32,
    n: u32,
};

@group(1) @binding(0) var<uniform> P: SteinParams;
// The table and `stein_fetch(s)`, its linear lookup at scalar s, are prepended:
// `stein_fetch_shader.wgsl` (textureLoad and the CPU's fraction, the default) or
// `stein_fetch_hardware.wgsl` (the sampler's linear filtering, `--gpu-filter hardware`), or
// `stein_fetch_nearest.wgsl` (the nearest texel, `--stein-filter nearest`).

fn integrate(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    let sum = stein_fetch(sf) + stein_fetch(sb);
    let a = one_minus_exp_f32((l * 0.5) * sum.w);
    let h = 0.5 * a;
    return vec4<f32>(sum.xyz * h, a);
}
