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
@group(1) @binding(1) var lut: texture_1d<f32>;

fn stein_fetch(s: f32) -> vec4<f32> {
    let x = min(max((s - P.s0) * P.inv_ds, 0.0), P.top);
    let i = floor_index(x) & (P.n - 1u);
    let f = x - f32(i32(i));
    let v0 = textureLoad(lut, i32(i), 0);
    let v1 = textureLoad(lut, i32(min(i + 1u, P.n - 1u)), 0);
    return v0 + f * (v1 - v0);
}

fn integrate(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    let sum = stein_fetch(sf) + stein_fetch(sb);
    let a = one_minus_exp_f32((l * 0.5) * sum.w);
    let h = 0.5 * a;
    return vec4<f32>(sum.xyz * h, a);
}
