// `poly0`…`poly4` (CPU twin: fits::tables::PolyMethod::integrate_f32): bilinear fetch of
// the n+1 coefficient units (texture layer b holds d_{order−b}, layer 0 has ρ̄ in A) with
// the CPU's weights, Horner in u = l/l_max, saturate, α = 1 − exp(−l·ρ̄) (computed at f32,
// the quantised 1D table at limited precision, as on the CPU). Segments with an end outside
// the domain are cut there by `outside.wgsl`, which calls `integrate_inside`.

// Must be kept in sync with `PolyParams` in `renderers/src/gpu/tables.rs`.
struct PolyParams {
    s0: f32,
    inv_ds: f32,
    inv_lmax: f32,
    // n − 1.
    top: f32,
    n: u32,
    order: u32,
    exp_table: u32,
    decode12: u32,
    exp_inv_dx: f32,
    exp_last: f32,
    exp_len: u32,
    exp_decode12: u32,
    // Per texture unit b: the scale and bias of its channels (identity for float formats).
    scale: array<vec4<f32>, 5>,
    bias: array<vec4<f32>, 5>,
    // The domain and the TF beyond it (`outside.wgsl`).
    outside: OutsideParams,
};

@group(1) @binding(0) var<uniform> P: PolyParams;
@group(1) @binding(1) var coef: texture_2d_array<f32>;

fn texel(i: u32, j: u32, b: u32) -> vec4<f32> {
    let raw = textureLoad(coef, vec2<i32>(i32(i), i32(j)), i32(b), 0);
    return decode(raw, P.decode12, P.scale[b], P.bias[b]);
}

// Where a unit is fetched: the lower-left texel, the CPU's four bilinear weights, and the
// texture coordinate of the same point for the sampler path.
struct Coord {
    i: u32,
    j: u32,
    w: vec4<f32>,
    uv: vec2<f32>,
};

// `unit(b, c)`, the bilinearly filtered unit b, and `exp_lookup(x)`, the `1 − exp` table's
// linear lookup (binding 2), are prepended: `poly_fetch_shader.wgsl` (textureLoad and the
// CPU's weights: the CPU lookup's operations) or `poly_fetch_hardware.wgsl` (the sampler's
// linear filtering).

fn integrate_inside(sf: f32, sb: f32, l_in: f32) -> vec4<f32> {
    // fits::tables::rhobar::bilinear_coords.
    let x = min(max((sf - P.s0) * P.inv_ds, 0.0), P.top);
    let y = min(max((sb - P.s0) * P.inv_ds, 0.0), P.top);
    let last = P.n - 2u;
    let i = min(floor_index(x), last);
    let j = min(floor_index(y), last);
    let fx = x - f32(i32(i));
    let fy = y - f32(i32(j));
    let gx = 1.0 - fx;
    let gy = 1.0 - fy;
    let w0 = gx * gy;
    let w1 = fx * gy;
    let w2 = gx * fy;
    let w3 = fx * fy;
    let l = max(l_in, 0.0);
    let c = Coord(i, j, vec4<f32>(w0, w1, w2, w3), (vec2<f32>(x, y) + 0.5) / f32(P.n));
    let v0 = unit(0u, c);
    let tau = l * v0.w;
    let u = l * P.inv_lmax;
    var p = v0;
    for (var b = 1u; b <= P.order; b = b + 1u) {
        p = p * u + unit(b, c);
    }
    p = min(max(p, vec4<f32>(0.0)), vec4<f32>(1.0));
    var a: f32;
    if P.exp_table != 0u {
        a = exp_lookup(tau);
    } else {
        a = one_minus_exp_f32(tau);
    }
    return vec4<f32>(p.xyz * a, a);
}
