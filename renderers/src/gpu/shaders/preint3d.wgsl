// `preint3d` (CPU twin: fits::tables::Preint3dMethod::integrate_f32): trilinear lookup of
// the RGBA 3D table with the CPU's coordinates (clamp to edge; linear or log l axis), in
// the shader or by the sampler (the prepended `preint3d_fetch_*.wgsl`);
// l > l_max composed from equal parts front to back. Segments with an end outside the
// domain are cut there by `outside.wgsl`, which calls `integrate_inside`.

// Must be kept in sync with `Preint3dParams` in `renderers/src/gpu/tables.rs`.
struct PreParams {
    s_lo: f32,
    inv_ds: f32,
    l_max: f32,
    z_scale: f32,
    inv_knee: f32,
    // n − 1 and n_l − 1.
    top_s: f32,
    top_z: f32,
    log_axis: u32,
    n: u32,
    nl: u32,
    decode12: u32,
    max_parts: u32,
    scale: vec4<f32>,
    bias: vec4<f32>,
    // The domain and the TF beyond it (`outside.wgsl`).
    outside: OutsideParams,
};

@group(1) @binding(0) var<uniform> P: PreParams;
@group(1) @binding(1) var table: texture_3d<f32>;

fn lookup(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    let x = min(max((sf - P.s_lo) * P.inv_ds, 0.0), P.top_s);
    let y = min(max((sb - P.s_lo) * P.inv_ds, 0.0), P.top_s);
    var zl: f32;
    if P.log_axis != 0u {
        zl = fast_ln(1.0 + l * P.inv_knee) * P.z_scale;
    } else {
        zl = l * P.z_scale;
    }
    let z = min(max(zl, 0.0), P.top_z);
    // The trilinear filter at texel coordinates (x, y, z): `preint3d_fetch_shader.wgsl`
    // or `preint3d_fetch_hardware.wgsl`.
    let v = filter3(x, y, z);
    // Quantised texels can hold C above α; SPEC §1's C ≤ α restored as the CPU twin does
    // (fits::tables::preint3d, `lookup`).
    return vec4<f32>(min(v.rgb, vec3<f32>(v.a)), v.a);
}

fn integrate_inside(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    if l <= P.l_max {
        if l > 0.0 {
            return lookup(sf, sb, l);
        }
        return vec4<f32>(0.0);
    }
    // Thicker than the table: equal parts, composed front to back.
    let parts = u32(clamp(ceil(l / P.l_max), 2.0, f32(P.max_parts)));
    let lp = min(l / f32(parts), P.l_max);
    let ds = (sb - sf) / f32(parts);
    var acc = vec4<f32>(0.0);
    for (var p = 0u; p < parts; p = p + 1u) {
        let a = sf + ds * f32(p);
        var b = a + ds;
        if p + 1u == parts {
            b = sb;
        }
        let e = lookup(a, b, lp);
        let t = 1.0 - acc.w;
        acc = acc + t * e;
    }
    return acc;
}
