//! `stein`'s 1D table at other texel counts (`--stein-texels`, `Stein::with_texels`): the
//! batch against the per-segment path bit for bit, the table against an independent
//! linear interpolation of the TF sampled at the texels, the default unchanged, the
//! option's errors and notes.

use clap::Parser;
use fits::stein::{STEIN_SAMPLES, Stein, stein_texels_problem};
use fits::{Method, Segment, SegmentMethod, TableSpec};
use harness::cli::{Cli, Command};

/// The f32 table path against the same table's values interpolated in f64 here, largest
/// channel difference. Measured worst 9.6e-6 (1.56× margin; the segments
/// fixed, so the figure is deterministic) over the texel counts and segments below:
/// the f32 texel coordinate (relative error ~6e-8) moves the lookup along the steepest
/// texels, a spike's flank (ρ rising by ~270 over one of 64 texels), the f32 texels and
/// the fast `1 − exp` add ~5e-8; the bound of `segment_props`' `STEIN_F32_ABS` (1.5e-5,
/// the same mechanism at 4096 texels). A wrong texel (an index off by one, a mask of
/// another table) errs by a texel's step of the TF, over 1e-3 on `spiky` at these counts.
const TABLE_ABS: f64 = 1.5e-5;

/// Segments that mix what a block's lanes can hold: scalars inside and beyond the domain,
/// at its ends, NaN scalars and lengths, zero, negative and huge lengths (also
/// `stein_filter.rs`'s).
pub(crate) fn awkward(n: usize) -> Vec<Segment> {
    (0..n)
        .map(|i| {
            let u = (i as f64 * 0.618_033_988_75).fract() as f32;
            let v = (i as f64 * 0.414_213_562_37).fract() as f32;
            let mut s = Segment {
                sf: -0.05 + 1.1 * u,
                sb: -0.05 + 1.1 * v,
                l: 2.0 * ((i % 89) as f32 / 88.0),
            };
            match i % 17 {
                3 => s.l = f32::NAN,
                5 => s.l = -1.0,
                7 => s.sf = f32::NAN,
                9 => (s.sf, s.sb) = (0.0, 1.0),
                11 => (s.sf, s.sb) = (1.0, 1.0),
                13 => s.l = 1e6,
                _ => {}
            }
            s
        })
        .collect()
}

/// `stein` on `spiky` with `n` texels read by `filter`.
pub(crate) fn stein_with(n: usize, filter: fits::SteinFilter) -> Method {
    let tf = fits::tf::builtin("spiky").unwrap();
    let spec = TableSpec {
        stein_texels: n,
        stein_filter: filter,
        ..TableSpec::default()
    };
    Method::build("stein", &tf, &spec).unwrap()
}

/// `stein` on `spiky` with `n` texels, read linearly (the default).
fn stein(n: usize) -> Method {
    stein_with(n, fits::SteinFilter::Linear)
}

/// `m`'s batch on `segs` against its per-segment path, bit for bit (`what` names the case).
pub(crate) fn assert_batch_is_per_segment(m: &Method, segs: &[Segment], what: &str) {
    let mut out = vec![[0f32; 4]; segs.len()];
    m.integrate_batch(segs, &mut out);
    for (seg, o) in segs.iter().zip(&out) {
        let want = m.integrate_f32(seg.sf, seg.sb, seg.l);
        assert_eq!(
            o.map(f32::to_bits),
            want.map(f32::to_bits),
            "{what} at {seg:?}: {o:?} vs {want:?}"
        );
    }
}

#[test]
fn the_batch_equals_the_per_segment_path_at_every_texel_count() {
    let segs = awkward(64 * 5 + 7);
    for n in [16, 32, 512, 1024, 4096, 65536] {
        let m = stein(n);
        let Method::Stein(s) = &m else {
            panic!("stein built as {m:?}")
        };
        assert_eq!(s.texel_count(), n);
        assert_eq!(s.texels().len(), n);
        assert_eq!(m.memory_bytes(), 32 * n);
        assert_batch_is_per_segment(&m, &segs, &format!("{n} texels"));
    }
}

#[test]
fn the_table_is_the_tf_sampled_at_its_texels() {
    // An independent lookup: the TF sampled at texel i's scalar lo + i·(hi − lo)/(n − 1),
    // interpolated linearly in f64, Stein's formula on the two ends. With few texels the
    // spikes of `spiky` (0.01 and 0.02 wide) fall between texels and are clipped: the test
    // also checks that the table has the texels asked for, not the default's.
    let tf = fits::tf::builtin("spiky").unwrap();
    let (lo, hi) = tf.domain();
    let mut worst = 0.0f64;
    for n in [16, 64, 512, 4096] {
        let m = stein(n);
        let step = (hi - lo) / (n - 1) as f64;
        let at = |s: f64| -> [f64; 4] {
            let x = ((s - lo) / step).clamp(0.0, (n - 1) as f64);
            let i = (x.floor() as usize).min(n - 2);
            let f = x - i as f64;
            let (a, b) = (lo + i as f64 * step, lo + (i + 1) as f64 * step);
            let (ca, cb) = (tf.color_at(a), tf.color_at(b));
            let (ra, rb) = (tf.extinction_at(a), tf.extinction_at(b));
            [
                ca[0] + f * (cb[0] - ca[0]),
                ca[1] + f * (cb[1] - ca[1]),
                ca[2] + f * (cb[2] - ca[2]),
                ra + f * (rb - ra),
            ]
        };
        let mut clipped = 0.0f64;
        for k in 0..2000 {
            let sf = (k as f64 * 0.618_033_988_75).fract() as f32;
            let sb = (k as f64 * 0.414_213_562_37).fract() as f32;
            let l = 0.02 * ((k % 37) as f32 / 36.0);
            let (ef, eb) = (at(sf as f64), at(sb as f64));
            let a = -(-(l as f64) * 0.5 * (ef[3] + eb[3])).exp_m1();
            let want = [
                0.5 * (ef[0] + eb[0]) * a,
                0.5 * (ef[1] + eb[1]) * a,
                0.5 * (ef[2] + eb[2]) * a,
                a,
            ];
            let got = m.integrate_f32(sf, sb, l);
            let exact_tf = m.integrate(sf as f64, sb as f64, l as f64).to_array();
            for c in 0..4 {
                let e = (got[c] as f64 - want[c]).abs();
                worst = worst.max(e);
                assert!(
                    e <= TABLE_ABS,
                    "{n} texels at ({sf}, {sb}, {l}) channel {c}: {} vs {}",
                    got[c],
                    want[c]
                );
                clipped = clipped.max((got[c] as f64 - exact_tf[c]).abs());
            }
        }
        // What fewer texels cost, measured on these segments: the table against the TF
        // itself (`integrate`, f64, no table).
        println!("stein {n} texels: largest difference to the untabulated formula {clipped:.3e}");
        if n <= 64 {
            assert!(
                clipped > 1e-3,
                "{n} texels should clip spiky's peaks visibly: {clipped:e}"
            );
        }
    }
    println!(
        "stein table vs the TF sampled at its texels: worst {worst:.2e} (bound {TABLE_ABS:e})"
    );
}

#[test]
fn the_default_is_the_4096_texel_table_and_new_builds_it() {
    let tf = fits::tf::builtin("bluntfin").unwrap();
    let (a, b) = (Stein::new(&tf), stein(STEIN_SAMPLES));
    let Method::Stein(b) = &b else { unreachable!() };
    assert_eq!(STEIN_SAMPLES, 4096);
    assert_eq!(TableSpec::default().stein_texels, STEIN_SAMPLES);
    assert_eq!(a.texel_count(), STEIN_SAMPLES);
    assert_eq!(b.texel_count(), STEIN_SAMPLES);
    let spiky = fits::tf::builtin("spiky").unwrap();
    let (x, y) = (Stein::new(&spiky), stein(STEIN_SAMPLES));
    for seg in awkward(300) {
        assert_eq!(
            x.integrate_f32(seg.sf, seg.sb, seg.l).map(f32::to_bits),
            y.integrate_f32(seg.sf, seg.sb, seg.l).map(f32::to_bits)
        );
    }
}

#[test]
fn texel_counts_that_are_no_power_of_two_in_range_are_refused_with_a_fix() {
    for (n, hint) in [
        (0, "use 16 texels"),
        (8, "use 16 texels"),
        (100, "use 64 or 128 texels"),
        (1000, "use 512 or 1024 texels"),
        (100_000, "use 65536 texels"),
    ] {
        let why = stein_texels_problem(n).expect("refused");
        assert!(why.contains(hint), "{n}: {why}");
        let tf = fits::tf::builtin("spiky").unwrap();
        let spec = TableSpec {
            stein_texels: n,
            ..TableSpec::default()
        };
        let e = Method::build("stein", &tf, &spec).unwrap_err();
        assert!(e.to_string().contains("--stein-texels"), "{e}");
    }
    assert!(stein_texels_problem(16).is_none() && stein_texels_problem(65536).is_none());
    // The command line refuses it before anything runs, naming the option.
    let cli = Cli::try_parse_from(["ptbench", "segments", "--stein-texels", "100"]).unwrap();
    let e = harness::cli::run(cli).unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("--stein-texels 100") && msg.contains("64 or 128"),
        "{msg}"
    );
}

#[test]
fn the_option_reaches_stein_and_is_named_unused_elsewhere() {
    let cli = Cli::try_parse_from(["ptbench", "segments", "--stein-texels", "512"]).unwrap();
    let Command::Segments(a) = cli.command else {
        panic!("not segments")
    };
    let spec = a
        .table
        .spec(fits::Fit::Slice, fits::Precision::F32)
        .unwrap();
    assert_eq!(spec.stein_texels, 512);
    let desc = |n: &str| fits::method_desc(n).unwrap();
    assert_eq!(
        harness::options::unused_options_note(desc("stein"), &spec),
        None
    );
    let note = harness::options::unused_options_note(desc("poly2"), &spec).unwrap();
    assert!(
        note.contains("poly2 does not use --stein-texels 512") && note.contains("only stein"),
        "{note}"
    );
    // With another unused option beside it, both are named, each with its own reason.
    let spec2 = TableSpec {
        l_axis: fits::tables::LAxis::Log,
        ..spec
    };
    let note = harness::options::unused_options_note(desc("poly2"), &spec2).unwrap();
    assert!(
        note.contains("--l-axis log") && note.contains("--stein-texels 512"),
        "{note}"
    );
}

/// `ptbench segments` of `stein` and `poly0` on `spiky` (2000 samples) with `extra`
/// options, into `out`; the path of the CSV it writes (also `stein_filter.rs`'s).
pub(crate) fn stein_segment_rows(out: &std::path::Path, extra: &[&str]) -> std::path::PathBuf {
    let mut args = vec![
        "ptbench",
        "segments",
        "--tf",
        "spiky",
        "--methods",
        "stein,poly0",
        "--samples",
        "2000",
        "--no-plots",
        "--quiet",
        "--out-dir",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    harness::cli::run(Cli::try_parse_from(args).unwrap()).unwrap();
    out.join("spiky").join("segments.csv")
}

#[test]
fn segment_rows_record_the_texel_count_and_advice_pastes_it() {
    let d = ptbench_tests::TempDir::new("test", "stein-texels-rows");
    for (texels, paste) in [("512", " --stein-texels 512"), ("4096", "")] {
        let csv = stein_segment_rows(&d.join(texels), &["--stein-texels", texels]);
        let rows = harness::sweep::read_csv(&csv).unwrap();
        let stein: Vec<_> = rows.iter().filter(|r| r.method == "stein").collect();
        assert!(!stein.is_empty());
        assert!(
            stein.iter().all(|r| r.table_size.to_string() == texels),
            "stein rows' table_size: {:?}",
            stein.iter().map(|r| r.table_size).collect::<Vec<_>>()
        );
        // poly0's table size is its own (the default 256), untouched by --stein-texels.
        assert!(
            rows.iter()
                .filter(|r| r.method == "poly0")
                .all(|r| r.table_size == TableSpec::default().n_scalar)
        );
        let cands = harness::advise::candidates(&rows);
        let c = cands.iter().find(|c| c.method == "stein").unwrap();
        assert_eq!(c.options, format!("--method stein{paste}"));
    }
}
