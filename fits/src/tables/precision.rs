//! Limited-precision storage: every table is quantised as a texture of the chosen format
//! would hold it (SPEC §2). Unsigned-normalised formats store `(v − bias) / scale` in
//! `[0, 1]` with a scale and bias per channel (the slides' "normalise coefficients"), so a
//! limited format keeps what it can of each channel's own range.

use super::Precision;

/// Scale and bias of one quantised channel: stored `q ∈ [0, 1]`, value `bias + scale · q`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleBias {
    /// Multiplier of the stored value.
    pub scale: f32,
    /// Offset added after scaling.
    pub bias: f32,
}

impl ScaleBias {
    /// No normalisation: the channel is stored as is (values must lie in [0, 1] for the
    /// unsigned formats, else they clamp).
    pub const IDENTITY: ScaleBias = ScaleBias {
        scale: 1.0,
        bias: 0.0,
    };

    /// The 8-bit level `x` is stored as in an Rgba8Unorm texture (as the GPU upload
    /// encodes it): `round(255 · clamp((x − bias) / scale, 0, 1))`.
    #[inline]
    pub(crate) fn level_u8(&self, x: f32) -> i64 {
        (((x - self.bias) / self.scale).clamp(0.0, 1.0) * 255.0).round() as i64
    }
}

/// The emulated hardware filtering of 8-bit textures (lavapipe's rule, established by
/// `renderers::gpu::filter_probe`): the sampler's cell and 8-bit weight of the texel
/// coordinate `c` (in texels) on an axis of `size` texels, for the shader's normalised
/// coordinate `(c + ½)/size`. `c` is clamped to `[0, size − 1]` first (NaN to 0), and the
/// weight rounded half to even to 1/256; at the last cell the weight 256 is the edge texel.
#[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
pub(crate) fn hw_u8_cell(c: f32, size: usize) -> (usize, i64) {
    let nf = size as f32;
    let c = c.max(0.0).min(nf - 1.0);
    let t = (c + 0.5) / nf * nf - 0.5;
    let v = t * 256.0;
    let r = v.round();
    let q = if (v - v.trunc()).abs() == 0.5 && r % 2.0 != 0.0 {
        r - v.signum()
    } else {
        r
    } as i64;
    let i = (q >> 8).clamp(0, size as i64 - 2);
    (i as usize, (q - 256 * i).clamp(0, 256))
}

/// One lerp of the emulated 8-bit filtering: levels `p`, `q` at weight `w`/256, rounded to
/// an 8-bit level (each lerp is rounded, x then y then z).
#[inline]
pub(crate) fn lerp_u8(p: i64, q: i64, w: i64) -> i64 {
    (p * (256 - w) + q * w + 128) >> 8
}

/// Levels of an unsigned-normalised format, or `None` for float formats.
pub const fn unorm_levels(p: Precision) -> Option<f32> {
    match p {
        Precision::U8 => Some(255.0),
        Precision::U12 => Some(4095.0),
        Precision::U16 => Some(65535.0),
        Precision::F32 | Precision::F16 => None,
    }
}

/// Rounds one value as storage of format `p` would (after normalisation for unorm).
#[inline]
pub fn round_value(v: f32, p: Precision) -> f32 {
    match p {
        Precision::F32 => v,
        Precision::F16 => half::f16::from_f32(v).to_f32(),
        _ => {
            let n = unorm_levels(p).expect("unorm");
            (v.clamp(0.0, 1.0) * n).round() / n
        }
    }
}

/// Quantises `values` (one channel, any stride-free slice) in place to format `p`.
/// With `normalize`, unorm formats get a scale/bias from the channel's range; float
/// formats never need one. Returns the scale/bias used.
pub fn quantize_channel(values: &mut [f32], p: Precision, normalize: bool) -> ScaleBias {
    if unorm_levels(p).is_none() {
        // (f32 storage keeps every value: no pass over the channel at all.)
        if p != Precision::F32 {
            for v in values.iter_mut() {
                *v = round_value(*v, p);
            }
        }
        return ScaleBias::IDENTITY;
    }
    let sb = if normalize {
        let (lo, hi) = channel_range(values);
        range_scale_bias(lo, hi)
    } else {
        ScaleBias::IDENTITY
    };
    quantize_with(values, p, sb);
    sb
}

/// `(min, max)` of the finite values (`(+∞, −∞)` when there are none).
pub fn channel_range(values: &[f32]) -> (f32, f32) {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        })
}

/// The scale and bias that map `[lo, hi]` onto `[0, 1]` (a constant range keeps its value
/// exactly: scale 1, bias `lo`; an empty or non-finite range gives the identity).
pub fn range_scale_bias(lo: f32, hi: f32) -> ScaleBias {
    if lo.is_finite() && hi.is_finite() && hi > lo {
        ScaleBias {
            scale: hi - lo,
            bias: lo,
        }
    } else if lo.is_finite() {
        ScaleBias {
            scale: 1.0,
            bias: lo,
        }
    } else {
        ScaleBias {
            scale: 1.0,
            bias: 0.0,
        }
    }
}

/// Quantises `values` in place to format `p` with a given scale and bias: unorm formats
/// store `round((v − bias)/scale)` clamped to `[0, 1]` and give back `bias + scale·q`; float
/// formats round the value itself and ignore `sb`.
pub fn quantize_with(values: &mut [f32], p: Precision, sb: ScaleBias) {
    if unorm_levels(p).is_none() {
        for v in values.iter_mut() {
            *v = round_value(*v, p);
        }
        return;
    }
    for v in values.iter_mut() {
        let q = round_value((*v - sb.bias) / sb.scale, p);
        *v = sb.bias + sb.scale * q;
    }
}
