//! Property tests of SPEC §1's invariants for `exact`, `analytic`, `partial` and `stein`:
//! `α ∈ [0, 1]`, colour in `[0, α]` per channel (every test TF has `κ ≤ 1`), no NaN/inf,
//! split-at-midpoint composition, and `α` monotone in `l`.

use fits::{Method, Rgba, SegmentMethod, TableSpec, TransferFunction};
use proptest::prelude::*;

/// Composition of the two halves against the whole for the methods that integrate exactly
/// (`exact`, `analytic`), max channel difference (issue 2's bound). Measured worst here
/// (`midpoint_composition_worst_case`): exact 5.6e-16, analytic 2.6e-15, i.e. rounding.
const COMPOSE_EXACT_ABS: f64 = 1e-12;

/// Rounding slack of the range invariants (`0 ≤ C ≤ α ≤ 1`), relative to `α`: `C` and `α`
/// are accumulated by different sums (`Σ T·C_piece` and `−expm1(−Στ)`), which agree to a
/// few ulps, and `exact`'s colour carries its 1e-14 quadrature tolerance.
const RANGE_REL_SLACK: f64 = 1e-13;

/// Slack of `α(l1) ≤ α(l2)` for `l1 < l2`: a few ulps of `α ≤ 1`, since `Στ` over pieces
/// is rounded independently for each length.
const MONOTONE_ABS_SLACK: f64 = 1e-15;

/// Largest total optical depth sampled: the τ range (up to 1e4). (An earlier
/// `exact` needed ~0.1 s per segment past a piece depth of 60 and the runs were capped
/// there; its quadrature now converges through deep tails.)
const MAX_DEPTH: f64 = 1e4;

fn tfs() -> Vec<TransferFunction> {
    let mut v: Vec<TransferFunction> = fits::tf::BUILTINS
        .iter()
        .map(|b| fits::tf::builtin(b.name).unwrap())
        .collect();
    v.push(ptbench_tests::golden_knots_tf("steps-spike"));
    v
}

/// Every method under test, built once per TF.
fn methods(tf: &TransferFunction) -> Vec<(&'static str, Method)> {
    ["exact", "analytic", "partial", "stein"]
        .into_iter()
        .map(|n| (n, Method::build(n, tf, &TableSpec::default()).unwrap()))
        .collect()
}

struct Fixture {
    tf: TransferFunction,
    exact: Method,
    methods: Vec<(&'static str, Method)>,
}

fn fixtures() -> &'static [Fixture] {
    static F: std::sync::OnceLock<Vec<Fixture>> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        tfs()
            .into_iter()
            .map(|tf| Fixture {
                exact: Method::build("exact", &tf, &TableSpec::default()).unwrap(),
                methods: methods(&tf),
                tf,
            })
            .collect()
    })
}

/// `(fixture index, sf, sb, l)`: scalars over the domain widened by 20 %, `Sb = Sf` in a
/// tenth of the cases, `l` log-uniform in [1e-9, 10], total depth ≤ [`MAX_DEPTH`].
fn segment() -> impl Strategy<Value = (usize, f64, f64, f64)> {
    let n = fixtures().len();
    (0..n, -0.2f64..1.2, -0.2f64..1.2, -9.0f64..1.0, 0u8..10).prop_filter_map(
        "optical depth above MAX_DEPTH",
        |(i, u, v, e, same)| {
            let tf = &fixtures()[i].tf;
            let (lo, hi) = tf.domain();
            let sf = lo + u * (hi - lo);
            let sb = if same == 0 { sf } else { lo + v * (hi - lo) };
            let l = 10f64.powf(e);
            (l * tf.mean_extinction(sf, sb) <= MAX_DEPTH).then_some((i, sf, sb, l))
        },
    )
}

fn check_range(name: &str, c: Rgba) -> Result<(), TestCaseError> {
    prop_assert!(c.is_finite(), "{name}: non-finite {c:?}");
    prop_assert!((0.0..=1.0).contains(&c.a), "{name}: alpha {}", c.a);
    let slack = RANGE_REL_SLACK * c.a;
    for ch in [c.r, c.g, c.b] {
        prop_assert!(
            ch >= -slack && ch <= c.a + slack,
            "{name}: colour {ch} outside [0, {}]",
            c.a
        );
    }
    Ok(())
}

proptest! {
    // No regression files: the failing input is printed, and the cases are cheap to rerun.
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn range_and_finiteness((i, sf, sb, l) in segment()) {
        for (name, m) in &fixtures()[i].methods {
            check_range(name, m.integrate(sf, sb, l))?;
        }
    }

    /// Whole vs the two halves composed with `Rgba::over`. `exact` and `analytic` to
    /// [`COMPOSE_EXACT_ABS`]; an approximation `M` to its own error against `exact` on the
    /// three segments: `|M(AB) − M(A)∘M(B)| ≤ e(AB) + 2·(e(A) + e(B))` (the `over`
    /// operator changes by at most `|ΔC_A| + |Δα_A| + |ΔC_B|` per channel), plus the exact
    /// methods' own composition bound.
    #[test]
    fn midpoint_composition((i, sf, sb, l) in segment()) {
        let fx = &fixtures()[i];
        let sm = 0.5 * (sf + sb);
        let h = 0.5 * l;
        let ex = |a: f64, b: f64, l: f64| fx.exact.integrate(a, b, l);
        let (e_whole, e_a, e_b) = (ex(sf, sb, l), ex(sf, sm, h), ex(sm, sb, h));
        for (name, m) in &fx.methods {
            let whole = m.integrate(sf, sb, l);
            let (a, b) = (m.integrate(sf, sm, h), m.integrate(sm, sb, h));
            let diff = whole.max_abs_diff(a.over(b));
            let bound = match *name {
                "exact" | "analytic" => COMPOSE_EXACT_ABS,
                _ => {
                    whole.max_abs_diff(e_whole)
                        + 2.0 * (a.max_abs_diff(e_a) + b.max_abs_diff(e_b))
                        + COMPOSE_EXACT_ABS
                }
            };
            prop_assert!(
                diff <= bound,
                "{name}: |whole − halves| = {diff:e} > {bound:e} ({whole:?} vs {:?})",
                a.over(b)
            );
        }
    }

    #[test]
    fn alpha_monotone_in_length((i, sf, sb, l) in segment(), f in 0.0f64..1.0) {
        let l1 = l * f;
        for (name, m) in &fixtures()[i].methods {
            let (a1, a2) = (m.integrate(sf, sb, l1).a, m.integrate(sf, sb, l).a);
            prop_assert!(a1 <= a2 + MONOTONE_ABS_SLACK, "{name}: alpha({l1}) = {a1} > alpha({l}) = {a2}");
        }
    }
}

/// The measured figure behind [`COMPOSE_EXACT_ABS`]: the worst composition error of `exact`
/// and `analytic` over a fixed sample, printed, under the same bound.
#[test]
fn midpoint_composition_worst_case() {
    use rand::{Rng, SeedableRng};
    let mut r = rand_pcg::Pcg64::seed_from_u64(99);
    for fx in fixtures() {
        let (lo, hi) = fx.tf.domain();
        let w = hi - lo;
        let mut worst = [0.0_f64; 2];
        let mut n = 0;
        while n < 1500 {
            let sf = lo - 0.2 * w + 1.4 * w * r.random::<f64>();
            let sb = lo - 0.2 * w + 1.4 * w * r.random::<f64>();
            let l = 10f64.powf(r.random_range(-9.0..1.0));
            if l * fx.tf.mean_extinction(sf, sb) > MAX_DEPTH {
                continue;
            }
            n += 1;
            let (sm, h) = (0.5 * (sf + sb), 0.5 * l);
            for (k, (_, m)) in fx.methods.iter().take(2).enumerate() {
                let whole = m.integrate(sf, sb, l);
                let halves = m.integrate(sf, sm, h).over(m.integrate(sm, sb, h));
                worst[k] = worst[k].max(whole.max_abs_diff(halves));
            }
        }
        eprintln!(
            "composition [{}]: exact {:.2e}, analytic {:.2e}",
            fx.tf.name, worst[0], worst[1]
        );
        assert!(worst.iter().all(|&e| e <= COMPOSE_EXACT_ABS), "{worst:?}");
    }
}
