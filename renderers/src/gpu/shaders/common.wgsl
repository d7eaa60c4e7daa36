// Helpers shared by the method shaders; each is the twin of a CPU function of `fits` and
// performs its operations in the same order.

// fits::tables::rhobar::floor_index: floor(x) (or x − 1 at an exact integer, which a
// linear fetch treats the same), by round-half-to-even of x − ½, for 0 ≤ x < 2^22.
fn floor_index(x: f32) -> u32 {
    return u32(round(x - 0.5));
}

// fits::fastmath::one_minus_exp_f32: Cody–Waite reduction −x = k·ln 2 + r, the degree-7
// Taylor polynomial of expm1(r) by Estrin's scheme, then (1 − 2^k) − 2^k·expm1(r).
// (The CPU rounds k with the 1.5·2^23 trick and builds 2^k from bits; round() and ldexp
// give the same values.)
fn one_minus_exp_f32(x_in: f32) -> f32 {
    let x = min(max(x_in, 0.0), 87.0);
    let k = round(-x * 1.442695041);
    let r = (-x - k * 0.69314575) - k * 1.4286068e-6;
    let r2 = r * r;
    let r4 = r2 * r2;
    let a = 1.0 + 0.5 * r;
    let b = 1.0 / 6.0 + (1.0 / 24.0) * r;
    let c = 1.0 / 120.0 + (1.0 / 720.0) * r;
    let p = r * ((a + r2 * b) + r4 * (c + (1.0 / 5040.0) * r2));
    let s = ldexp(1.0, i32(k));
    return (1.0 - s) - s * p;
}

// fits::tables::preint3d::fast_ln: ln x for finite x ≥ 1, x = 2^e·m with m in [√½, √2),
// ln m = 2·atanh(u), u = (m − 1)/(m + 1), series to u^7.
fn fast_ln(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    let e = bitcast<i32>(bits - 0x3f3504f3u) >> 23u;
    let m = bitcast<f32>(bits - (bitcast<u32>(e) << 23u));
    let u = (m - 1.0) / (m + 1.0);
    let u2 = u * u;
    let p = u * (2.0 + u2 * (2.0 / 3.0 + u2 * (2.0 / 5.0 + u2 * (2.0 / 7.0))));
    return f32(e) * 0.6931472 + p;
}

// Undoes the storage of a unorm/float texel: 12-bit values live in 16-bit unorm storage
// as q·16 (so the fetch gives q·16/65535) and are turned back into q/4095 first; then the
// channel's scale and bias (identity for float formats).
fn decode(raw: vec4<f32>, decode12: u32, scale: vec4<f32>, bias: vec4<f32>) -> vec4<f32> {
    var q = raw;
    if decode12 != 0u {
        q = round(raw * (65535.0 / 16.0)) / 4095.0;
    }
    return bias + scale * q;
}
