//! Every method of the registry, built on every built-in TF: SPEC §1 invariants on a dense
//! deterministic grid of segments (α ∈ [0, 1], finite, colour within [0, α] up to a stated
//! slack, α monotone in l), and the registry's own consistency.

use fits::{METHODS, Method, SegmentMethod, TableSpec};

/// How far a table method's colour may exceed α (or fall below 0) per channel. Measured: 0
/// for every method and built-in TF (the test prints any excess): `poly*` saturate the
/// chromaticity before multiplying by α, `preint3d` takes `min(C, α)` after its lookup and
/// `stein` forms `(mean κ)·α`; so only f32 rounding is allowed, as for the methods without
/// tables (issue 9: it was 5e-3).
const TABLE_BOUND_SLACK: f64 = NO_TABLE_BOUND_SLACK;

/// Methods with no table (exact, analytic, stein) keep the invariants to f64/f32 rounding.
const NO_TABLE_BOUND_SLACK: f64 = 1e-6;

/// α may decrease with l only by table rounding (f32 table path: a few ulps).
const MONOTONE_SLACK: f64 = 1e-6;

fn small_spec() -> TableSpec {
    TableSpec {
        n_scalar: 48,
        n_thickness: 16,
        l_max: 2.0,
        ..TableSpec::default()
    }
}

#[test]
fn registry_is_consistent() {
    let mut names: Vec<&str> = METHODS.iter().map(|m| m.name).collect();
    let n = names.len();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), n, "duplicate method names");
    for want in [
        "exact",
        "analytic",
        "vertex-linear",
        "stein",
        "poly0",
        "poly1",
        "poly2",
        "poly3",
        "poly4",
        "preint3d",
        "partial",
    ] {
        assert!(names.contains(&want), "{want} missing from the registry");
    }
}

#[test]
fn invariants_hold_for_every_method_and_tf() {
    let spec = small_spec();
    for tf_name in fits::tf::builtin_names() {
        let tf = fits::tf::builtin(tf_name).unwrap();
        let (lo, hi) = tf.domain();
        let span = hi - lo;
        for desc in METHODS.iter().filter(|d| d.is_segment_method()) {
            let m = Method::build(desc.name, &tf, &spec)
                .unwrap_or_else(|e| panic!("{} on {tf_name}: {e}", desc.name));
            let slack = if desc.uses_tables() {
                TABLE_BOUND_SLACK
            } else {
                NO_TABLE_BOUND_SLACK
            };
            let mut worst_excess = 0.0f64;
            let g = 13;
            for i in 0..=g {
                for j in 0..=g {
                    // Include points outside the domain: values clamp.
                    let sf = lo - 0.05 * span + 1.1 * span * i as f64 / g as f64;
                    let sb = lo - 0.05 * span + 1.1 * span * j as f64 / g as f64;
                    let mut prev_a = 0.0f64;
                    for k in 0..=12 {
                        let l = spec.l_max * k as f64 / 12.0;
                        let c = m.integrate_f32(sf as f32, sb as f32, l as f32);
                        let ctx =
                            || format!("{} on {tf_name} at ({sf}, {sb}, {l}): {c:?}", desc.name);
                        assert!(c.iter().all(|x| x.is_finite()), "non-finite: {}", ctx());
                        let a = c[3] as f64;
                        assert!(
                            (-slack..=1.0 + slack).contains(&a),
                            "α out of [0, 1]: {}",
                            ctx()
                        );
                        for &ch in &c[..3] {
                            let excess = (ch as f64 - a).max(-(ch as f64));
                            worst_excess = worst_excess.max(excess);
                            assert!(excess <= slack, "colour outside [0, α]: {}", ctx());
                        }
                        assert!(
                            a >= prev_a - MONOTONE_SLACK,
                            "α decreases with l: {}",
                            ctx()
                        );
                        prev_a = a;
                    }
                }
            }
            if worst_excess > 0.0 {
                eprintln!(
                    "{:<10} {:<9} worst colour excess over [0, α]: {worst_excess:.2e}",
                    desc.name, tf_name
                );
            }
        }
    }
}

#[test]
fn batch_equals_the_per_segment_f32_path_bit_for_bit() {
    // The batch paths (staged kernels, multiversioned loops, plain loops) must compute what
    // `integrate_f32` computes, segment by segment, including a tail shorter than a block,
    // degenerate lengths and scalars, the log thickness axis and limited precision (the
    // `1 − exp` table path of `poly*`).
    let log_u8 = TableSpec {
        l_axis: fits::LAxis::Log,
        precision: fits::Precision::U8,
        ..small_spec()
    };
    for spec in [small_spec(), log_u8] {
        for tf_name in ["smooth", "spiky"] {
            let tf = fits::tf::builtin(tf_name).unwrap();
            let (lo, hi) = tf.domain();
            let mut segs: Vec<fits::Segment> = (0..1003)
                .map(|i| {
                    let u = (i as f64 * 0.618_033_988_75).fract();
                    let v = (i as f64 * 0.414_213_562_37).fract();
                    fits::Segment {
                        sf: (lo - 0.1 + (hi - lo + 0.2) * u) as f32,
                        sb: (lo - 0.1 + (hi - lo + 0.2) * v) as f32,
                        l: (spec.l_max * 1.2 * ((i % 97) as f64 / 96.0)) as f32,
                    }
                })
                .collect();
            for (k, l) in [f32::NAN, -1.0, f32::INFINITY, 0.0, 1e-30, 50.0]
                .into_iter()
                .enumerate()
            {
                segs[7 * k + 3].l = l;
                segs[7 * k + 5].sf = f32::NAN;
            }
            for desc in METHODS
                .iter()
                .filter(|d| d.is_segment_method() && d.name != "exact")
            {
                let m = Method::build(desc.name, &tf, &spec).unwrap();
                let mut out = vec![[0f32; 4]; segs.len()];
                m.integrate_batch(&segs, &mut out);
                for (s, o) in segs.iter().zip(&out) {
                    let want = m.integrate_f32(s.sf, s.sb, s.l);
                    assert!(
                        o.iter()
                            .zip(want.iter())
                            .all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{} on {tf_name} ({:?}, {}) at {s:?}: batch {o:?} vs {want:?}",
                        desc.name,
                        spec.l_axis,
                        spec.precision
                    );
                }
            }
        }
    }
}
