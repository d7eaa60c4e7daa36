// `partial` (Moreland & Angel 2004) in f32 (CPU twin: renderers::gpu::partial::PartialF32,
// same operations in the same order; the f64 method is fits::partial): the split into
// pieces and the composition of `analytic` (`pieces.wgsl`, appended after this file), with
// each piece's weights from the TF-independent Ψ table instead of the closed form. The
// table is an n × n one-channel texture of the `--precision` format over
// (γ(p), γ(q)), γ = x/(1 + x), front depth fastest (fits::partial::PsiTable's layout),
// fetched with textureLoad and interpolated with the CPU's weights
// (`partial_fetch_shader.wgsl`) or filtered by the sampler (`partial_fetch_hardware.wgsl`,
// `--gpu-filter hardware`).

// Must be kept in sync with `PartialParams` in `renderers/src/gpu/tables.rs`.
struct PartialParams {
    n_knots: u32,
    // Nodes per axis of the Ψ table.
    n: u32,
    // n − 1: the scale from γ to texel coordinates.
    scale: f32,
    decode12: u32,
};

@group(1) @binding(0) var<uniform> P: PartialParams;
@group(1) @binding(3) var psi_table: texture_2d<f32>;

// fits::partial::PsiTable::coord: the texel coordinates (γ(p), γ(q))·(n − 1); the fetch
// (`psi_fetch`, prepended: `partial_fetch_shader.wgsl`, the CPU's cell and bilinear
// weights, or `partial_fetch_hardware.wgsl`, the sampler's filtering) reads Ψ there.
fn psi_lookup(p: f32, q: f32) -> f32 {
    let x = p / (1.0 + p) * P.scale;
    let y = q / (1.0 + q) * P.scale;
    return psi_fetch(x, y);
}

// [w_f, w_b, ζ] of a piece with end depths p, q: α and ζ exact (at f32), the front weight
// 1 − Ψ from the table clamped to [0, α], the back weight α − front
// (fits::partial::finish_weights).
fn piece_weights(p: f32, q: f32) -> vec3<f32> {
    let tau = 0.5 * (p + q);
    let alpha = one_minus_exp_f32(tau);
    let zeta = exp(-tau);
    let front = min(max(1.0 - psi_lookup(p, q), 0.0), alpha);
    return vec3<f32>(front, alpha - front, zeta);
}
