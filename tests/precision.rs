//! Limited-precision tables (SPEC §2 `--precision`, slides' claim 5): the quantisation
//! helpers, the error ordering of the formats for every `poly*` method against `exact`, and
//! the effect of normalising the coefficients, and `preint3d`'s emulated u8 hardware
//! filtering against its plain lookup. Every test prints what it measured
//! (`cargo test -p ptbench-tests precision -- --nocapture`).

use fits::Precision;
use fits::tables::precision::{
    ScaleBias, quantize_channel, quantize_with, range_scale_bias, round_value, unorm_levels,
};

use crate::tables_poly::{Err, N_TEST, error, method};
use fits::Fit;

#[test]
fn quantize_with_error_is_half_a_step() {
    let v: Vec<f32> = (0..1000).map(|k| -0.7 + 2.1 * k as f32 / 999.0).collect();
    for &p in &[Precision::U8, Precision::U12, Precision::U16] {
        let levels = unorm_levels(p).expect("unorm") as f64;
        let sb = range_scale_bias(-0.7, 1.4);
        let mut q = v.clone();
        quantize_with(&mut q, p, sb);
        let worst = v
            .iter()
            .zip(&q)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .fold(0.0, f64::max);
        // Half a step of the normalised range, plus f32 rounding of the reconstruction.
        let bound = 0.5 * sb.scale as f64 / levels + 1e-6;
        assert!(worst <= bound, "{p}: {worst:e} > {bound:e}");
        // The normalising quantiser picks the same range from the data.
        let mut q2 = v.clone();
        let sb2 = quantize_channel(&mut q2, p, true);
        assert!((sb2.scale - sb.scale).abs() < 1e-6 && (sb2.bias - sb.bias).abs() < 1e-6);
    }
}

#[test]
fn constant_channel_is_kept_exactly() {
    for &p in Precision::ALL {
        let mut v = vec![0.3721f32; 17];
        quantize_channel(&mut v, p, true);
        let want = if p == Precision::F16 {
            round_value(0.3721, p)
        } else {
            0.3721
        };
        assert!(v.iter().all(|&x| x == want), "{p}: {v:?}");
    }
}

#[test]
fn unnormalised_unorm_clamps_to_unit_range() {
    let mut v = vec![-0.5f32, 0.25, 1.5];
    quantize_with(&mut v, Precision::U8, ScaleBias::IDENTITY);
    assert_eq!(v, vec![0.0, 64.0 / 255.0, 1.0]);
}

fn row(order: usize, fit: Fit, p: Precision, norm: bool) -> Err {
    error(&method(order, fit, p, norm))
}

/// Storage formats from the finest to the coarsest as measured on `smooth` (64² tables):
/// α RMS 2.7e-6 (f32, `exp_m1`), 4.8e-6 (u16), 6.9e-5 (u12), 9.8e-5 (f16: its 11-bit
/// mantissa spaces values near 1 by 4.9e-4, coarser than u12's 2.4e-4), 1.1e-3 (u8).
const FINEST_TO_COARSEST: [Precision; 5] = [
    Precision::F32,
    Precision::U16,
    Precision::U12,
    Precision::F16,
    Precision::U8,
];

/// The α error orders the formats as [`FINEST_TO_COARSEST`] for every method (α depends
/// only on the `ρ̄` and `1 − exp` tables); the RGBA error does too from `poly2` on, where
/// the fit error no longer hides the storage (for poly0/poly1 the fit error dominates and
/// f16, u12 and u16 agree to 3 digits: printed, not asserted).
#[test]
fn format_error_ordering() {
    let mut fails = Vec::new();
    for order in 0..=4 {
        for &fit in Fit::ALL {
            let e: Vec<Err> = FINEST_TO_COARSEST
                .iter()
                .map(|&p| row(order, fit, p, true))
                .collect();
            eprintln!(
                "poly{order}-{fit}: RMS {} | alpha RMS {}",
                fmt(e.iter().map(|x| x.rms)),
                fmt(e.iter().map(|x| x.rms_alpha))
            );
            for k in 1..5 {
                let (fine, coarse) = (FINEST_TO_COARSEST[k - 1], FINEST_TO_COARSEST[k]);
                if e[k].rms_alpha <= e[k - 1].rms_alpha {
                    fails.push(format!("poly{order}-{fit}: alpha {coarse} <= {fine}"));
                }
                if order >= 2 && e[k].rms <= e[k - 1].rms {
                    fails.push(format!("poly{order}-{fit}: RGBA {coarse} <= {fine}"));
                }
            }
        }
    }
    assert!(fails.is_empty(), "{fails:?}");
}

fn fmt(v: impl Iterator<Item = f64>) -> String {
    v.map(|x| format!("{x:.3e}")).collect::<Vec<_>>().join(" ")
}

/// Claim 5 ("limited precision ⇒ normalise the coefficients"), measured: the colour RMS
/// with a scale/bias per order and channel against one scale/bias shared by all orders
/// (`normalize = false`). Measured on `smooth` (64², RGB RMS, all three fits): at u8
/// −26…−28 % for poly2 and −31…−39 % for poly3/poly4 (6.85e-4 vs 1.06e-3…1.13e-3); at u12
/// −3…−12 % for poly2 and −14…−18 % for poly3/poly4 (6.9e-5 vs 8.0e-5…8.4e-5); at u16 within
/// ±0.2 %. From `poly2` on, normalising must help at u8 and u12; for poly0/poly1 the fit
/// error hides it (poly0 within ±0.1 %, poly1 −7…−16 % at u8 only; printed).
#[test]
fn normalisation_helps_at_u8_and_u12() {
    let mut fails = Vec::new();
    for order in 0..=4 {
        for &fit in Fit::ALL {
            for &p in &[Precision::U8, Precision::U12, Precision::U16] {
                let yes = row(order, fit, p, true).rms_rgb;
                let no = row(order, fit, p, false).rms_rgb;
                eprintln!(
                    "poly{order}-{fit} {p}: colour RMS normalised {yes:.3e}, shared range {no:.3e} ({:+.1} %)",
                    100.0 * (yes / no - 1.0)
                );
                if order >= 2 && p != Precision::U16 && yes >= no {
                    fails.push(format!("poly{order}-{fit} {p}: {yes:e} >= {no:e}"));
                }
            }
        }
    }
    assert!(fails.is_empty(), "{fails:?}");
}

/// The whole error table (method × fit × precision × normalised), printed as Markdown
/// rows: `| method | fit | precision | normalised | RGBA RMS | RGBA max | RGB RMS | α RMS |`.
/// Its assertions are in the tests above; this one checks that every row is finite.
#[test]
fn precision_error_table() {
    print_table(row, N_TEST);
}

/// The same table at the default table size (256²); slow (about a minute on two cores):
/// `cargo test -p ptbench-tests precision_error_table_default_size -- --ignored --nocapture`.
#[test]
#[ignore]
fn precision_error_table_default_size() {
    let tf = crate::tables_poly::smooth();
    let mut cache = std::collections::HashMap::new();
    for order in 0..=4 {
        for &fit in Fit::ALL {
            let spec = fits::TableSpec {
                fit,
                ..fits::TableSpec::default()
            };
            let t = std::time::Instant::now();
            let f = fits::tables::PolyFit::build(tf, order, &spec).expect("builds");
            let r = f.report();
            eprintln!(
                "build poly{order}-{fit} 256^2: slices {:?} ({} slices), fit {:?}, total {:?}",
                r.slices_time(),
                r.slice_ls.len(),
                r.fit_time,
                t.elapsed()
            );
            cache.insert((order, fit), f);
        }
    }
    print_table(
        |o, f, p, n| error(&fits::tables::PolyMethod::from_fit(&cache[&(o, f)], p, n)),
        256,
    );
}

fn print_table(mut e: impl FnMut(usize, Fit, Precision, bool) -> Err, n: usize) {
    eprintln!(
        "smooth TF, {n}^2 tables, l_max = 1; errors against exact over 14^3 stratified segments"
    );
    eprintln!(
        "| method | fit | precision | normalised | RGBA RMS | RGBA max | RGB RMS | alpha RMS |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|");
    for order in 0..=4 {
        for &fit in Fit::ALL {
            for &p in Precision::ALL {
                for norm in [true, false] {
                    if !norm && unorm_levels(p).is_none() {
                        continue;
                    }
                    let r = e(order, fit, p, norm);
                    assert!(r.rms.is_finite() && r.max.is_finite());
                    eprintln!(
                        "| poly{order} | {fit} | {p} | {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
                        if norm { "yes" } else { "shared" },
                        r.rms,
                        r.max,
                        r.rms_rgb,
                        r.rms_alpha
                    );
                }
            }
        }
    }
}

/// Largest |emulated − plain| of a `preint3d` u8 lookup with lavapipe's 8-bit trilinear
/// filtering emulated (`Preint3dMethod::with_hardware_filter_u8`) against the plain f32
/// trilinear blend of the same levels, over a 23³ grid of segments on `smooth` (up to
/// 1.5 `l_max`, so composed ones too): measured 7.89e-3, about two levels (three lerps
/// each rounded by up to half a level, weights rounded to 1/512; composition adds parts'
/// errors); 48,464 of 48,668 channels moved. Bound: measured × 1.5.
const PREINT3D_HW_U8_MAX: f32 = 1.2e-2;

/// The emulation is off by default and at every precision but u8 (lookups unchanged), and
/// at u8 it moves the lookup by at most a few 8-bit levels, and does move it.
#[test]
fn preint3d_hardware_filter_emulation_is_u8_only_and_near_the_plain_lookup() {
    use fits::SegmentMethod;
    use fits::tables::Preint3dMethod;
    let tf = fits::tf::builtin("smooth").unwrap();
    let (lo, hi) = tf.domain();
    let spec = |precision| fits::TableSpec {
        n_scalar: 32,
        n_thickness: 16,
        l_max: 2.0,
        precision,
        ..fits::TableSpec::default()
    };
    let f32m = Preint3dMethod::build(&tf, &spec(Precision::F32)).unwrap();
    assert!(!f32m.emulates_hardware_filter_u8());
    assert!(
        !f32m
            .with_hardware_filter_u8(true)
            .emulates_hardware_filter_u8()
    );
    let plain = Preint3dMethod::build(&tf, &spec(Precision::U8)).unwrap();
    assert!(!plain.emulates_hardware_filter_u8());
    let hw = plain.clone().with_hardware_filter_u8(true);
    assert!(hw.emulates_hardware_filter_u8());
    let (mut max, mut moved) = (0f32, 0usize);
    let k = 23;
    for a in 0..k {
        for b in 0..k {
            for c in 0..k {
                let s = |x: usize| (lo + (hi - lo) * x as f64 / (k - 1) as f64) as f32;
                // Up to 1.5 l_max: the thickest segments are composed.
                let l = 3.0 * (c as f32 + 0.5) / k as f32;
                let (p, h) = (
                    plain.integrate_f32(s(a), s(b), l),
                    hw.integrate_f32(s(a), s(b), l),
                );
                for ch in 0..4 {
                    let d = (p[ch] - h[ch]).abs();
                    max = max.max(d);
                    moved += usize::from(d > 0.0);
                }
            }
        }
    }
    eprintln!(
        "preint3d u8, emulated hardware filtering vs the plain lookup: max {max:.3e}, {moved} of {} channels moved",
        k * k * k * 4
    );
    assert!(max <= PREINT3D_HW_U8_MAX, "max {max:e}");
    assert!(moved > 0, "the emulation changed nothing");
}
