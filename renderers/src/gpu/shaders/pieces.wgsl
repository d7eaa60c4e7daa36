// The split of a segment into pieces at the TF's knots and their front-to-back
// composition, shared by `analytic.wgsl` and `partial.wgsl` (CPU twin:
// renderers::gpu::analytic::AnalyticF32::integrate_with, which mirrors the split of
// fits::analytic). The TF's knots and linear cells are read from storage buffers; the
// method file defines the uniform `P` (whose first field is `n_knots`) and
// `piece_weights(p, q) -> [w_f, w_b, ζ]` of a piece with end depths `p`, `q`.

// Must be kept in sync with `Cell` in `renderers/src/gpu/analytic.rs`.
struct Cell {
    s0: f32,
    rho0: f32,
    drho: f32,
    pad: f32,
    k0: vec4<f32>,
    dk: vec4<f32>,
};

@group(1) @binding(1) var<storage, read> knots: array<f32>;
@group(1) @binding(2) var<storage, read> cells: array<Cell>;

fn cell_rho(c: Cell, s: f32) -> f32 {
    return max(c.rho0 + c.drho * (s - c.s0), 0.0);
}

fn cell_kappa(c: Cell, s: f32) -> vec3<f32> {
    return c.k0.xyz + c.dk.xyz * (s - c.s0);
}

// Number of knots <= s (le) or < s (!le), by binary search.
fn count_knots(s: f32, le: bool) -> u32 {
    var lo = 0u;
    var hi = P.n_knots;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        let k = knots[mid];
        if (le && k <= s) || (!le && k < s) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return lo;
}

struct Acc {
    c: vec3<f32>,
    t: f32,
    tau: f32,
};

fn acc_add(acc: ptr<function, Acc>, i: u32, s0: f32, s1: f32, p: f32, q: f32) {
    let cell = cells[i];
    let w = piece_weights(p, q);
    let kf = cell_kappa(cell, s0);
    let kb = cell_kappa(cell, s1);
    (*acc).c = (*acc).c + (*acc).t * (kf * w.x + kb * w.y);
    (*acc).t = (*acc).t * w.z;
    (*acc).tau = (*acc).tau + 0.5 * (p + q);
}

fn add_piece(acc: ptr<function, Acc>, i: u32, s0: f32, s1: f32, scale: f32) {
    let dt = (s1 - s0) * scale;
    if dt > 0.0 {
        let cell = cells[i];
        acc_add(acc, i, s0, s1, cell_rho(cell, s0) * dt, cell_rho(cell, s1) * dt);
    }
}

fn integrate(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    if !(l > 0.0) {
        return vec4<f32>(0.0);
    }
    var acc = Acc(vec3<f32>(0.0), 1.0, 0.0);
    if sf == sb {
        let i = count_knots(sf, true);
        let tau = cell_rho(cells[i], sf) * l;
        acc_add(&acc, i, sf, sf, tau, tau);
    } else {
        let scale = l / (sb - sf);
        if sf < sb {
            let start = count_knots(sf, true);
            let end = count_knots(sb, false);
            var s0 = sf;
            for (var i = start; i < end; i = i + 1u) {
                add_piece(&acc, i, s0, knots[i], scale);
                s0 = knots[i];
            }
            add_piece(&acc, end, s0, sb, scale);
        } else {
            let start = count_knots(sb, true);
            let end = count_knots(sf, false);
            var s0 = sf;
            for (var i = end; i > start; i = i - 1u) {
                add_piece(&acc, i, s0, knots[i - 1u], scale);
                s0 = knots[i - 1u];
            }
            add_piece(&acc, start, s0, sb, scale);
        }
    }
    return vec4<f32>(acc.c, one_minus_exp_f32(acc.tau));
}
