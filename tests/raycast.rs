//! The reference ray caster: the golden cylinder image, `analytic` against `exact`, exact
//! chords on an axis-aligned grid (rays through vertices and along edges), non-convex meshes
//! and perspective cameras against a brute-force per-tetrahedron clip, the blunt fin's
//! degenerate cells, and thread-count independence.

use fits::tf::TfSource;
use fits::{Method, Rgba, SegmentMethod, TableSpec, TransferFunction};
use glam::DVec3;
use ptbench_tests::shared_path;
use renderers::Mesh;
use renderers::camera::{Camera, Projection};
use renderers::generate::DEFAULT_SEED;
use renderers::generate::grid::{five_split, point_index};
use renderers::image::{Image, compare};
use renderers::mesh::{FACES, RawMesh, Records, ScalarField, signed_volume6};
use renderers::raycast::{self, RaycastOutput};
use renderers::source::{MeshSource, load};

/// Mean absolute error (premultiplied RGBA, over pixels covered in either image) allowed
/// against the independent golden image: the golden README's "fair test". Measured here
/// (`GOLDEN_MEASURED` in the test output): mean 0, max 0 — every covered pixel is
/// bit-identical in f32 to the golden image.
const GOLDEN_MEAN_TOL: f64 = 1e-6;

/// Pixels whose coverage may differ from the golden image's: only pixel centres exactly on
/// a silhouette edge can differ (the two implementations break that tie differently).
/// Measured: 0 of 13,824 at 192×72; allowing 2.
const GOLDEN_COVERAGE_DIFF_MAX: usize = 2;

/// `analytic` and `exact` agree per segment to ~1e-12 absolute (the golden-segment tests);
/// a pixel composites up to a few hundred segments, so 1e-9 per channel has ample margin.
const ANALYTIC_EXACT_TOL: f64 = 1e-9;

/// The walk and the brute-force clip compute the same segments by different arithmetic
/// (edge tests and barycentric points against plane clipping); their composited pixels
/// agree to rounding of depths (~1e-15 relative) propagated through the integral.
/// Measured: 0 (bit-identical f32 pixels) on every scene below; f64 results that differ by
/// ~1e-15 can still round to neighbouring f32 values, so two f32 ulps of 1.0 are allowed.
const BRUTE_FORCE_MAX_TOL: f64 = 2.4e-7;

/// Exact chord on an axis-aligned box: `α = 1 − exp(−ρ·L)` from the walk's summed segment
/// lengths; stored as f32, so one f32 ulp of α (≈6e-8 near 1) is the floor.
const CHORD_TOL: f64 = 2e-7;

fn golden_up() -> DVec3 {
    // The golden README's up vector, literally.
    #[allow(clippy::approx_constant)]
    DVec3::new(0.7071, 0.7071, 0.0)
}

fn golden_camera() -> Camera {
    Camera::look_at(
        DVec3::new(0.12, -0.12, 0.08),
        DVec3::new(0.0, 0.0, 0.05),
        golden_up(),
        Projection::Orthographic { height: 0.04 },
        192,
        72,
    )
    .unwrap()
}

fn method(name: &str, tf: &TransferFunction) -> Method {
    Method::build(name, tf, &TableSpec::default()).unwrap()
}

fn preset(spec: &str) -> Mesh {
    load(
        &MeshSource::parse(spec, None, None).unwrap(),
        None,
        DEFAULT_SEED,
    )
    .unwrap()
}

fn framing(mesh: &Mesh, w: u32, h: u32) -> Camera {
    let b = mesh.bounds();
    Camera::framing(DVec3::from_array(b.min), DVec3::from_array(b.max), w, h).unwrap()
}

fn coverage_diff(a: &Image, b: &Image) -> usize {
    let (ca, cb) = (a.coverage.as_ref().unwrap(), b.coverage.as_ref().unwrap());
    ca.iter()
        .zip(cb)
        .filter(|(x, y)| (**x > 0.0) != (**y > 0.0))
        .count()
}

fn max_abs(a: &Image, b: &Image) -> f64 {
    a.data
        .iter()
        .zip(&b.data)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] as f64 - q[c] as f64).abs()))
        .fold(0.0, f64::max)
}

fn assert_finite(out: &RaycastOutput) {
    assert!(
        out.image
            .data
            .iter()
            .all(|p| p.iter().all(|x| x.is_finite())),
        "non-finite pixel"
    );
    assert_eq!(out.stats.non_finite, 0, "{:?}", out.stats);
}

/// The brute-force reference: every tetrahedron clipped against every ray (no adjacency),
/// segments sorted by depth, integrated by `m` and composited front to back in f64, rays
/// starting at the camera's ray origin. Slow; for small meshes and images.
fn brute_force(mesh: &Mesh, cam: &Camera, m: &impl SegmentMethod) -> Image {
    let p = mesh.positions();
    let s = mesh.scalar();
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut img = Image::new(w, h);
    let mut cov = vec![0.0f32; w * h];
    let mut segs: Vec<(f64, f64, f64, f64)> = Vec::new();
    for j in 0..h {
        for i in 0..w {
            let r = cam.pixel_ray(i as u32, j as u32);
            segs.clear();
            for &t in mesh.tets() {
                let v = t.map(|k| DVec3::from_array(p[k as usize]));
                let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
                let mut out = false;
                for f in FACES {
                    let (a, b, c) = (v[f[0]], v[f[1]], v[f[2]]);
                    let n = (b - a).cross(c - a);
                    let num = n.dot(a - r.origin);
                    let den = n.dot(r.dir);
                    if den == 0.0 {
                        out |= num < 0.0;
                    } else if den < 0.0 {
                        t0 = t0.max(num / den);
                    } else {
                        t1 = t1.min(num / den);
                    }
                }
                if out || t1 <= t0 {
                    continue;
                }
                let pts = t.map(|k| p[k as usize]);
                let vol = signed_volume6(&pts, [0, 1, 2, 3]);
                let scalar = |x: DVec3| {
                    (0..4)
                        .map(|k| {
                            let mut q = pts;
                            q[k] = x.to_array();
                            signed_volume6(&q, [0, 1, 2, 3]) / vol * s[t[k] as usize]
                        })
                        .sum::<f64>()
                };
                let (x0, x1) = (r.origin + t0 * r.dir, r.origin + t1 * r.dir);
                segs.push((t0, t1, scalar(x0), scalar(x1)));
            }
            if segs.is_empty() {
                continue;
            }
            segs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut acc = Rgba::ZERO;
            for &(t0, t1, s0, s1) in &segs {
                acc = acc.over(m.integrate(s0, s1, t1 - t0));
            }
            img.data[j * w + i] = acc.to_f32();
            cov[j * w + i] = 1.0;
        }
    }
    img.coverage = Some(cov);
    img
}

fn constant_tf(rho: f64, c: [f64; 3]) -> TransferFunction {
    TransferFunction::new(
        "constant",
        vec![(0.0, c), (1.0, c)],
        vec![(0.0, rho), (1.0, rho)],
        &TfSource::Code,
    )
    .unwrap()
}

/// The unit cube `[0, 1]³` as an unjittered five-split grid of `n³` cells, scalar `x`.
fn unit_grid(n: usize) -> Mesh {
    let d = [n + 1; 3];
    let mut pos = vec![[0.0; 3]; d[0] * d[1] * d[2]];
    for k in 0..d[2] {
        for j in 0..d[1] {
            for i in 0..d[0] {
                pos[point_index(d, i, j, k)] = [
                    i as f64 / n as f64,
                    j as f64 / n as f64,
                    k as f64 / n as f64,
                ];
            }
        }
    }
    let (tets, _) = five_split(d, |_, _, _| true);
    let x = pos.iter().map(|p| p[0]).collect();
    Mesh::build(
        RawMesh {
            source: "unit grid".into(),
            positions: pos,
            tets,
            fields: vec![ScalarField::new("x", x)],
            default_field: Some(0),
            withheld: Vec::new(),
            records: Records::Identity,
            notes: vec![],
        },
        None,
    )
    .unwrap()
}

#[test]
fn matches_the_golden_cylinder_image() {
    let (Some(mesh_p), Some(tf_p), Some(gold_p)) = (
        shared_path("data/cylinder_tets/CylinderLinear.vtk"),
        shared_path("golden/tf_cylinder.json"),
        shared_path("golden/cylinder_reference.exr"),
    ) else {
        return;
    };
    let src = MeshSource::parse(mesh_p.to_str().unwrap(), None, None).unwrap();
    let mesh = load(&src, Some("vel_norm"), DEFAULT_SEED).unwrap();
    let tf = TransferFunction::from_path(&tf_p, None).unwrap();
    let gold = Image::read_exr(&gold_p).unwrap();
    let out = raycast::render(&mesh, &golden_camera(), &method("analytic", &tf));
    assert_finite(&out);
    let m = compare(&out.image, &gold, ("raycast", "golden"), None).unwrap();
    let dc = coverage_diff(&out.image, &gold);
    eprintln!(
        "GOLDEN_MEASURED: mean {:.3e} max {:.3e} p99 {:.3e} rmse {:.3e} over {} covered; \
         coverage differs on {dc}; {:?}",
        m.mean_abs, m.max_abs, m.p99_abs, m.rmse, m.covered_pixels, out.stats
    );
    assert!(m.mean_abs <= GOLDEN_MEAN_TOL, "{m:?}");
    assert!(
        dc <= GOLDEN_COVERAGE_DIFF_MAX,
        "coverage differs on {dc} pixels"
    );
    assert!(
        m.covered_pixels > 1000,
        "the golden view covers the cylinder"
    );
    assert_eq!(out.stats.stuck, 0);
}

#[test]
fn analytic_and_exact_integrators_agree() {
    let mesh = preset("prototype:2000");
    let tf = fits::tf::builtin("spiky").unwrap();
    let cam = framing(&mesh, 48, 36);
    let a = raycast::render(&mesh, &cam, &method("analytic", &tf));
    let e = raycast::render(&mesh, &cam, &method("exact", &tf));
    let d = max_abs(&a.image, &e.image);
    eprintln!("analytic vs exact: max {d:.3e}");
    assert!(d <= ANALYTIC_EXACT_TOL, "{d}");
    assert_eq!(a.image.coverage, e.image.coverage);
    assert!(a.stats.covered > 500);
}

#[test]
fn axis_aligned_grid_gives_exact_chords_through_vertices_and_edges() {
    // Pixel centres fall on grid lines x, y ∈ {−0.25, 0, 0.25, …, 1.5}: rays run exactly
    // through vertices and along edges (the tie-breaking cases), and on the box's faces.
    let mesh = unit_grid(4);
    let rho = 1.7;
    let tf = constant_tf(rho, [0.3, 0.6, 0.9]);
    let cam = Camera::look_at(
        DVec3::new(0.625, 0.625, 5.0),
        DVec3::new(0.625, 0.625, 0.0),
        DVec3::Y,
        Projection::Orthographic { height: 2.0 },
        8,
        8,
    )
    .unwrap();
    let out = raycast::render(&mesh, &cam, &method("exact", &tf));
    assert_finite(&out);
    let want = 1.0 - (-rho).exp();
    for j in 0..8 {
        for i in 0..8 {
            let r = cam.pixel_ray(i, j);
            let (x, y) = (r.origin.x, r.origin.y);
            let px = out.image.at(i as usize, j as usize);
            let covered = out.image.coverage.as_ref().unwrap()[j as usize * 8 + i as usize] > 0.0;
            let (strict, loose) = (1e-12..=1.0 - 1e-12, -1e-12..=1.0 + 1e-12);
            let inside = strict.contains(&x) && strict.contains(&y);
            let outside = !(loose.contains(&x) && loose.contains(&y));
            if inside {
                assert!(covered, "({x}, {y}) inside but not covered");
            }
            if outside {
                assert!(!covered, "({x}, {y}) outside but covered");
            }
            if covered {
                assert!(
                    (px[3] as f64 - want).abs() <= CHORD_TOL,
                    "({x}, {y}): alpha {} want {want}",
                    px[3]
                );
                assert!((px[0] as f64 - 0.3 * want).abs() <= CHORD_TOL);
            }
        }
    }
    assert_eq!(out.stats.stuck, 0);
}

#[test]
fn perspective_and_eye_inside_match_brute_force() {
    let mesh = unit_grid(3);
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = method("exact", &tf);
    for (eye, what) in [
        (DVec3::new(1.6, -0.7, 1.3), "outside"),
        (DVec3::new(0.4, 0.55, 0.45), "inside"),
    ] {
        let cam = Camera::look_at(
            eye,
            DVec3::new(0.5, 0.5, 0.5) + DVec3::new(0.01, 0.02, -0.03),
            DVec3::Z,
            Projection::Perspective { fov_deg: 70.0 },
            40,
            30,
        )
        .unwrap();
        let out = raycast::render(&mesh, &cam, &m);
        assert_finite(&out);
        let bf = brute_force(&mesh, &cam, &m);
        let d = max_abs(&out.image, &bf);
        let dc = coverage_diff(&out.image, &bf);
        eprintln!(
            "perspective, eye {what}: max {d:.3e}, coverage diff {dc}, {:?}",
            out.stats
        );
        assert!(d <= BRUTE_FORCE_MAX_TOL, "eye {what}: {d}");
        assert_eq!(dc, 0, "eye {what}");
        assert!(out.stats.covered > 200, "{:?}", out.stats);
    }
}

#[test]
fn non_convex_meshes_reenter_and_match_brute_force() {
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = method("exact", &tf);
    for spec in ["lshape:3000", "cavity:3000"] {
        let mesh = preset(spec);
        let cam = framing(&mesh, 40, 30);
        let out = raycast::render(&mesh, &cam, &m);
        assert_finite(&out);
        let bf = brute_force(&mesh, &cam, &m);
        let d = max_abs(&out.image, &bf);
        let dc = coverage_diff(&out.image, &bf);
        eprintln!("{spec}: max {d:.3e}, coverage diff {dc}, {:?}", out.stats);
        assert!(out.stats.reentered_rays > 20, "{spec}: rays must re-enter");
        assert!(d <= BRUTE_FORCE_MAX_TOL, "{spec}: {d}");
        assert_eq!(dc, 0, "{spec}");
        assert_eq!(out.stats.stuck, 0);
    }
}

#[test]
fn early_termination_is_counted_and_changes_nothing_visible() {
    // The `opaque` TF (ρ 40–200 per unit on a mesh of size 2) saturates most rays.
    let mesh = preset("prototype:1500");
    let tf = fits::tf::builtin("opaque").unwrap();
    let m = method("exact", &tf);
    let cam = framing(&mesh, 32, 24);
    let out = raycast::render(&mesh, &cam, &m);
    assert_finite(&out);
    assert!(
        out.stats.terminated > 100,
        "most rays saturate: {:?}",
        out.stats
    );
    // What termination leaves out is below TERMINATION_TRANSMITTANCE (1e-9), far below the
    // f32 rounding that the comparison already allows.
    let bf = brute_force(&mesh, &cam, &m);
    let d = max_abs(&out.image, &bf);
    eprintln!(
        "opaque: max {d:.3e} against the unterminated brute force, {:?}",
        out.stats
    );
    assert!(d <= BRUTE_FORCE_MAX_TOL, "{d}");
}

#[test]
fn stuck_walks_are_counted_and_resume_at_the_next_entry() {
    // A cap of 2 cells per walk makes every ray that crosses more cells stuck: each must be
    // counted once, stay finite, and resume at the next entry face beyond its depth.
    let mesh = preset("lshape:3000");
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = method("exact", &tf);
    let cam = framing(&mesh, 40, 30);
    let opts = raycast::RaycastOptions {
        max_walk_steps: 2,
        ..Default::default()
    };
    let capped = raycast::render_opts(&mesh, &cam, &m, &opts);
    let full = raycast::render(&mesh, &cam, &m);
    assert_finite(&capped);
    eprintln!("capped: {:?}", capped.stats);
    assert!(capped.stats.stuck > 100, "{:?}", capped.stats);
    assert!(capped.stats.stuck <= capped.stats.covered);
    assert_eq!(full.stats.stuck, 0);
    // Capped rays integrate less of the mesh, never more.
    let cov = full.image.coverage.as_ref().unwrap();
    for (k, (a, b)) in capped.image.data.iter().zip(&full.image.data).enumerate() {
        assert!(a[3] <= b[3] + 1e-7, "pixel {k}: {} > {}", a[3], b[3]);
        assert_eq!(capped.image.coverage.as_ref().unwrap()[k], cov[k]);
    }
}

fn bluntfin() -> Option<Mesh> {
    let xyz = shared_path("data/bluntfin/bluntfinxyz.bin")?;
    let q = shared_path("data/bluntfin/bluntfinq.bin")?;
    let src = MeshSource::parse(xyz.to_str().unwrap(), Some(&q), None).unwrap();
    Some(load(&src, None, DEFAULT_SEED).unwrap())
}

#[test]
fn bluntfin_has_no_nan_no_stuck_rays_and_matches_brute_force() {
    let Some(mesh) = bluntfin() else { return };
    assert!(mesh.report().faces_opened_by_exclusion > 0);
    let tf = fits::tf::builtin("bluntfin").unwrap();
    let m = method("exact", &tf);
    let cam = framing(&mesh, 160, 120);
    let out = raycast::render(&mesh, &cam, &method("analytic", &tf));
    assert_finite(&out);
    eprintln!("blunt fin 160x120: {:?}", out.stats);
    // The edge tests are watertight and the walk's depth never decreases: no ray may get
    // stuck (measured: 0 at 160×120 and at 1280×960).
    assert_eq!(out.stats.stuck, 0, "{:?}", out.stats);
    assert!(out.stats.covered > 3000);
    // A coarse image against the brute force over all 187k cells: no leak at the opened
    // faces.
    let small = framing(&mesh, 20, 15);
    let a = raycast::render(&mesh, &small, &m);
    let bf = brute_force(&mesh, &small, &m);
    let d = max_abs(&a.image, &bf);
    eprintln!("blunt fin 20x15 vs brute force: max {d:.3e}");
    assert!(d <= BRUTE_FORCE_MAX_TOL, "{d}");
    assert_eq!(coverage_diff(&a.image, &bf), 0);
}

#[test]
fn image_does_not_depend_on_the_thread_count() {
    let mesh = preset("prototype:3000");
    let tf = fits::tf::builtin("steps").unwrap();
    let m = method("analytic", &tf);
    let cam = framing(&mesh, 64, 48);
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| raycast::render(&mesh, &cam, &m))
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.image, b.image);
    assert_eq!(a.stats, b.stats);
}

#[test]
#[ignore = "large image: cargo test -p ptbench-tests raycast -- --ignored"]
fn bluntfin_at_1280x960_has_no_nan_and_no_stuck_rays() {
    let Some(mesh) = bluntfin() else { return };
    let tf = fits::tf::builtin("bluntfin").unwrap();
    let out = raycast::render(&mesh, &framing(&mesh, 1280, 960), &method("analytic", &tf));
    assert_finite(&out);
    eprintln!(
        "blunt fin 1280x960: {:?}, setup {:?}, trace {:?}",
        out.stats, out.setup, out.trace
    );
    assert_eq!(out.stats.stuck, 0);
}

fn run_cli(args: &[&str]) -> anyhow::Result<()> {
    use clap::Parser;
    let cli =
        harness::cli::Cli::try_parse_from(std::iter::once("ptbench").chain(args.iter().copied()))?;
    harness::cli::run(cli).map(|_| ())
}

#[test]
fn reference_command_writes_and_reuses_the_cache() {
    let d = ptbench_tests::TempDir::new("test", "reference");
    let (out, png, cache) = (d.join("r.exr"), d.join("r.png"), d.join("cache"));
    let args = [
        "reference",
        "--mesh",
        "prototype:600",
        "--tf",
        "smooth",
        "--size",
        "24x18",
        "--azimuth",
        "30",
        "--out",
        out.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
        "--cache-dir",
        cache.to_str().unwrap(),
    ];
    run_cli(&args).unwrap();
    let first = Image::read_exr(&out).unwrap();
    assert!(png.exists());
    // The image says how it was made (it said the scene alone), and its identity stays
    // readable for `compare`.
    let comment = Image::read_exr_comment(&out).unwrap().unwrap();
    for field in [
        "| command ",
        "| commit ",
        "| machine ",
        "| date ",
        "identity: mesh=",
    ] {
        assert!(comment.contains(field), "{field} in {comment}");
    }
    assert!(comment.ends_with("--size 24x18"), "{comment}");
    let cached: Vec<_> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(cached.len(), 2, "{cached:?}"); // the image and its key
    // The same request again: served from the cache, identical.
    std::fs::remove_file(&out).unwrap();
    run_cli(&args).unwrap();
    assert_eq!(Image::read_exr(&out).unwrap(), first);
    // The library call sees the hit; a different camera misses.
    let mesh = preset("prototype:600");
    let tf = fits::tf::builtin("smooth").unwrap();
    let key = harness::reference_cmd::mesh_key(&mesh);
    let ca = harness::camera_args::CameraArgs {
        size: (24, 18),
        azimuth: Some(30.0),
        ..Default::default()
    };
    let cam = ca.camera(mesh.bounds()).unwrap();
    let integ = harness::reference_cmd::Integrator::Analytic;
    let hit =
        harness::reference_cmd::reference(&mesh, &key, &tf, &cam, integ, Some(&cache)).unwrap();
    assert!(hit.cached);
    assert_eq!(hit.image, first);
    let other = framing(&mesh, 24, 18);
    let miss = harness::reference_cmd::reference(&mesh, &key, &tf, &other, integ, None).unwrap();
    assert!(!miss.cached);
    assert_ne!(miss.image, first);
    // --no-cache recomputes the same image (without --cache-dir, which it refuses).
    let mut nc: Vec<&str> = args[..args.len() - 2].to_vec();
    assert_eq!(args[args.len() - 2], "--cache-dir");
    nc.push("--no-cache");
    run_cli(&nc).unwrap();
    assert_eq!(Image::read_exr(&out).unwrap(), first);
}

#[test]
fn camera_options_give_exact_cameras_and_clear_errors() {
    use harness::camera_args::CameraArgs;
    let mesh = unit_grid(1);
    let exact = CameraArgs {
        size: (192, 72),
        eye: Some(DVec3::new(0.12, -0.12, 0.08)),
        look: Some(DVec3::new(0.0, 0.0, 0.05)),
        up: Some(golden_up()),
        ortho_height: Some(0.04),
        ..Default::default()
    };
    assert_eq!(exact.camera(mesh.bounds()).unwrap(), golden_camera());
    let b = mesh.bounds();
    assert_eq!(
        CameraArgs::default().camera(b).unwrap(),
        Camera::framing(
            DVec3::from_array(b.min),
            DVec3::from_array(b.max),
            1280,
            960
        )
        .unwrap()
    );
    let bad = CameraArgs {
        eye: Some(DVec3::ZERO),
        look: Some(DVec3::ZERO),
        ..Default::default()
    };
    let e = bad.camera(b).unwrap_err().to_string();
    assert!(e.contains("coincide"), "{e}");
    for (arg, want) in [
        (&["--size", "12"][..], "WxH"),
        (&["--eye", "1,2"][..], "X,Y,Z"),
        (
            &["--ortho-height", "1", "--fov", "30"][..],
            "cannot be used with",
        ),
        (
            &["--eye", "1,2,3", "--azimuth", "4"][..],
            "cannot be used with",
        ),
    ] {
        let mut a = vec!["reference", "--out", "/nonexistent/x.exr"];
        a.extend_from_slice(arg);
        let e = run_cli(&a).unwrap_err().to_string();
        assert!(e.contains(want), "{arg:?}: {e}");
    }
}

/// The reference cache is keyed by the mesh's content: a byte-identical copy of a mesh file
/// at another path (or the same file touched) has the same key, and one changed scalar
/// value changes it.
#[test]
fn reference_cache_key_is_the_mesh_content() {
    let dir = std::env::temp_dir().join(format!("ptbench-meshkey-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mesh = preset("prototype:600");
    let (a, b) = (dir.join("a.vtk"), dir.join("sub-b.vtk"));
    renderers::io::write_vtk(&mesh, &a, renderers::io::VtkEncoding::Binary).unwrap();
    std::fs::copy(&a, &b).unwrap();
    let read = |p: &std::path::Path| {
        let src = MeshSource::parse(p.to_str().unwrap(), None, None).unwrap();
        load(&src, None, DEFAULT_SEED).unwrap()
    };
    let (ma, mb) = (read(&a), read(&b));
    let key = harness::reference_cmd::mesh_key;
    assert_eq!(key(&ma), key(&mb), "a copy at another path");
    assert_ne!(
        harness::reference_cmd::source_key(
            &MeshSource::parse(a.to_str().unwrap(), None, None).unwrap(),
            DEFAULT_SEED
        ),
        harness::reference_cmd::source_key(
            &MeshSource::parse(b.to_str().unwrap(), None, None).unwrap(),
            DEFAULT_SEED
        ),
        "the source keys (the sweep's case keys) differ; the content key does not"
    );
    // One scalar changed in the file (the last value of an ASCII copy): another key.
    let text = String::from_utf8(renderers::io::to_vtk_bytes(
        &mesh,
        renderers::io::VtkEncoding::Ascii,
    ))
    .unwrap();
    let trimmed = text.trim_end();
    let cut = trimmed.rfind(char::is_whitespace).unwrap() + 1;
    let last: f64 = trimmed[cut..].parse().unwrap();
    std::fs::write(&b, format!("{}{}\n", &trimmed[..cut], last + 0.125)).unwrap();
    assert_ne!(key(&ma), key(&read(&b)), "one scalar value changed");
    std::fs::remove_dir_all(&dir).unwrap();
}
