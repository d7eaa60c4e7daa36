// `analytic` in f32 (CPU twin: renderers::gpu::analytic::AnalyticF32, same operations in
// the same order; see its module documentation for the weights and their accuracy): the
// per-piece weights `piece_weights`, by Gauss–Legendre quadrature for thin pieces and the
// closed form (erfcx / Dawson) for deep ones. The split into pieces and the composition
// are `pieces.wgsl`, appended after this file. GL_U / GL_W (the 8-node Gauss–Legendre rule
// on [0, 1]) are prepended by the renderer from the twin's values.

// Must be kept in sync with `AnalyticParams` in `renderers/src/gpu/tables.rs`.
struct AnalyticParams {
    n_knots: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
};

@group(1) @binding(0) var<uniform> P: AnalyticParams;

fn erfcx_f32(z: f32) -> f32 {
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -1.2655122 + t * (1.0000237 + t * (0.37409196 + t * (0.09678418
        + t * (-0.18628806 + t * (0.27886807 + t * (-1.1352039
        + t * (1.4885159 + t * (-0.82215223 + t * 0.17087277))))))));
    return t * exp(poly);
}

fn dawson_f32(x: f32) -> f32 {
    let H = 0.4;
    if x < 0.2 {
        let x2 = x * x;
        return x * (1.0 - (2.0 / 3.0) * x2 * (1.0 - 0.4 * x2 * (1.0 - (2.0 / 7.0) * x2)));
    }
    let n0 = 2.0 * floor(0.5 * x / H + 0.5);
    let xp = x - n0 * H;
    var e1 = exp(2.0 * xp * H);
    let e2 = e1 * e1;
    var d1 = n0 + 1.0;
    var d2 = d1 - 2.0;
    var sum = 0.0;
    for (var i = 1; i <= 6; i = i + 1) {
        let a = (2.0 * f32(i) - 1.0) * H;
        let c = exp(-(a * a));
        sum = sum + c * (e1 / d1 + 1.0 / (d2 * e1));
        d1 = d1 + 2.0;
        d2 = d2 - 2.0;
        e1 = e1 * e2;
    }
    return 0.5641896 * exp(-xp * xp) * sum;
}

fn closed_psi(p: f32, q: f32, zeta: f32) -> f32 {
    let m = max(p, q);
    let d = q - p;
    let b = sqrt(0.5 * abs(d));
    if b <= 1e-4 * m {
        let t = 0.5 * (p + q);
        return one_minus_exp_f32(t) / t;
    }
    let inv2b = 0.5 / b;
    if d > 0.0 {
        return (0.8862269 / b) * (erfcx_f32(p * inv2b) - zeta * erfcx_f32(q * inv2b));
    }
    return (dawson_f32(p * inv2b) - zeta * dawson_f32(q * inv2b)) / b;
}

// [w_f, w_b, zeta] of a piece with end depths p, q.
fn piece_weights(p: f32, q: f32) -> vec3<f32> {
    let zeta = exp(-(0.5 * (p + q)));
    if max(p, q) <= QUADRATURE_DEPTH {
        let d = q - p;
        var wf = 0.0;
        var wb = 0.0;
        for (var k = 0; k < 8; k = k + 1) {
            let u = GL_U[k];
            let tau = p * u + 0.5 * d * (u * u);
            let rest = p * (1.0 - u) + 0.5 * d * (1.0 - u * u);
            wf = wf + GL_W[k] * one_minus_exp_f32(tau);
            wb = wb + GL_W[k] * (exp(-tau) * one_minus_exp_f32(rest));
        }
        return vec3<f32>(wf, wb, zeta);
    }
    let psi = closed_psi(p, q, zeta);
    return vec3<f32>(1.0 - psi, psi - zeta, zeta);
}

