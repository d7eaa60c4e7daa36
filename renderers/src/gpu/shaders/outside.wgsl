// Segments with an end outside the table's domain (CPU twin:
// fits::tables::outside::Outside::integrate, the same steps in the same order): cut where
// the linear scalar crosses the domain's ends `lo` and `hi`; the parts beyond have the TF's
// constant end values `[r, g, b, ρ]` and are integrated in closed form, `α = 1 − exp(−ρ·l)`,
// `C = κ·α`; the part inside is the method's `integrate_inside` with its own length; the
// parts are composed front to back. Appended after the method's WGSL, whose uniform `P`
// carries an `outside: OutsideParams` field.
//
// The CPU computes the parts' lengths in f64 (a difference of scalars near ±f32::MAX
// overflows in f32); WGSL has no f64, so the differences here are of halved scalars, which
// cannot overflow, and the lengths agree with the CPU's to f32 rounding.

// Must be kept in sync with `OutsideParams` in `renderers/src/gpu/tables.rs`.
struct OutsideParams {
    lo: f32,
    hi: f32,
    pad0: f32,
    pad1: f32,
    // [r, g, b, ρ] below lo and above hi.
    below: vec4<f32>,
    above: vec4<f32>,
};

fn is_outside(s: f32) -> bool {
    return s < P.outside.lo || s > P.outside.hi;
}

// fits::tables::outside::constant.
fn outside_constant(v: vec4<f32>, l: f32) -> vec4<f32> {
    var tau = 0.0;
    if v.w != 0.0 {
        tau = v.w * l;
    }
    let a = one_minus_exp_f32(tau);
    return vec4<f32>(v.xyz * a, a);
}

fn outside_value(s: f32) -> vec4<f32> {
    if s < P.outside.lo {
        return P.outside.below;
    }
    return P.outside.above;
}

fn outside_add(acc: vec4<f32>, e: vec4<f32>) -> vec4<f32> {
    let t = 1.0 - acc.w;
    return acc + t * e;
}

fn integrate_outside(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    if !(l > 0.0) {
        return vec4<f32>(0.0);
    }
    let lo = P.outside.lo;
    let hi = P.outside.hi;
    let cf = min(max(sf, lo), hi);
    let cb = min(max(sb, lo), hi);
    let ds = abs(0.5 * sb - 0.5 * sf);
    let same_side = (sf < lo && sb < lo) || (sf > hi && sb > hi);
    var lf = l;
    var lm = 0.0;
    var lb = 0.0;
    if !(ds == 0.0 || same_side) {
        lf = l * (abs(0.5 * cf - 0.5 * sf) / ds);
        lm = l * (abs(0.5 * cb - 0.5 * cf) / ds);
        lb = l * (abs(0.5 * sb - 0.5 * cb) / ds);
    }
    var acc = vec4<f32>(0.0);
    if lf > 0.0 {
        acc = outside_add(acc, outside_constant(outside_value(sf), lf));
    }
    if lm > 0.0 {
        acc = outside_add(acc, integrate_inside(cf, cb, lm));
    }
    if lb > 0.0 {
        acc = outside_add(acc, outside_constant(outside_value(sb), lb));
    }
    return acc;
}

fn integrate(sf: f32, sb: f32, l: f32) -> vec4<f32> {
    if is_outside(sf) || is_outside(sb) {
        return integrate_outside(sf, sb, l);
    }
    return integrate_inside(sf, sb, l);
}
