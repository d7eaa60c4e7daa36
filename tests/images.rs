//! Cameras and images: the golden camera convention, projection round trips, EXR/PNG I/O,
//! and the image error metrics.

use glam::DVec3;
use renderers::camera::{Camera, Projection};
use renderers::image::{Image, compare, diff_image};

/// The golden README's up vector, literally (not 1/√2: the camera must match it exactly).
#[allow(clippy::approx_constant)]
const GOLDEN_UP: DVec3 = DVec3::new(0.7071, 0.7071, 0.0);

fn golden_camera() -> Camera {
    Camera::look_at(
        DVec3::new(0.12, -0.12, 0.08),
        DVec3::new(0.0, 0.0, 0.05),
        GOLDEN_UP,
        Projection::Orthographic { height: 0.04 },
        192,
        72,
    )
    .unwrap()
}

/// Pixel geometry is computed in f64 from a handful of operations: agreement to 1e-15 world
/// units (a few ulps of the 0.1-unit coordinates) is expected.
const GEOMETRY_TOL: f64 = 1e-15;

#[test]
fn pixel_rays_follow_the_golden_convention() {
    let cam = golden_camera();
    let d = (DVec3::new(0.0, 0.0, 0.05) - DVec3::new(0.12, -0.12, 0.08)).normalize();
    let right = d.cross(GOLDEN_UP).normalize();
    let up = right.cross(d);
    for (i, j) in [(0u32, 0u32), (191, 71), (95, 36), (13, 60)] {
        let r = cam.pixel_ray(i, j);
        let u = ((i as f64 + 0.5) / 192.0 - 0.5) * (0.04 * 192.0 / 72.0);
        let v = (0.5 - (j as f64 + 0.5) / 72.0) * 0.04;
        let want = DVec3::new(0.12, -0.12, 0.08) + u * right + v * up;
        assert!((r.origin - want).length() < GEOMETRY_TOL, "{i},{j}");
        assert!((r.dir - d).length() < GEOMETRY_TOL);
        // Projecting a point on the ray gives back the pixel centre.
        let (x, y, depth) = cam.project(r.origin + 0.3 * r.dir).unwrap();
        assert!(
            (x - (i as f64 + 0.5)).abs() < 1e-9 && (y - (j as f64 + 0.5)).abs() < 1e-9,
            "{x},{y}"
        );
        assert!((depth - 0.3).abs() < 1e-12);
    }
}

#[test]
fn perspective_projection_round_trips() {
    let cam = Camera::orbit(
        DVec3::ZERO,
        30.0,
        20.0,
        5.0,
        Projection::Perspective { fov_deg: 40.0 },
        320,
        200,
    )
    .unwrap();
    for (i, j) in [(0u32, 0u32), (319, 199), (160, 100)] {
        let r = cam.pixel_ray(i, j);
        let (x, y, _) = cam.project(r.origin + 4.0 * r.dir).unwrap();
        assert!((x - (i as f64 + 0.5)).abs() < 1e-9 && (y - (j as f64 + 0.5)).abs() < 1e-9);
    }
    assert!(
        cam.project(cam.eye - cam.forward).is_none(),
        "behind the eye"
    );
}

#[test]
fn bad_cameras_are_refused_with_the_fix() {
    let o = Projection::Orthographic { height: 1.0 };
    let e = Camera::look_at(DVec3::ONE, DVec3::ONE, DVec3::Z, o, 10, 10)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--eye") && e.contains("--look"), "{e}");
    let e = Camera::look_at(DVec3::ZERO, DVec3::Z, DVec3::Z, o, 10, 10)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--up"), "{e}");
    let e = Camera::look_at(DVec3::ZERO, DVec3::X, DVec3::Z, o, 0, 10)
        .unwrap_err()
        .to_string();
    assert!(e.contains("image size"), "{e}");
    let e = Camera::look_at(
        DVec3::ZERO,
        DVec3::X,
        DVec3::Z,
        Projection::Perspective { fov_deg: 200.0 },
        10,
        10,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--fov"), "{e}");
}

#[test]
fn golden_exr_reads_and_round_trips() {
    let Some(p) = ptbench_tests::shared_path("golden/cylinder_reference.exr") else {
        return;
    };
    let img = Image::read_exr(&p).unwrap();
    assert_eq!((img.width, img.height), (192, 72));
    let cov = img.coverage.as_ref().expect("coverage channel");
    let covered = cov.iter().filter(|&&c| c > 0.0).count();
    assert!(covered > 1000 && covered < 192 * 72, "covered {covered}");
    assert!(
        img.data
            .iter()
            .all(|p| p.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)))
    );
    let dir = ptbench_tests::TempDir::new("img", "exr");
    let q = dir.join("copy.exr");
    img.write_exr(&q, "round trip").unwrap();
    let back = Image::read_exr(&q).unwrap();
    assert_eq!(back, img, "EXR round trip is bit-exact");
    let m = compare(&back, &img, ("copy", "golden"), None).unwrap();
    assert_eq!((m.rmse, m.max_abs, m.covered_pixels), (0.0, 0.0, covered));
    assert!(m.psnr.is_infinite());
    img.write_png(&dir.join("golden.png"), [1.0, 1.0, 1.0])
        .unwrap();
    assert!(
        std::fs::read(dir.join("golden.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
}

#[test]
fn metrics_are_what_they_say() {
    let mut a = Image::new(4, 1);
    let mut b = Image::new(4, 1);
    a.data[0] = [0.5, 0.5, 0.5, 0.5];
    b.data[0] = [0.5, 0.5, 0.5, 0.5];
    a.data[1] = [0.1, 0.0, 0.0, 0.5];
    b.data[1] = [0.0, 0.0, 0.0, 0.5];
    // Pixels 2, 3 are empty in both: not covered, not counted.
    let m = compare(&a, &b, ("a", "b"), None).unwrap();
    assert_eq!(m.covered_pixels, 2);
    let diff = 0.1f32 as f64;
    assert!((m.max_abs - diff).abs() < 1e-12);
    assert!((m.mean_abs - diff / 8.0).abs() < 1e-12);
    assert!((m.rmse - (diff * diff / 8.0).sqrt()).abs() < 1e-12);
    assert!((m.psnr - (-10.0 * (diff * diff / 8.0).log10())).abs() < 1e-9);
    let d = diff_image(&a, &b);
    assert_eq!(&d[0..3], &[0, 0, 0]);
    assert_ne!(&d[3..6], &[0, 0, 0]);
    let e = compare(&a, &Image::new(3, 1), ("a.exr", "b.exr"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("a.exr") && e.contains("--size"), "{e}");
}
