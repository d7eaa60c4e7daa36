//! The `--build` options of the tables (SPEC §2) against the `direct` build: the
//! composition builds' errors, the doubling rule's exactness where the midpoint is on the
//! grid, and the emulated hardware build's dependence on precision and blend steps (the
//! slides' claim 8: "high error with few blending operations", "accuracy of 8 bits too
//! low", "no problem with new floating point hardware").

use fits::tables::slices::{
    Slices, build_slices, compare_slices, compare_to_direct, compose, hw_blend, hw_blend_grouped,
};
use fits::{Build, Precision, TransferFunction, tf};

/// Grid of these tests: 33 scalars per axis (a 1/32 step over the smooth TF's [0, 1]).
const N: usize = 33;

/// Thicknesses `k/7`, `k = 0..=7` (a linear axis over `[0, 1]` like `preint3d`'s).
fn ls() -> Vec<f64> {
    (0..8).map(|k| k as f64 / 7.0).collect()
}

fn smooth() -> TransferFunction {
    tf::builtin("smooth").expect("built-in")
}

fn direct(tf: &TransferFunction) -> std::sync::Arc<Slices> {
    build_slices(tf, N, &ls(), Build::Direct, 0)
        .expect("direct")
        .0
}

/// `incremental` vs `direct`, largest error of any channel, smooth TF, 33² × 8 slices
/// (ladder step 1/14: the builds halve 1/7 to at most `max(ls)/16`). Measured 6.3e-3
/// (colour; the chain of up to 13 interpolated compositions); 1.5× margin.
const INCREMENTAL_MAX_ERR: f64 = 9.5e-3;
/// `incremental` vs `direct`, RMS over colour channels. Measured 8.9e-4; 1.5× margin.
const INCREMENTAL_RMS_ERR: f64 = 1.35e-3;
/// `doubling` vs `direct`, largest error of any channel. Measured 1.7e-3 (the
/// interpolated midpoints where `i + j` is odd); 1.5× margin.
const DOUBLING_MAX_ERR: f64 = 2.6e-3;
/// `doubling` vs `direct`, RMS over colour channels. Measured 2.6e-4; 1.5× margin.
const DOUBLING_RMS_ERR: f64 = 3.9e-4;
/// `hw-u12` (64 blends per slice) vs `direct`, largest error of any channel. Measured
/// 1.25e-2 (64 blends, each rounded to 1/4095); 1.5× margin.
const HW_U12_MAX_ERR: f64 = 1.9e-2;
/// `hw-u8` (64 blends per slice) vs `direct`, largest error of any channel. Measured
/// 0.184 (8-bit rounding of every blend stalls the accumulation); 1.5× margin. This is the
/// slides' "accuracy of 8 bits too low", not a tolerance anyone would accept.
const HW_U8_MAX_ERR: f64 = 0.28;
/// `incremental` on the non-uniform axis of `builds_on_a_non_uniform_axis` (its slices are
/// interpolated in `l` between ladder slices). Measured 7.9e-3; 1.5× margin.
const INCREMENTAL_NONUNIFORM_MAX_ERR: f64 = 1.2e-2;

#[test]
fn every_build_against_direct_on_smooth() {
    let tf = smooth();
    let reference = direct(&tf);
    for (build, max_tol, rms_tol) in [
        (Build::Incremental, INCREMENTAL_MAX_ERR, INCREMENTAL_RMS_ERR),
        (Build::Doubling, DOUBLING_MAX_ERR, DOUBLING_RMS_ERR),
        (Build::HwU12, HW_U12_MAX_ERR, f64::INFINITY),
        (Build::HwU8, HW_U8_MAX_ERR, f64::INFINITY),
    ] {
        let (s, report) = build_slices(&tf, N, &ls(), build, 64).expect("builds");
        let e = compare_slices(&s, &reference).expect("same grid");
        eprintln!(
            "{build:>12}: rms rgb {:.3e} a {:.3e}, max rgb {:.3e} a {:.3e}, time {:?}, exact calls {}, blends {}",
            e.rms_color(),
            e.rms[3],
            e.max_color(),
            e.max[3],
            report.time,
            report.exact_calls,
            report.blends
        );
        assert_eq!(report.entries, N * N * 8);
        assert!(
            s.data.iter().all(|x| x.is_finite()),
            "{build}: non-finite entry"
        );
        assert!(
            e.max_any() <= max_tol,
            "{build}: max error {:.3e} > {max_tol:e}",
            e.max_any()
        );
        assert!(
            e.rms_color() <= rms_tol,
            "{build}: rms {:.3e} > {rms_tol:e}",
            e.rms_color()
        );
        // The sweep's entry point computes the same figures (it builds its own direct).
        if build == Build::Doubling {
            assert_eq!(compare_to_direct(&tf, &s).expect("same grid"), e);
        }
        // Slice 0 (l = 0) is zero in every build.
        assert!(
            s.plane(0)
                .iter()
                .all(|x| x.max_abs_diff(fits::Rgba::ZERO) == 0.0)
        );
    }
}

/// Agreement of a composition whose midpoint is a grid point with the direct entry:
/// both sides are `exact` (1e-14 relative per sub-integral), so the composition rule itself
/// is exact to f64 rounding; 1e-12 leaves headroom for the sums.
const COMPOSE_ON_GRID_ABS: f64 = 1e-12;

/// The doubling rule `E_{2l}(sf, sb) = E_l(sf, sm) ⊕ E_l(sm, sb)` is exact where
/// `sm = (sf + sb)/2` is a grid point (`i + j` even) on a fine grid, for thin to thick
/// slices; where it is not, the interpolation error is reported.
#[test]
fn doubling_rule_is_exact_on_grid_midpoints() {
    let tf = smooth();
    let n = 129;
    for l in [1e-3, 0.05, 0.5, 2.0] {
        let (s, _) = build_slices(&tf, n, &[l, 2.0 * l], Build::Direct, 0).expect("direct");
        let mut out = vec![fits::Rgba::ZERO; n * n];
        compose(s.plane(0), s.plane(0), n, 0.5, &mut out);
        let (mut on, mut off) = (0.0_f64, 0.0_f64);
        for j in 0..n {
            for i in 0..n {
                let e = out[j * n + i].max_abs_diff(s.at(1, i, j));
                if (i + j) % 2 == 0 {
                    on = on.max(e);
                } else {
                    off = off.max(e);
                }
            }
        }
        eprintln!(
            "l = {l}: doubling on-grid midpoints max err {on:.2e}, interpolated midpoints {off:.2e}"
        );
        assert!(
            on <= COMPOSE_ON_GRID_ABS,
            "l = {l}: on-grid composition error {on:.3e}"
        );
    }
}

/// Largest error of the f32-framebuffer emulation of the hardware build at 256 blends per
/// slice: the midpoint rule's error at N = 256 on the smooth TF. Measured 7.5e-6; 1.6×
/// margin.
const HW_F32_256_MAX_ERR: f64 = 1.2e-5;

/// Error of the emulated hardware build (largest of any channel) against direct, per
/// precision and blend steps.
fn hw_error(tf: &TransferFunction, reference: &Slices, steps: usize, p: Precision) -> f64 {
    let data = hw_blend(tf, N, &ls(), steps, p).expect("hw build");
    let s = reference.with_data(data);
    compare_slices(&s, reference).expect("same grid").max_any()
}

/// Claim 8: 8 bits are worse than 12 bits, which are worse than a float framebuffer, at
/// every blend count from 16 up (at 4 blends the midpoint rule's error dominates all three);
/// with a float framebuffer the error falls with more blends, with 8 and 12 bits it has an
/// optimum and then grows (every extra blend adds a rounding).
#[test]
fn hw_build_error_vs_precision_and_blend_steps() {
    let tf = smooth();
    let reference = direct(&tf);
    let steps = [4usize, 16, 64, 256];
    let mut table = Vec::new();
    for &n in &steps {
        let e = [Precision::U8, Precision::U12, Precision::F32]
            .map(|p| hw_error(&tf, &reference, n, p));
        eprintln!(
            "blend steps {n:>4}: max err u8 {:.3e}  u12 {:.3e}  f32 {:.3e}",
            e[0], e[1], e[2]
        );
        table.push(e);
    }
    for (k, e) in table.iter().enumerate().skip(1) {
        assert!(
            e[0] > e[1] && e[1] > e[2],
            "at {} blends: u8 {:.3e}, u12 {:.3e}, f32 {:.3e} not in decreasing order",
            steps[k],
            e[0],
            e[1],
            e[2]
        );
    }
    for w in table.windows(2) {
        assert!(
            w[1][2] < w[0][2],
            "f32 framebuffer: error did not fall with more blends"
        );
    }
    assert!(
        table[3][2] <= HW_F32_256_MAX_ERR,
        "f32 at 256 blends: {:.3e}",
        table[3][2]
    );
    // The measured finding, asserted so that a change shows: 8 bits get worse from 16 to 256
    // blends, and their best is still 100× the float framebuffer's best.
    assert!(
        table[3][0] > table[1][0],
        "u8: expected the error to grow with blends"
    );
    let best = |c: usize| table.iter().map(|e| e[c]).fold(f64::INFINITY, f64::min);
    assert!(
        best(0) > 100.0 * best(2),
        "u8 best {:.3e} vs f32 best {:.3e}",
        best(0),
        best(2)
    );
}

#[test]
fn bad_build_options_are_errors() {
    let tf = smooth();
    let msg = |r: Result<
        (std::sync::Arc<Slices>, fits::tables::BuildReport),
        fits::tables::TableError,
    >| { r.err().map(|e| e.to_string()).unwrap_or_default() };
    assert!(msg(build_slices(&tf, 1, &[0.5], Build::Direct, 0)).contains("too small"));
    assert!(msg(build_slices(&tf, 8, &[f64::NAN], Build::Doubling, 0)).contains("finite"));
    assert!(msg(build_slices(&tf, 8, &[-1.0], Build::Incremental, 0)).contains("≥ 0"));
    assert!(msg(build_slices(&tf, 8, &[0.5], Build::HwU8, 0)).contains("--blend-steps 0"));
}

/// Thicknesses that are not multiples of the thinnest (a log-like axis) go through the
/// fractional-remainder and l-interpolation paths of `doubling` and `incremental`.
/// Measured max error on the smooth TF: doubling 1.8e-3 (within its linear-axis bound),
/// incremental 7.9e-3.
#[test]
fn builds_on_a_non_uniform_axis() {
    let tf = smooth();
    let ls = [0.0, 0.013, 0.04, 0.11, 0.3, 0.77, 1.0];
    let (reference, _) = build_slices(&tf, N, &ls, Build::Direct, 0).expect("direct");
    for (build, tol) in [
        (Build::Doubling, DOUBLING_MAX_ERR),
        (Build::Incremental, INCREMENTAL_NONUNIFORM_MAX_ERR),
    ] {
        let (s, _) = build_slices(&tf, N, &ls, build, 0).expect("builds");
        let e = compare_slices(&s, &reference).expect("same grid");
        eprintln!(
            "{build} on a non-uniform axis: max err {:.3e}, rms rgb {:.3e}",
            e.max_any(),
            e.rms_color()
        );
        assert!(e.max_any() <= tol, "{build}: {:.3e}", e.max_any());
    }
}

/// Claim 9's 12-bit scheme: four blends per framebuffer write, in registers between writes,
/// rounds a quarter as often. Measured on this grid at 64 blends: RMS colour error 1.03e-3
/// (every blend rounded) vs 8.2e-4 (grouped by 4): lower, but not 4× lower; asserted only
/// as "lower" (the claim is about speed, this is its side effect on accuracy).
#[test]
fn grouped_blends_round_less() {
    let tf = smooth();
    let reference = direct(&tf);
    let rms = |group: usize| {
        let data = hw_blend_grouped(&tf, N, &ls(), 64, Precision::U12, group).expect("hw build");
        let s = reference.with_data(data);
        compare_slices(&s, &reference)
            .expect("same grid")
            .rms_color()
    };
    let (one, four) = (rms(1), rms(4));
    eprintln!("hw-u12, 64 blends: rms colour every blend rounded {one:.3e}, every 4th {four:.3e}");
    assert!(
        four < one,
        "grouping did not reduce the rounding error: {four:.3e} vs {one:.3e}"
    );
    assert_eq!(rms(1), {
        let d = hw_blend(&tf, N, &ls(), 64, Precision::U12).expect("hw build");
        compare_slices(&reference.with_data(d), &reference)
            .expect("same grid")
            .rms_color()
    });
}

/// `direct` (the closed form, `analytic`) against the adaptive quadrature
/// (`quadrature_slices`), largest error of any channel over every entry, on the smooth and
/// the hard built-in TFs at 33² × 8 (and l up to 2, so thick spikes). Measured 3.7e-15
/// (spiky, 128² × 256, l_max = 2), 3.1e-15 here; the quadrature's own stated accuracy is
/// ~1e-14 relative (ARCHITECTURE.md), so 1e-13 is its accuracy with headroom.
const DIRECT_VS_QUADRATURE_ABS: f64 = 1e-13;

#[test]
fn direct_is_the_quadrature_to_rounding_on_hard_tfs() {
    use fits::tables::slices::quadrature_slices;
    let ls: Vec<f64> = (0..8).map(|k| 2.0 * k as f64 / 7.0).collect();
    for name in ["smooth", "spiky", "bluntfin", "steps"] {
        let tf = tf::builtin(name).expect("built-in");
        let (s, report) = fits::tables::cold(|| build_slices(&tf, N, &ls, Build::Direct, 0))
            .0
            .expect("direct");
        let q = quadrature_slices(&tf, N, &ls);
        let e = compare_slices(&s, &q).expect("same grid");
        eprintln!("{name}: direct vs quadrature max {:.2e}", e.max_any());
        assert!(!report.cached);
        assert!(
            e.max_any() <= DIRECT_VS_QUADRATURE_ABS,
            "{name}: direct vs quadrature {:.3e}",
            e.max_any()
        );
    }
}

/// Every build's slices on a hard TF against the quadrature, 33² × 8, `l ≤ 2`, spiky (the
/// narrow spikes, a fraction of a grid step wide, are what the grid's interpolation gets
/// wrong). Measured RMS over RGBA / largest error of any channel: incremental 9.84e-2 /
/// 0.478, doubling 9.66e-2 / 0.510 (at 128² × 256: 3.6e-2 / 0.49 and 3.4e-2 / 0.51, the
/// same before and after issue 10's rewrite of the builds, which keeps their bits).
/// 1.25× margin.
const SPIKY_BUILD_RMS: [(Build, f64, f64); 2] = [
    (Build::Incremental, 0.123, 0.60),
    (Build::Doubling, 0.121, 0.64),
];

#[test]
fn composition_builds_on_a_spiky_tf() {
    use fits::tables::slices::quadrature_slices;
    let tf = tf::builtin("spiky").expect("built-in");
    let ls: Vec<f64> = (0..8).map(|k| 2.0 * k as f64 / 7.0).collect();
    let q = quadrature_slices(&tf, N, &ls);
    let errors: Vec<_> = SPIKY_BUILD_RMS
        .iter()
        .map(|&(build, _, _)| {
            let (s, _) = build_slices(&tf, N, &ls, build, 0).expect("builds");
            let e = compare_slices(&s, &q).expect("same grid");
            eprintln!(
                "spiky {build}: rms rgba {:.3e}, max {:.3e}",
                e.rms_rgba(),
                e.max_any()
            );
            e
        })
        .collect();
    for ((build, rms, max), e) in SPIKY_BUILD_RMS.into_iter().zip(errors) {
        assert!(e.rms_rgba() <= rms, "{build}: rms {:.3e}", e.rms_rgba());
        assert!(e.max_any() <= max, "{build}: max {:.3e}", e.max_any());
    }
}

/// The composition builds are their recurrences exactly: `incremental`'s ladder
/// `E_k = E_1 ⊕_{1/k} E_{k−1}` and `doubling`'s chains over the binary digits, written
/// here plane by plane with the public `compose` and `thin_fraction`, give the builds'
/// bits (the builds run them row by row and share the doubling chains' partial results).
#[test]
fn composition_builds_equal_their_recurrences_plane_by_plane() {
    use fits::tables::slices::thin_fraction;
    let tf = tf::builtin("steps").expect("built-in");
    let n = 17;
    let plane = |l: f64| {
        build_slices(&tf, n, &[l], Build::Direct, 0)
            .expect("direct")
            .0
            .data
            .clone()
    };
    // The ladder step: the thinnest slice halved to at most max(ls)/16.
    let step = |thin: f64| {
        let mut d = thin;
        while d * 16.0 > 1.0 * (1.0 + 1e-9) {
            d *= 0.5;
        }
        d
    };
    // Uniform axis: slices k/7 of l_max = 1 (ladder step 1/28: 1/7 halved twice).
    let ls = ls();
    let delta = step(1.0 / 7.0);
    assert_eq!(delta, 1.0 / 28.0);
    let base = plane(delta);
    let mut ladder = vec![base.clone()];
    for k in 2..=28 {
        let mut out = vec![fits::Rgba::ZERO; n * n];
        compose(&base, ladder.last().unwrap(), n, 1.0 / k as f64, &mut out);
        ladder.push(out);
    }
    let (inc, _) = build_slices(&tf, n, &ls, Build::Incremental, 0).expect("builds");
    for (k, _) in ls.iter().enumerate().skip(1) {
        assert_eq!(
            inc.plane(k),
            &ladder[4 * k - 1][..],
            "incremental slice {k}"
        );
    }
    // Doubling on a non-uniform axis (fractional remainders): the chain per slice.
    let ls = [0.0, 0.013, 0.04, 0.11, 0.3, 0.77, 1.0];
    let d = step(0.013);
    let mut powers = vec![plane(d)];
    while powers.len() < 8 {
        let mut out = vec![fits::Rgba::ZERO; n * n];
        compose(
            powers.last().unwrap(),
            powers.last().unwrap(),
            n,
            0.5,
            &mut out,
        );
        powers.push(out);
    }
    let (dbl, _) = build_slices(&tf, n, &ls, Build::Doubling, 0).expect("builds");
    for (k, &l) in ls.iter().enumerate().skip(1) {
        let x = l / d;
        let (q, f) = if (x - x.round()).abs() <= 1e-9 * x.max(1.0) {
            (x.round() as u64, 0.0)
        } else {
            (x.floor() as u64, x - x.floor())
        };
        let mut acc = (f > 0.0).then(|| (thin_fraction(&powers[0], f), f));
        for (m, p) in powers.iter().enumerate() {
            if q & (1 << m) == 0 {
                continue;
            }
            let len = (1u64 << m) as f64;
            acc = Some(match acc {
                None => (p.clone(), len),
                Some((back, blen)) => {
                    let mut out = vec![fits::Rgba::ZERO; n * n];
                    compose(p, &back, n, len / (len + blen), &mut out);
                    (out, len + blen)
                }
            });
        }
        assert_eq!(
            dbl.plane(k),
            &acc.expect("l > 0").0[..],
            "doubling slice {k}"
        );
    }
}

/// Every build gives the same bits on 1 and on 4 threads (each entry is computed by one
/// thread with the same arithmetic), built cold inside each pool.
#[test]
fn builds_do_not_depend_on_the_thread_count() {
    let tf = tf::builtin("spiky").expect("built-in");
    let ls: Vec<f64> = (0..12).map(|k| 2.0 * k as f64 / 11.0).collect();
    let build_on = |threads: usize, build: Build| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| {
                let (r, counts) = fits::tables::cold(|| build_slices(&tf, 40, &ls, build, 8));
                assert_eq!(counts.hits, 0);
                r.expect("builds").0.data.clone()
            })
    };
    for build in [
        Build::Direct,
        Build::Incremental,
        Build::Doubling,
        Build::HwU12,
    ] {
        let (one, four) = (build_on(1, build), build_on(4, build));
        assert!(
            one.iter()
                .zip(&four)
                .all(|(a, b)| a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits)),
            "{build}: 1 and 4 threads differ"
        );
    }
}
