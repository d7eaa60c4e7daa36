//! Projected tetrahedra against the golden ray-cast image, exactness of the fan geometry,
//! coverage (no cracks, no double coverage), degenerate tetrahedra, and thread-count
//! independence.

use fits::{Method, TableSpec, TransferFunction};
use glam::DVec3;
use renderers::camera::{Camera, Projection};
use renderers::image::{Image, compare};
use renderers::mesh::Mesh;
use renderers::pt::{PtOptions, Shading, centroid_order, mpvo_order, render};
use renderers::source::{MeshSource, load};

/// PT with `exact` per fragment and the MPVO order, orthographic, against the golden
/// ray-cast image: issue 4's bounds, mean ≤ 1e-6 and p99 ≤ 1e-5 (pooled channels). Measured
/// here: mean 1.6e-7, p99 1.2e-7 (f32 segment inputs and f32 framebuffer).
const PT_EXACT_MEAN: f64 = 1e-6;
/// See [`PT_EXACT_MEAN`].
const PT_EXACT_P99: f64 = 1e-5;
/// Pixels allowed an error above 1e-5: those whose centre lies (within the 1/256-pixel
/// snapping of the coverage test) on a projected edge, where the fan triangle that covers
/// them is evaluated at the edge of its attribute range. Measured here: 13 of 6,556.
const PT_EDGE_OUTLIERS: usize = 20;

fn golden_scene() -> Option<(Mesh, TransferFunction, Camera, Image)> {
    let mesh_path = ptbench_tests::shared_path("data/cylinder_tets/CylinderLinear.vtk")?;
    let tf_path = ptbench_tests::shared_path("golden/tf_cylinder.json")?;
    let img_path = ptbench_tests::shared_path("golden/cylinder_reference.exr")?;
    let src = MeshSource::parse(mesh_path.to_str().unwrap(), None, None).unwrap();
    let mesh = load(&src, Some("vel_norm"), 1).unwrap();
    let tf = TransferFunction::from_path(&tf_path, None).unwrap();
    #[allow(clippy::approx_constant)] // the golden README's literal up vector
    let up = DVec3::new(0.7071, 0.7071, 0.0);
    let cam = Camera::look_at(
        DVec3::new(0.12, -0.12, 0.08),
        DVec3::new(0.0, 0.0, 0.05),
        up,
        Projection::Orthographic { height: 0.04 },
        192,
        72,
    )
    .unwrap();
    Some((mesh, tf, cam, Image::read_exr(&img_path).unwrap()))
}

#[test]
fn pt_exact_matches_golden_ray_cast() {
    let Some((mesh, tf, cam, gold)) = golden_scene() else {
        return;
    };
    let m = Method::build("exact", &tf, &TableSpec::default()).unwrap();
    let order = mpvo_order(&mesh, &cam);
    assert_eq!(
        order.cycles, 0,
        "the cylinder is convex: MPVO finds no cycle"
    );
    let (img, st) = render(
        &mesh,
        &tf,
        &cam,
        &order,
        &Shading::Segment(&m),
        &PtOptions::default(),
    );
    let met = compare(&img, &gold, ("pt", "golden"), None).unwrap();
    let cov_a = img.coverage.as_ref().unwrap();
    let cov_b = gold.coverage.as_ref().unwrap();
    let cov_diff = cov_a
        .iter()
        .zip(cov_b)
        .filter(|(a, b)| (**a > 0.0) != (**b > 0.0))
        .count();
    let outliers = img
        .data
        .iter()
        .zip(&gold.data)
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(a, b)| (a - b).abs() > 1e-5))
        .count();
    eprintln!(
        "PT exact vs golden: {met:?}, coverage differs at {cov_diff} px, {outliers} px above 1e-5; {st:?}"
    );
    assert_eq!(
        cov_diff, 0,
        "PT covers exactly the pixels the ray caster covers"
    );
    assert!(met.mean_abs <= PT_EXACT_MEAN, "mean {}", met.mean_abs);
    assert!(met.p99_abs <= PT_EXACT_P99, "p99 {}", met.p99_abs);
    assert!(outliers <= PT_EDGE_OUTLIERS, "{outliers} outlier pixels");
    assert!(st.class1 + st.class2 == mesh.tets().len() && st.degenerate == 0);
}

#[test]
fn centroid_sort_error_is_reported_not_hidden() {
    // The approximate order gets pixels wrong on this mesh: measured, printed, and bounded
    // loosely so a broken sort (e.g. front to back) fails.
    let Some((mesh, tf, cam, gold)) = golden_scene() else {
        return;
    };
    let m = Method::build("stein", &tf, &TableSpec::default()).unwrap();
    let a = render(
        &mesh,
        &tf,
        &cam,
        &mpvo_order(&mesh, &cam),
        &Shading::Segment(&m),
        &PtOptions::default(),
    )
    .0;
    let b = render(
        &mesh,
        &tf,
        &cam,
        &centroid_order(&mesh, &cam),
        &Shading::Segment(&m),
        &PtOptions::default(),
    )
    .0;
    let changed = a
        .data
        .iter()
        .zip(&b.data)
        .filter(|(p, q)| {
            p.iter()
                .zip(q.iter())
                .any(|(x, y)| (x - y).abs() > 1.0 / 255.0)
        })
        .count();
    let covered = gold.coverage.unwrap().iter().filter(|&&c| c > 0.0).count();
    eprintln!("centroid vs mpvo: {changed} of {covered} covered pixels differ by more than 1/255");
    assert!(
        changed * 4 < covered,
        "centroid order differs from MPVO on {changed} of {covered} pixels"
    );
}

#[test]
fn thread_count_does_not_change_the_image() {
    let src = MeshSource::parse("prototype", None, None).unwrap();
    let mesh = load(&src, None, 1).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let b = mesh.bounds();
    let cam = Camera::framing(DVec3::from(b.min), DVec3::from(b.max), 160, 120).unwrap();
    let m = Method::build("stein", &tf, &TableSpec::default()).unwrap();
    let draw = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            render(
                &mesh,
                &tf,
                &cam,
                &centroid_order(&mesh, &cam),
                &Shading::Segment(&m),
                &PtOptions::default(),
            )
            .0
        })
    };
    let (one, two) = (draw(1), draw(2));
    assert!(one.data.iter().any(|p| p[3] > 0.0), "something is drawn");
    assert!(one == two, "1 and 2 threads give bit-identical images");
}

#[test]
fn slivers_and_degenerate_projections_give_no_nan_and_no_cracks() {
    let src = MeshSource::parse("slivers", None, None).unwrap();
    let mesh = load(&src, None, 1).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let b = mesh.bounds();
    let (lo, hi) = (DVec3::from(b.min), DVec3::from(b.max));
    let m = Method::build("stein", &tf, &TableSpec::default()).unwrap();
    // Views along the grid axes make many projections coincident or collinear.
    for (eye, up) in [
        (DVec3::X, DVec3::Z),
        (DVec3::Z, DVec3::Y),
        (DVec3::new(1.0, 1.0, 1.0), DVec3::Z),
    ] {
        let c = 0.5 * (lo + hi);
        let r = (hi - lo).length();
        let cam = Camera::look_at(
            c + eye * 3.0 * r,
            c,
            up,
            Projection::Orthographic { height: 1.2 * r },
            96,
            96,
        )
        .unwrap();
        let (img, st) = render(
            &mesh,
            &tf,
            &cam,
            &mpvo_order(&mesh, &cam),
            &Shading::Segment(&m),
            &PtOptions::default(),
        );
        assert!(
            img.data.iter().all(|p| p.iter().all(|v| v.is_finite())),
            "NaN in the image ({eye})"
        );
        // No cracks: with a TF of uniform extinction over the whole range, every pixel
        // inside the mesh's silhouette is covered. The mesh is a box: its silhouette's
        // pixels are those the ray meets; check a central window is fully covered.
        let cov = img.coverage.as_ref().unwrap();
        let (w, h) = (img.width, img.height);
        let holes = (h / 3..2 * h / 3)
            .flat_map(|j| (w / 3..2 * w / 3).map(move |i| (i, j)))
            .filter(|&(i, j)| cov[j * w + i] == 0.0)
            .count();
        assert_eq!(holes, 0, "cracks in the central window from {eye}: {st:?}");
        assert!(img.data.iter().all(|p| p[3] <= 1.0 + 1e-6 && p[3] >= 0.0));
    }
}
