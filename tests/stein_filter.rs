//! `stein`'s nearest-texel lookup (`--stein-filter nearest`, `Stein::with_filter`): the
//! batch against the per-segment path bit for bit, the lookups against an independent
//! nearest reading of the TF sampled at the texels, the difference to the linear lookup
//! that the option makes, the default unchanged, and the option through the command line
//! (notes, labels, the segment sweep's rows and `advise`'s options).

use crate::stein_texels::{assert_batch_is_per_segment, awkward, stein_with as stein};
use clap::Parser;
use fits::{Method, SegmentMethod, SteinFilter, TableSpec};
use harness::cli::{Cli, Command};

/// The nearest lookup against the TF sampled here in f64 at the texel nearest each end,
/// largest channel difference, at coordinates a quarter texel or more from the rounding
/// boundary (so that the f32 coordinate picks the same texel as the f64 one): what is left
/// is the f32 texels and the fast `1 − exp`, measured 7.9e-8; bound one f32 ulp of 1
/// (1.2e-7) times 2. The neighbouring texel instead errs by a texel's step of the TF, over
/// 1e-3 on `spiky` at these counts.
const NEAREST_ABS: f64 = 2.4e-7;

#[test]
fn the_nearest_batch_equals_its_per_segment_path() {
    let segs = awkward(64 * 5 + 7);
    for n in [16, 64, 512, 4096, 65536] {
        let m = stein(n, SteinFilter::Nearest);
        let Method::Stein(s) = &m else {
            panic!("stein built as {m:?}")
        };
        assert_eq!(s.filter(), SteinFilter::Nearest);
        assert_eq!(s.texel_count(), n);
        assert_batch_is_per_segment(&m, &segs, &format!("{n} texels, nearest"));
    }
}

#[test]
fn nearest_reads_the_texel_nearest_each_end() {
    let tf = fits::tf::builtin("spiky").unwrap();
    let (lo, hi) = tf.domain();
    let mut worst = 0.0f64;
    for n in [16, 64, 512, 4096] {
        let near = stein(n, SteinFilter::Nearest);
        let lin = stein(n, SteinFilter::Linear);
        let step = (hi - lo) / (n - 1) as f64;
        // The TF at texel `i`'s scalar, as the table samples it.
        let texel = |i: usize| -> [f64; 4] {
            let s = lo + i as f64 * step;
            let c = tf.color_at(s);
            [c[0], c[1], c[2], tf.extinction_at(s)]
        };
        let mut moved = 0.0f64;
        for k in 0..2000usize {
            // Coordinates `i + f` with `f` in [0, 0.25] ∪ [0.75, 1): a quarter texel or more
            // from the rounding boundary at ½.
            let at = |m: usize, salt: usize| {
                let i = (k * m + salt) % (n - 1);
                let f = [0.0, 0.1, 0.25, 0.75, 0.9][(k + salt) % 5];
                let s = lo + (i as f64 + f) * step;
                (s as f32, if f < 0.5 { i } else { i + 1 })
            };
            let ((sf, i), (sb, j)) = (at(7, 1), at(13, 3));
            let l = 0.02 * ((k % 37) as f32 / 36.0);
            let (ef, eb) = (texel(i), texel(j));
            let a = -(-(l as f64) * 0.5 * (ef[3] + eb[3])).exp_m1();
            let want = [
                0.5 * (ef[0] + eb[0]) * a,
                0.5 * (ef[1] + eb[1]) * a,
                0.5 * (ef[2] + eb[2]) * a,
                a,
            ];
            let got = near.integrate_f32(sf, sb, l);
            let linear = lin.integrate_f32(sf, sb, l);
            for c in 0..4 {
                let e = (got[c] as f64 - want[c]).abs();
                worst = worst.max(e);
                assert!(
                    e <= NEAREST_ABS,
                    "{n} texels at ({sf}, {sb}, {l}) channel {c}: {} vs {} (texels {i}, {j})",
                    got[c],
                    want[c]
                );
                moved = moved.max((got[c] - linear[c]).abs() as f64);
            }
        }
        // The option changes the lookup: off the texels, nearest is not linear.
        println!("stein {n} texels: nearest against linear, largest difference {moved:.3e}");
        assert!(moved > 1e-4, "{n} texels: nearest moved only {moved:e}");
    }
    println!(
        "stein nearest vs the TF at the nearest texels: worst {worst:.2e} (bound {NEAREST_ABS:e})"
    );
}

#[test]
fn linear_is_the_default_and_unchanged() {
    assert_eq!(TableSpec::default().stein_filter, SteinFilter::Linear);
    let tf = fits::tf::builtin("spiky").unwrap();
    let (a, b) = (
        fits::stein::Stein::new(&tf),
        stein(fits::stein::STEIN_SAMPLES, SteinFilter::Linear),
    );
    assert_eq!(a.filter(), SteinFilter::Linear);
    for seg in awkward(300) {
        assert_eq!(
            a.integrate_f32(seg.sf, seg.sb, seg.l).map(f32::to_bits),
            b.integrate_f32(seg.sf, seg.sb, seg.l).map(f32::to_bits)
        );
    }
    // The f64 `integrate` is the definition from the TF, whatever the lookup.
    let n = stein(64, SteinFilter::Nearest);
    for seg in awkward(50) {
        let (sf, sb, l) = (seg.sf as f64, seg.sb as f64, seg.l as f64);
        let x = a.integrate(sf, sb, l).to_array().map(f64::to_bits);
        let y = n.integrate(sf, sb, l).to_array().map(f64::to_bits);
        assert_eq!(x, y, "{seg:?}");
    }
}

#[test]
fn the_option_reaches_stein_is_named_unused_elsewhere_and_refuses_unknown_values() {
    let cli = Cli::try_parse_from(["ptbench", "segments", "--stein-filter", "nearest"]).unwrap();
    let Command::Segments(a) = cli.command else {
        panic!("not segments")
    };
    let spec = a
        .table
        .spec(fits::Fit::Slice, fits::Precision::F32)
        .unwrap();
    assert_eq!(spec.stein_filter, SteinFilter::Nearest);
    let desc = |n: &str| fits::method_desc(n).unwrap();
    assert_eq!(
        harness::options::label(desc("stein"), &spec),
        "stein-nearest"
    );
    assert_eq!(
        harness::options::label(desc("stein"), &TableSpec::default()),
        "stein"
    );
    assert_eq!(
        harness::options::unused_options_note(desc("stein"), &spec),
        None
    );
    let note = harness::options::unused_options_note(desc("poly2"), &spec).unwrap();
    assert!(
        note.contains("poly2 does not use --stein-filter nearest") && note.contains("only stein"),
        "{note}"
    );
    // `integrate` without --render-path writes stein's f64 formula, which has no table.
    let note = harness::integrate::stein_table_note(desc("stein"), &spec, false).unwrap();
    assert!(
        note.contains("--stein-filter nearest") && note.contains("--render-path"),
        "{note}"
    );
    assert_eq!(
        harness::integrate::stein_table_note(desc("stein"), &spec, true),
        None
    );
    assert_eq!(
        harness::integrate::stein_table_note(desc("stein"), &TableSpec::default(), false),
        None
    );
    // `--gpu-filter hardware` has nothing to filter in a nearest read, and says so.
    use harness::render_device::GpuFilterArg;
    let note = harness::render_cmd::gpu_filter_note(
        GpuFilterArg::Hardware,
        &stein(64, SteinFilter::Nearest),
    )
    .unwrap();
    assert!(note.contains("--stein-filter nearest"), "{note}");
    for (f, m) in [
        (GpuFilterArg::Hardware, stein(64, SteinFilter::Linear)),
        (GpuFilterArg::Shader, stein(64, SteinFilter::Nearest)),
    ] {
        assert_eq!(harness::render_cmd::gpu_filter_note(f, &m), None);
    }
    // On the CPU it emulates only u8 poly*, preint3d and partial tables; for a linear
    // stein (or f32 tables) it said nothing and drew the default's image.
    let note = harness::render_cmd::cpu_hardware_filter_unused_note(
        "stein",
        &stein(64, SteinFilter::Linear),
    )
    .unwrap();
    assert!(
        note.contains("emulates the 8-bit hardware filtering of u8 poly*, preint3d and partial tables only; stein"),
        "{note}"
    );
    assert_eq!(
        harness::render_cmd::cpu_hardware_filter_unused_note(
            "stein",
            &stein(64, SteinFilter::Nearest)
        ),
        None
    );
    let e = Cli::try_parse_from(["ptbench", "segments", "--stein-filter", "cubic"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("cubic") && e.contains("linear, nearest"), "{e}");
}

#[test]
fn segment_rows_name_the_filter_and_advice_pastes_it() {
    let d = ptbench_tests::TempDir::new("test", "stein-filter-rows");
    let csv = crate::stein_texels::stein_segment_rows(
        &d.join("out"),
        &["--stein-filter", "nearest", "--stein-texels", "512"],
    );
    let rows = harness::sweep::read_csv(&csv).unwrap();
    assert!(
        rows.iter()
            .filter(|r| r.method == "stein")
            .all(|r| r.label == "stein-nearest")
    );
    assert!(
        rows.iter()
            .filter(|r| r.method == "poly0")
            .all(|r| !r.label.contains("nearest"))
    );
    let head = std::fs::read_to_string(&csv).unwrap();
    assert!(
        head.contains("stein_filter=nearest"),
        "the options line names it"
    );
    let cands = harness::advise::candidates(&rows);
    let c = cands.iter().find(|c| c.method == "stein").unwrap();
    assert_eq!(
        c.options,
        "--method stein --stein-texels 512 --stein-filter nearest"
    );
}
