//! Projected tetrahedra against the golden ray-cast image, exactness of the fan geometry,
//! coverage (no cracks, no double coverage), degenerate tetrahedra, and thread-count
//! independence.

use fits::{Method, TableSpec, TransferFunction};
use glam::DVec3;
use renderers::camera::{Camera, Projection};
use renderers::image::{Image, compare, coverage_mismatch, pixels_differing};
use renderers::mesh::Mesh;
use renderers::pt::{PtOptions, Shading, centroid_order, mpvo_order, mpvonc_order, render};
use renderers::source::{MeshSource, load};

/// PT with `exact` per fragment and the MPVO order, orthographic, against the golden
/// ray-cast image: issue 4's bound on the mean, 1e-6 (pooled channels). Measured here: mean
/// 1.8e-7, p99 1.19e-7 = one f32 ulp near 1 (f32 segment inputs and f32 framebuffer).
const PT_EXACT_MEAN: f64 = 1e-6;
/// See [`PT_EXACT_MEAN`]: the measured p99 (1.19e-7) × 10 (issue 9: it was 1e-5).
const PT_EXACT_P99: f64 = 1.2e-6;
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
    let cov_diff = coverage_mismatch(&img, &gold);
    let outliers = pixels_differing(&img, &gold, 1e-5);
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

/// Pixels of the golden cylinder scene (`stein`) that the centroid order gets more than
/// 1/255 away from MPVO's image: measured 15 of 6,556 covered. Bound: × 2. (Issue 9: this
/// was "under a quarter of the covered pixels", and nothing asserted that the orders differ.)
const CENTROID_VS_MPVO_PX: usize = 30;

#[test]
fn centroid_sort_error_is_reported_not_hidden() {
    // The approximate order gets pixels wrong on this mesh: measured, printed, and bounded
    // both ways, so a broken sort (e.g. front to back) fails and so does a centroid sort
    // that silently became MPVO's order.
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
    let changed = pixels_differing(&a, &b, 1.0 / 255.0);
    let covered = gold.coverage.unwrap().iter().filter(|&&c| c > 0.0).count();
    eprintln!("centroid vs mpvo: {changed} of {covered} covered pixels differ by more than 1/255");
    assert!(
        (1..=CENTROID_VS_MPVO_PX).contains(&changed),
        "centroid order differs from MPVO on {changed} of {covered} pixels (measured 15)"
    );
}

/// The image of `m` under the centroid order, default options.
fn centroid_image(mesh: &Mesh, tf: &TransferFunction, cam: &Camera, m: &Method) -> Image {
    render(
        mesh,
        tf,
        cam,
        &centroid_order(mesh, cam),
        &Shading::Segment(m),
        &PtOptions::default(),
    )
    .0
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
        pool.install(|| centroid_image(&mesh, &tf, &cam, &m))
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
        // With a uniform TF (constant κ and ρ) the opacity of a pixel depends only on the
        // length of the ray inside the mesh: a crack or a doubly covered pixel changes it.
        // PT must cover exactly the pixels the ray caster covers and match its α.
        let uniform = TransferFunction::new(
            "uniform",
            vec![(0.0, [0.5; 3])],
            vec![(0.0, 2.0)],
            &fits::tf::TfSource::Code,
        )
        .unwrap();
        let a = Method::build("analytic", &uniform, &TableSpec::default()).unwrap();
        let (pt, _) = render(
            &mesh,
            &uniform,
            &cam,
            &mpvo_order(&mesh, &cam),
            &Shading::Segment(&a),
            &PtOptions::default(),
        );
        let rc = renderers::raycast::render(&mesh, &cam, &a).image;
        let cov_diff = coverage_mismatch(&pt, &rc);
        let worst_alpha = pt
            .data
            .iter()
            .zip(&rc.data)
            .map(|(p, q)| (p[3] - q[3]).abs())
            .fold(0.0f32, f32::max);
        eprintln!(
            "slivers from {eye}: coverage differs at {cov_diff} px, worst α difference {worst_alpha:e}"
        );
        assert!(
            cov_diff <= SLIVER_COVERAGE_DIFF,
            "coverage differs from the ray caster at {cov_diff} px ({eye})"
        );
        assert!(
            worst_alpha <= UNIFORM_ALPHA_TOL,
            "α differs by {worst_alpha} ({eye}): a crack or double coverage"
        );
    }
}

/// Pixels whose coverage may differ from the ray caster's on the sliver mesh viewed along
/// its grid axes: centres exactly on a silhouette edge, decided by the 1/256-pixel snapping
/// of the coverage test on one side and exact geometry on the other. Measured: 0 in all
/// three views; the slack allows for rounding differences between CPUs.
const SLIVER_COVERAGE_DIFF: usize = 4;

/// α of PT against the ray caster under a uniform TF (ρ = 2). Measured worst: 4.5e-4, at
/// pixels whose centres lie on projected edges. A crack through a regular cell of this mesh
/// (edges ~0.1 units) would lose about 1 − e^(−0.2) ≈ 0.18 of opacity, double coverage add
/// as much; cracks through the ultra-thin layers are below this bound and are caught by the
/// coverage comparison instead.
const UNIFORM_ALPHA_TOL: f32 = 1e-3;

/// The projection reuses the triangle buffers of earlier batches and frames (`pt::POOL`):
/// a frame drawn after another scene, in buffers that scene filled, is the same to the bit.
#[test]
fn reused_triangle_buffers_do_not_change_the_image() {
    let draw = |preset: &str, w: u32, h: u32| {
        let (mesh, tf, cam) = scene(preset, w, h);
        let m = Method::build("poly2", &tf, &TableSpec::default()).unwrap();
        centroid_image(&mesh, &tf, &cam, &m)
    };
    let first = draw("prototype", 200, 150);
    // More tets and triangles per chunk than the prototype, another tile grid.
    let other = draw("buckyball:60000", 320, 240);
    let again = draw("prototype", 200, 150);
    assert!(first.data.iter().any(|p| p[3] > 0.0), "something is drawn");
    assert!(other.data.iter().any(|p| p[3] > 0.0), "something is drawn");
    assert!(first == again, "the same frame after another, bit for bit");
}

fn scene(preset: &str, w: u32, h: u32) -> (Mesh, TransferFunction, Camera) {
    let src = MeshSource::parse(preset, None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let b = mesh.bounds();
    let cam = Camera::framing(DVec3::from(b.min), DVec3::from(b.max), w, h).unwrap();
    (mesh, tf, cam)
}

/// Non-convex meshes: MPVO (with the farthest-first heuristic for cells whose order the
/// faces do not fix) is not guaranteed exact when a view ray leaves and re-enters the mesh.
/// Measured from the default view (480 and 553 re-entering rays): mean 1.2e-7 (L-shape) and
/// 1.6e-7 (cavity) against the ray caster, the same floor as the convex case, and no pixel
/// off by more than 1/255; the bound allows about 10× the mean.
const NONCONVEX_MEAN: f64 = 2e-6;
/// See [`NONCONVEX_MEAN`]: pixels allowed a visible (> 1/255) error from the order. Measured
/// 0 on both meshes, so 0 (issue 9: it was 50).
const NONCONVEX_WRONG_ORDER_PX: usize = 0;

#[test]
fn non_convex_mesh_with_mpvo_against_the_ray_caster() {
    for preset in ["lshape:6000", "cavity:6000"] {
        let (mesh, tf, cam) = scene(preset, 120, 90);
        let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
        let reference = renderers::raycast::render(&mesh, &cam, &m);
        let order = mpvo_order(&mesh, &cam);
        let (img, _) = render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&m),
            &PtOptions::default(),
        );
        let met = compare(&img, &reference.image, ("pt", "raycast"), None).unwrap();
        let wrong = pixels_differing(&img, &reference.image, 1.0 / 255.0);
        eprintln!(
            "{preset}: PT+MPVO vs ray caster {met:?}; {wrong} px off by > 1/255; mpvo cycles {}; re-entering rays {}",
            order.cycles, reference.stats.reentered_rays
        );
        assert!(
            reference.stats.reentered_rays > 0,
            "{preset}: the view must make rays re-enter"
        );
        assert!(
            met.mean_abs <= NONCONVEX_MEAN,
            "{preset}: mean {}",
            met.mean_abs
        );
        assert_eq!(wrong, NONCONVEX_WRONG_ORDER_PX, "{preset}: {wrong} px");
    }
}

/// Perspective: with `--interp perspective` the fragment attributes are exact (planar entry
/// and exit surfaces, `l` from the depths), so PT meets the ray caster at the same floor as
/// the orthographic case (measured mean 1.3e-7); screen-linear interpolation, as the 2002
/// hardware did, adds an error (measured mean 2.2e-4, max 2.8e-3 at fov 50°) that the test
/// requires to be larger.
const PERSPECTIVE_MEAN: f64 = 2e-6;

#[test]
fn perspective_interpolation_is_exact_and_screen_linear_is_not() {
    let (mesh, tf, _) = scene("prototype", 120, 90);
    let cam = Camera::orbit(
        DVec3::ZERO,
        -60.0,
        25.0,
        3.0,
        Projection::Perspective { fov_deg: 50.0 },
        120,
        90,
    )
    .unwrap();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let reference = renderers::raycast::render(&mesh, &cam, &m).image;
    let order = mpvo_order(&mesh, &cam);
    let draw = |interp| {
        render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&m),
            &PtOptions {
                interp,
                ..PtOptions::default()
            },
        )
        .0
    };
    let persp = compare(
        &draw(renderers::pt::Interp::Perspective),
        &reference,
        ("p", "r"),
        None,
    )
    .unwrap();
    let screen = compare(
        &draw(renderers::pt::Interp::Screen),
        &reference,
        ("s", "r"),
        None,
    )
    .unwrap();
    eprintln!("perspective camera: perspective-correct {persp:?}; screen-linear {screen:?}");
    assert!(
        persp.mean_abs <= PERSPECTIVE_MEAN,
        "perspective-correct mean {}",
        persp.mean_abs
    );
    assert!(
        screen.mean_abs > 2.0 * persp.mean_abs,
        "screen-linear interpolation should cost accuracy under perspective"
    );
}

#[test]
fn u8_framebuffer_rounds_every_blend() {
    let (mesh, tf, cam) = scene("prototype", 96, 72);
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let order = mpvo_order(&mesh, &cam);
    let f32_img = render(
        &mesh,
        &tf,
        &cam,
        &order,
        &Shading::Segment(&m),
        &PtOptions::default(),
    )
    .0;
    let u8_opts = PtOptions {
        framebuffer: renderers::pt::Framebuffer::U8,
        ..PtOptions::default()
    };
    let u8_img = render(&mesh, &tf, &cam, &order, &Shading::Segment(&m), &u8_opts).0;
    // Every stored value is a multiple of 1/255.
    assert!(
        u8_img
            .data
            .iter()
            .flatten()
            .all(|v| ((v * 255.0).round() - v * 255.0).abs() < 1e-3)
    );
    let e = compare(&u8_img, &f32_img, ("u8", "f32"), None).unwrap();
    eprintln!("u8 framebuffer vs f32: {e:?}");
    // Rounding after every blend drifts beyond one level (1/255) where many thin cells
    // overlap (measured: max 0.0144 = 3.7 levels, mean 2.9e-3): the 8-bit framebuffer is
    // measurably worse (claim 11), not just quantised once.
    assert!(e.max_abs > 0.5 / 255.0, "u8 max error {}", e.max_abs);
}

// ---------------------------------------------------------------- exact order (issue 9)

/// Appends a parallelepiped `corner(i, j, k)` (`i, j, k ∈ {0, 1}`, an affine image of the
/// unit cube) as six tetrahedra around its main diagonal, with scalar `s` at its points.
fn push_box(
    raw: &mut renderers::mesh::RawMesh,
    corner: impl Fn(f64, f64, f64) -> [f64; 3],
    s: f64,
) {
    let base = raw.positions.len() as u32;
    for k in 0..2 {
        for j in 0..2 {
            for i in 0..2 {
                raw.positions.push(corner(i as f64, j as f64, k as f64));
                raw.fields[0].values.push(s);
            }
        }
    }
    let id = |i: u32, j: u32, k: u32| base + i + 2 * j + 4 * k;
    let axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    for (a, b) in [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)] {
        let (ea, eb) = (axes[a], axes[b]);
        raw.tets.push([
            id(0, 0, 0),
            id(ea[0], ea[1], ea[2]),
            id(ea[0] + eb[0], ea[1] + eb[1], ea[2] + eb[2]),
            id(1, 1, 1),
        ]);
    }
}

fn empty_raw(name: &str) -> renderers::mesh::RawMesh {
    renderers::mesh::RawMesh {
        source: name.into(),
        positions: Vec::new(),
        tets: Vec::new(),
        fields: vec![renderers::mesh::ScalarField::new("s", Vec::new())],
        default_field: Some(0),
        withheld: Vec::new(),
        records: renderers::mesh::Records::Identity,
        notes: Vec::new(),
    }
}

/// Two disjoint convex blobs where MPVO's fallback is wrong: a long slab `A` tilted in depth
/// (its cells' centroids 6 or more units deep) and a small box `B` just behind `A`'s near
/// end (centroid 4.6 deep). Farthest centroid first draws all of `A` and then `B` over it,
/// although `B` is behind `A` on every pixel of its footprint. Viewed along +z, orthographic.
fn two_blobs() -> (Mesh, TransferFunction, Camera) {
    let mut raw = empty_raw("two-blobs");
    // A: x in [0, 8], y in [0, 1], 0.5 thick in z, z = 18 − 2x (the near end at x = 8).
    push_box(
        &mut raw,
        |i, j, k| [8.0 * i, j, 18.0 - 16.0 * i + 0.5 * k],
        0.1,
    );
    // B: x in [7.2, 8], y in [0.2, 0.8], z in [4.4, 4.8]; A's back face is at z ≤ 4.1 there.
    push_box(
        &mut raw,
        |i, j, k| [7.2 + 0.8 * i, 0.2 + 0.6 * j, 4.4 + 0.4 * k],
        0.9,
    );
    let mesh = Mesh::build(raw, None).unwrap();
    assert!(mesh.report().folded_faces.count == 0 && mesh.tets().len() == 12);
    // Red at s = 0, blue at s = 1, uniform extinction: the two blobs' order changes the hue.
    let tf = TransferFunction::new(
        "red-blue",
        vec![(0.0, [1.0, 0.0, 0.0]), (1.0, [0.0, 0.0, 1.0])],
        vec![(0.0, 1.5), (1.0, 1.5)],
        &fits::tf::TfSource::Code,
    )
    .unwrap();
    let cam = Camera::look_at(
        DVec3::new(4.0, 0.5, -10.0),
        DVec3::new(4.0, 0.5, 0.0),
        DVec3::Y,
        Projection::Orthographic { height: 3.0 },
        180,
        60,
    )
    .unwrap();
    (mesh, tf, cam)
}

/// Pixels of the two-blob scene that MPVO's fallback must get visibly wrong: half of `B`'s
/// footprint (0.8 × 0.6 units at 20 px per unit: 192 px; measured: 192 wrong for both
/// `mpvo` and `centroid`, mean 5.7e-3, against `mpvonc`'s 0 and mean 7.3e-9).
const TWO_BLOBS_MIN_WRONG_PX: usize = 96;

/// Issue 9, defect 8: on a non-convex mesh where MPVO's farthest-centroid fallback orders a
/// pair wrongly, `mpvonc` matches the ray caster within the PT-exact bounds (and no pixel
/// off by more than 1/255), while `mpvo` and `centroid` do not.
#[test]
fn mpvonc_is_exact_where_the_mpvo_fallback_is_wrong() {
    let (mesh, tf, cam) = two_blobs();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let reference = renderers::raycast::render(&mesh, &cam, &m);
    assert!(
        reference.stats.reentered_rays > 0,
        "rays must leave A and enter B"
    );
    let draw = |order: &renderers::pt::Order| {
        render(
            &mesh,
            &tf,
            &cam,
            order,
            &Shading::Segment(&m),
            &PtOptions::default(),
        )
        .0
    };
    let exact = mpvonc_order(&mesh, &cam);
    assert_eq!(exact.cycles, 0, "two convex blobs: no cycle");
    let mut sorted = exact.tets.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..mesh.tets().len() as u32).collect::<Vec<_>>());
    let img = draw(&exact);
    let met = compare(&img, &reference.image, ("mpvonc", "raycast"), None).unwrap();
    let wrong = pixels_differing(&img, &reference.image, 1.0 / 255.0);
    eprintln!("two blobs, mpvonc vs ray caster: {met:?}; {wrong} px off by > 1/255");
    assert_eq!(coverage_mismatch(&img, &reference.image), 0);
    assert!(met.mean_abs <= PT_EXACT_MEAN, "mean {}", met.mean_abs);
    assert!(met.p99_abs <= PT_EXACT_P99, "p99 {}", met.p99_abs);
    assert_eq!(wrong, NONCONVEX_WRONG_ORDER_PX);
    for (name, order) in [
        ("mpvo", mpvo_order(&mesh, &cam)),
        ("centroid", centroid_order(&mesh, &cam)),
    ] {
        let img = draw(&order);
        let met = compare(&img, &reference.image, (name, "raycast"), None).unwrap();
        let wrong = pixels_differing(&img, &reference.image, 1.0 / 255.0);
        eprintln!("two blobs, {name} vs ray caster: {met:?}; {wrong} px off by > 1/255");
        assert!(
            wrong >= TWO_BLOBS_MIN_WRONG_PX && met.mean_abs > PT_EXACT_MEAN,
            "{name} should order B over A: {wrong} px"
        );
    }
}

/// `mpvonc` on the non-convex presets (where MPVO happens to be right from the default
/// view): the same bounds as MPVO there, and the same image as MPVO.
#[test]
fn mpvonc_on_the_non_convex_presets() {
    for preset in ["lshape:6000", "cavity:6000"] {
        let (mesh, tf, cam) = scene(preset, 120, 90);
        let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
        let reference = renderers::raycast::render(&mesh, &cam, &m);
        let order = mpvonc_order(&mesh, &cam);
        let (img, _) = render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&m),
            &PtOptions::default(),
        );
        let met = compare(&img, &reference.image, ("pt", "raycast"), None).unwrap();
        let wrong = pixels_differing(&img, &reference.image, 1.0 / 255.0);
        eprintln!(
            "{preset}: PT+MPVONC vs ray caster {met:?}; {wrong} px off by > 1/255; cycles {}; sort {:?}",
            order.cycles, order.time
        );
        assert_eq!(order.cycles, 0, "{preset}");
        assert!(
            met.mean_abs <= NONCONVEX_MEAN,
            "{preset}: mean {}",
            met.mean_abs
        );
        assert_eq!(wrong, NONCONVEX_WRONG_ORDER_PX, "{preset}: {wrong} px");
    }
}

/// Three sticks that each lie over the next where they cross (the classic cyclic overlap):
/// no order is right for every pixel. `mpvonc` finds the cycle through the pixel rays and
/// counts it (MPVO cannot see it: the sticks share no face), and still emits every cell
/// once.
#[test]
fn mpvonc_counts_a_visibility_cycle() {
    let mut raw = empty_raw("three-sticks");
    for k in 0..3 {
        let a = |k: usize| {
            let t = std::f64::consts::TAU * k as f64 / 3.0;
            [t.cos(), t.sin()]
        };
        let (c0, c1) = (a(k), a((k + 1) % 3));
        let d = [c1[0] - c0[0], c1[1] - c0[1]];
        let perp = [-d[1] * 0.08, d[0] * 0.08];
        // From 0.3 before corner k to 0.3 past corner k + 1, rising in z from 0 to 2: at
        // every corner the stick that ends there is deeper than the one that starts.
        push_box(
            &mut raw,
            |i, j, kk| {
                let u = -0.3 + 1.6 * i;
                [
                    c0[0] + u * d[0] + (j - 0.5) * perp[0],
                    c0[1] + u * d[1] + (j - 0.5) * perp[1],
                    2.0 * i + 0.1 * kk,
                ]
            },
            0.3 * k as f64,
        );
    }
    let mesh = Mesh::build(raw, None).unwrap();
    let cam = Camera::look_at(
        DVec3::new(0.0, 0.0, -10.0),
        DVec3::ZERO,
        DVec3::Y,
        Projection::Orthographic { height: 4.0 },
        96,
        96,
    )
    .unwrap();
    let nc = mpvonc_order(&mesh, &cam);
    let mpvo = mpvo_order(&mesh, &cam);
    eprintln!(
        "three sticks: mpvonc cycles {}, mpvo cycles {}",
        nc.cycles, mpvo.cycles
    );
    assert!(nc.cycles >= 1, "the cycle is counted");
    assert_eq!(mpvo.cycles, 0, "MPVO sees no relation between the sticks");
    let mut sorted = nc.tets.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..mesh.tets().len() as u32).collect::<Vec<_>>());
}

/// PT with the eye inside the mesh (perspective) or its eye plane cutting the mesh
/// (orthographic), against the ray caster, whose rays start at the eye plane: the cells cut
/// by it are drawn by per-pixel intersection and the cells behind it are left out
/// (perspective-correct interpolation elsewhere, so the rest is exact too). Measured: mean
/// 2.7e-8 (perspective, 12 cells cut) and 3.4e-8 (orthographic, 439 cut), p99 1.2e-7 (one
/// f32 ulp) on both; the bounds are about 10×. Before, the cells around a perspective eye
/// were dropped as off-screen and an orthographic camera drew the cells behind it.
const NEAR_PLANE_MEAN: f64 = 3e-7;
/// See [`NEAR_PLANE_MEAN`]: the p99 of the per-pixel error.
const NEAR_PLANE_P99: f64 = 1.2e-6;

/// A 96×72 perspective camera (70°) with the eye just off the centre of `mesh`'s bounds,
/// looking along (1, 0.3, 0.2) of their extent: the eye plane cuts cells.
fn eye_inside(mesh: &Mesh) -> Result<Camera, renderers::camera::CameraError> {
    let b = mesh.bounds();
    let (lo, hi) = (DVec3::from(b.min), DVec3::from(b.max));
    let centre = 0.5 * (lo + hi);
    Camera::look_at(
        centre + DVec3::new(0.013, -0.007, 0.011) * (hi - lo),
        centre + DVec3::new(1.0, 0.3, 0.2) * (hi - lo),
        DVec3::Z,
        Projection::Perspective { fov_deg: 70.0 },
        96,
        72,
    )
}

#[test]
fn eye_inside_the_mesh_is_clipped_at_the_near_plane_as_the_reference() {
    let src = MeshSource::parse("prototype:3000", None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let b = mesh.bounds();
    let (lo, hi) = (DVec3::from(b.min), DVec3::from(b.max));
    let centre = 0.5 * (lo + hi);
    let cams = [
        ("perspective, eye at the centre", eye_inside(&mesh)),
        (
            "orthographic, eye plane through the centre",
            Camera::look_at(
                centre,
                centre + DVec3::new(1.0, 0.4, 0.3),
                DVec3::Z,
                Projection::Orthographic {
                    height: 1.2 * (hi - lo).length(),
                },
                96,
                72,
            ),
        ),
    ];
    for (name, cam) in cams {
        let cam = cam.unwrap();
        let reference = renderers::raycast::render(&mesh, &cam, &m).image;
        let order = mpvo_order(&mesh, &cam);
        let (img, st) = render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&m),
            &PtOptions {
                interp: renderers::pt::Interp::Perspective,
                ..PtOptions::default()
            },
        );
        let met = compare(&img, &reference, ("pt", "raycast"), None).unwrap();
        eprintln!(
            "{name}: PT vs ray caster {met:?}; {} cut by the near plane, {} off-screen or behind",
            st.near_clipped, st.culled_offscreen
        );
        assert!(st.near_clipped > 0, "{name}: the eye plane cuts cells");
        assert!(
            met.mean_abs <= NEAR_PLANE_MEAN,
            "{name}: mean {}",
            met.mean_abs
        );
        assert!(met.p99_abs <= NEAR_PLANE_P99, "{name}: p99 {}", met.p99_abs);
        assert_eq!(coverage_mismatch(&img, &reference), 0, "{name}: coverage");
    }
}

/// Front to back (`PtOptions::front_to_back`) against the default back-to-front image, per
/// channel: the two orders round differently, and the fragments skipped behind an opaque
/// pixel (α ≥ `OPAQUE_ALPHA` = 1 − 2⁻²⁰) could have added at most 2⁻²⁰ ≈ 9.5e-7. Measured
/// max 1.2e-7 … 8.3e-7 (prototype, `smooth`), 9.5e-7 (`opaque`, poly2) and 1.13e-6
/// (`opaque`, vertex-linear) at 160×120, 8.3e-7 and 9.5e-7 on the real blunt fin at
/// 640×480 (poly2, `bluntfin` and `opaque`); the bound allows 2.2× the largest. A reversed
/// order composited with "over", or a skip before the pixel is opaque, is off by far more.
const FRONT_TO_BACK_MAX: f32 = 2.5e-6;

#[test]
fn front_to_back_skips_only_what_cannot_show() {
    use renderers::pt::OPAQUE_ALPHA;
    let (mesh, _, cam) = scene("prototype", 160, 120);
    // The eye inside the mesh, so that near-plane cells (drawn per pixel) are composited too.
    let inside = eye_inside(&mesh).unwrap();
    const { assert!(OPAQUE_ALPHA < 1.0 && 1.0 - OPAQUE_ALPHA <= 1e-6) };
    let mut skipped_on_opaque = 0;
    for tf_name in ["smooth", "opaque"] {
        let tf = fits::tf::builtin(tf_name).unwrap();
        let poly2 = Method::build("poly2", &tf, &TableSpec::default()).unwrap();
        let analytic = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
        for (cam_name, cam) in [("framing", &cam), ("eye inside", &inside)] {
            let order = centroid_order(&mesh, cam);
            for (what, shading) in [
                ("poly2", Shading::Segment(&poly2)),
                ("vertex-linear", Shading::VertexLinear(&analytic)),
                ("constant", Shading::Constant([0.2, 0.1, 0.05, 0.3])),
            ] {
                let draw = |front_to_back: bool, threads: usize| {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    let opts = PtOptions {
                        front_to_back,
                        ..PtOptions::default()
                    };
                    pool.install(|| render(&mesh, &tf, cam, &order, &shading, &opts))
                };
                let (back, bs) = draw(false, 2);
                let (front, fs) = draw(true, 2);
                let (front1, _) = draw(true, 1);
                let case = format!("{tf_name}, {cam_name}, {what}");
                assert!(front == front1, "{case}: 1 and 2 threads differ");
                assert_eq!(
                    coverage_mismatch(&front, &back),
                    0,
                    "{case}: the covered pixels are the same"
                );
                let max = front
                    .data
                    .iter()
                    .zip(&back.data)
                    .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
                    .fold(0f32, f32::max);
                eprintln!(
                    "{case}: max |front − back| {max:.2e}; fragments {} of {}, {} skipped, {} visits dropped",
                    fs.fragments, bs.fragments, fs.occluded_fragments, fs.occluded_visits
                );
                assert!(max <= FRONT_TO_BACK_MAX, "{case}: max difference {max}");
                assert!(
                    back.data.iter().any(|p| p[3] > 0.0),
                    "{case}: something drawn"
                );
                assert_eq!((bs.occluded_fragments, bs.occluded_visits), (0, 0));
                assert!(fs.fragments <= bs.fragments, "{case}");
                if tf_name == "opaque" && what != "constant" {
                    skipped_on_opaque += fs.occluded_fragments + fs.occluded_visits;
                    assert!(fs.occluded_fragments > 0, "{case}");
                }
                if tf_name == "opaque" && what == "poly2" && cam_name == "framing" {
                    // Measured 40,372 of 195,637 (vertex-linear, zero at the silhouettes,
                    // saturates later: 147,096).
                    assert!(
                        fs.fragments * 3 < bs.fragments,
                        "{case}: an opaque TF saturates pixels early: {} of {} fragments made",
                        fs.fragments,
                        bs.fragments
                    );
                }
            }
        }
    }
    assert!(skipped_on_opaque > 0);
}
