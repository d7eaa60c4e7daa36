//! Every method inside the PT renderer against the ray-cast reference on a generated scene,
//! each within its named tolerance; and the ordering of methods by image error against
//! the ordering the segment-level sweep finds.

use fits::{Fit, MethodDesc, TableSpec, method_desc};
use harness::images::{ImageCase, image_sweep};
use renderers::camera::Camera;
use renderers::pt::mpvo_order;
use renderers::source::{MeshSource, load};

/// Image RMSE bounds against the ray-cast reference (prototype scene, TF `smooth`, 128×96,
/// MPVO order), per method: the measured value (printed by the test) with about a 2×
/// margin. The floor, 4.7e-6 (measured for `exact`, `analytic`, `partial` and `adaptive`
/// alike), comes
/// from a few pixels whose centres lie on projected edges (max 2.9e-4 there; p99 4e-7):
/// below it, image RMSE cannot separate methods, so poly1…poly4 all measure 5.0e-6 here.
/// `vertex-linear` (5.6e-3), `stein` (2.9e-4) and `poly0` (8.5e-5) are bounded by their
/// model error, `preint3d` (8.5e-6) by its table resolution.
const IMAGE_RMSE: &[(&str, Fit, f64)] = &[
    ("exact", Fit::Slice, 1e-5),
    ("analytic", Fit::Slice, 1e-5),
    ("partial", Fit::Slice, 1e-5),
    ("adaptive", Fit::Slice, 1e-5),
    ("vertex-linear", Fit::Slice, 1.2e-2),
    ("stein", Fit::Slice, 6e-4),
    ("poly0", Fit::Slice, 2e-4),
    ("poly1", Fit::Slice, 1e-5),
    ("poly2", Fit::Slice, 1e-5),
    ("poly2", Fit::Lsq, 1e-5),
    ("poly4", Fit::Slice, 1e-5),
    ("preint3d", Fit::Slice, 2e-5),
];

#[test]
fn every_method_within_its_image_tolerance_and_ordered_as_segments() {
    let src = MeshSource::parse("prototype", None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let b = mesh.bounds();
    let cam = Camera::framing(b.min.into(), b.max.into(), 128, 96).unwrap();
    let order = mpvo_order(&mesh, &cam);
    let spec = TableSpec {
        l_max: mesh.max_thickness(),
        ..TableSpec::default()
    };
    let cases: Vec<ImageCase> = IMAGE_RMSE
        .iter()
        .map(|&(m, fit, _)| ImageCase {
            desc: method_desc(m).unwrap(),
            spec: TableSpec {
                fit,
                ..spec.clone()
            },
        })
        .collect();
    let (_, sw) = image_sweep("prototype", &mesh, &tf, &cam, &order, "mpvo", &cases, None).unwrap();
    assert!(
        sw.failures.is_empty(),
        "{:?}",
        sw.failures.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let mut over = Vec::new();
    for (row, &(m, _, tol)) in sw.rows.iter().zip(IMAGE_RMSE) {
        eprintln!(
            "{:<18} image RMSE {:.3e} (bound {tol:e}), p99 {:.3e}, max {:.3e}",
            row.label, row.rmse, row.p99_abs, row.max_abs
        );
        if row.rmse > tol {
            over.push(format!("{m}: image RMSE {} above {tol}", row.rmse));
        }
    }
    assert!(over.is_empty(), "{over:?}");
    // Segment-level RMSE of the same configurations on stratified segments of the scene's
    // thickness range (the sweep's definition), for the methods whose errors are decades
    // apart; the image must rank them the same way.
    let ranked = ["analytic", "poly2", "poly0", "stein"];
    let samples = harness::sweep::Samples::new(&tf, 4000, spec.l_max, 1);
    let seg_rmse = |d: &'static MethodDesc| {
        let case = harness::sweep::Case {
            desc: d,
            spec: spec.clone(),
        };
        let rows =
            harness::sweep::measure(&tf, &case, &samples, std::time::Duration::from_millis(1))
                .unwrap();
        rows.iter()
            .find(|r| r.metric == "rmse" && r.channel == "rgba" && r.tau_bin == "all")
            .unwrap()
            .value
    };
    let seg: Vec<f64> = ranked
        .iter()
        .map(|m| seg_rmse(method_desc(m).unwrap()))
        .collect();
    let img: Vec<f64> = ranked
        .iter()
        .map(|m| sw.rows.iter().find(|r| r.method == *m).unwrap().rmse)
        .collect();
    eprintln!("segment RMSE {ranked:?}: {seg:?}; image RMSE: {img:?}");
    for k in 1..ranked.len() {
        assert!(
            seg[k - 1] < seg[k],
            "segment sweep order: {} vs {}",
            ranked[k - 1],
            ranked[k]
        );
        assert!(
            img[k - 1] < img[k],
            "image order differs from the segment order: {} vs {}",
            ranked[k - 1],
            ranked[k]
        );
    }
}

/// `adaptive` against `partial`, pixel by pixel, in the renderer: its one-piece path runs
/// `partial`'s operations for one piece and its table path is `partial`, so the two differ
/// only where the thin path (`stein`) is taken, whose error is at most
/// `fits::adaptive::THIN_TAU` (proven in `fits::adaptive`). Measured here: 6.0e-8 max (6,972
/// thin tets; a wrong cell or weight on the one-piece path gives differences of 1e-2).
const ADAPTIVE_VS_PARTIAL_MAX: f64 = fits::adaptive::THIN_TAU;

/// `adaptive` takes one path per tetrahedron in the renderer: on a TF with a zero gap, a
/// nearly transparent stretch, a linear stretch and knots, every path is taken (tets with
/// no extinction are culled before), the counts add up, and the image is `partial`'s within
/// the thin path's bound.
#[test]
fn adaptive_picks_a_path_per_tet_and_keeps_partials_image() {
    use fits::TransferFunction;
    use fits::tf::TfSource;
    use renderers::pt::{PtOptions, Shading, render};
    let src = MeshSource::parse("prototype", None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = TransferFunction::new(
        "paths",
        vec![
            (0.0, [0.1, 0.2, 0.9]),
            (0.5, [0.9, 0.9, 0.1]),
            (1.0, [0.9, 0.1, 0.1]),
        ],
        vec![
            (0.0, 0.0),
            (0.2, 0.0),
            (0.3, 1e-6),
            (0.5, 1e-6),
            (0.55, 5.0),
            (0.8, 20.0),
            (0.9, 2.0),
            (1.0, 8.0),
        ],
        &TfSource::Code,
    )
    .unwrap();
    let b = mesh.bounds();
    let cam = Camera::framing(b.min.into(), b.max.into(), 160, 120).unwrap();
    let order = mpvo_order(&mesh, &cam);
    let spec = TableSpec {
        l_max: mesh.max_thickness(),
        ..TableSpec::default()
    };
    let adaptive = fits::Method::build("adaptive", &tf, &spec).unwrap();
    let partial = fits::Method::build("partial", &tf, &spec).unwrap();
    let opts = PtOptions::default();
    let (img_a, st) = render(
        &mesh,
        &tf,
        &cam,
        &order,
        &Shading::Segment(&adaptive),
        &opts,
    );
    let (img_p, _) = render(&mesh, &tf, &cam, &order, &Shading::Segment(&partial), &opts);
    eprintln!(
        "tets per path {:?} of {} drawn, {} culled invisible",
        st.paths,
        st.class1 + st.class2 + st.degenerate,
        st.culled_invisible
    );
    assert!(st.culled_invisible > 0, "the zero gap culls tets");
    assert_eq!(st.paths[0], 0, "zero-extinction tets are culled, not drawn");
    for (k, name) in fits::adaptive::PATHS.iter().enumerate().skip(1) {
        assert!(
            st.paths[k] > 0,
            "no tet took the path {name}: {:?}",
            st.paths
        );
    }
    assert_eq!(
        st.paths.iter().sum::<usize>(),
        st.class1 + st.class2 + st.degenerate
    );
    let fits::Method::Adaptive(m) = &adaptive else {
        panic!("adaptive builds as Method::Adaptive")
    };
    assert_eq!(m.path_counts().iter().sum::<u64>(), st.fragments);
    let max = img_a
        .data
        .iter()
        .zip(&img_p.data)
        .flat_map(|(a, p)| (0..4).map(move |c| (a[c] - p[c]).abs() as f64))
        .fold(0.0, f64::max);
    eprintln!("adaptive vs partial: max pixel difference {max:.3e}");
    assert!(
        max <= ADAPTIVE_VS_PARTIAL_MAX,
        "adaptive differs from partial by {max:e} (bound {ADAPTIVE_VS_PARTIAL_MAX:e})"
    );
}
