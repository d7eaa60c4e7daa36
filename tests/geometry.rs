//! Issue 9, geometry stress: single cells of every awkward shape — slivers, needles, nearly
//! coincident vertices, faces parallel to the view, vertices on pixel centres (rays grazing
//! edges and vertices), cells around and behind a perspective eye — rendered by PT and by
//! the ray caster. No NaN or infinity in either, no ray walk left unfinished, and per pixel
//! the two agree (a lost or double-counted segment would differ by the whole segment).

use fits::{Method, TableSpec};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use renderers::Mesh;
use renderers::camera::{Camera, Projection};
use renderers::mesh::{RawMesh, Records, ScalarField};
use renderers::pt::{Interp, PtOptions, Shading, mpvo_order, render};

/// Largest per-pixel difference (any channel) allowed between PT (`analytic`,
/// perspective-correct) and the ray caster (`analytic`, f64) on one cell. Both integrate the
/// same segment exactly; PT's attributes are f32 and plane-interpolated from f64 vertex
/// values, which near-degenerate cells (a 1e-7-thin sliver spans 1e7 in its attribute
/// gradients) make less exact. Measured: 2.3e-5 (worst over 54 cells × 4 cameras, a face
/// along the view); the bound is about 10× that, far below one lost segment (its whole α).
const CELL_MAX_DIFF: f64 = 2e-4;

/// Pixels per cell allowed to be covered by one renderer and not the other: centres exactly
/// on a projected edge, where PT's top-left rule and the ray caster's tie-break may decide
/// differently; the segment there has zero length, so the pixel's value is 0 either way
/// (checked by [`CELL_MAX_DIFF`]). Measured: at most 1 px per cell; allowed 4.
const EDGE_COVERAGE_PX: usize = 4;

pub(crate) fn one_cell(p: [DVec3; 4], s: [f64; 4]) -> Option<Mesh> {
    Mesh::build(
        RawMesh {
            source: "geometry stress".into(),
            positions: p.iter().map(|v| v.to_array()).collect(),
            tets: vec![[0, 1, 2, 3]],
            fields: vec![ScalarField::new("s", s.to_vec())],
            default_field: Some(0),
            withheld: Vec::new(),
            records: Records::Identity,
            notes: vec![],
        },
        None,
    )
    .ok()
}

/// The shapes: (name, vertices). Each kind several times with random placement.
pub(crate) fn shapes(r: &mut Pcg64) -> Vec<(&'static str, [DVec3; 4])> {
    let v = |r: &mut Pcg64| DVec3::new(r.random(), r.random(), r.random());
    let mut out = Vec::new();
    for _ in 0..12 {
        let (a, b, c, d) = (v(r), v(r), v(r), v(r));
        out.push(("random", [a, b, c, d]));
        // A sliver: the fourth vertex 1e-7 off the plane of the others.
        let n = (b - a).cross(c - a).normalize();
        out.push((
            "sliver",
            [a, b, c, (a + b + c) / 3.0 + 1e-7 * n + 0.3 * (b - a)],
        ));
        // A needle: three vertices within 1e-6 of each other.
        out.push((
            "needle",
            [
                a,
                a + DVec3::new(1e-6, 0.0, 0.0),
                a + DVec3::new(0.0, 1e-6, 0.0),
                d,
            ],
        ));
        // Two vertices 1e-9 apart.
        out.push(("near-coincident", [a, a + DVec3::splat(1e-9), c, d]));
        // A face parallel to the view axis (z): three vertices at one z.
        out.push((
            "face along the view",
            [
                DVec3::new(a.x, a.y, 0.5),
                DVec3::new(b.x, b.y, 0.5),
                DVec3::new(c.x, c.y, 0.9),
                DVec3::new(c.x, c.y, 0.1),
            ],
        ));
    }
    out
}

/// Orthographic camera looking down −z at the unit square, 32×32 pixels of 1/32 each:
/// pixel centres at (i + ½)/32.
pub(crate) fn ortho() -> Camera {
    Camera::look_at(
        DVec3::new(0.5, 0.5, 3.0),
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::Y,
        Projection::Orthographic { height: 1.0 },
        32,
        32,
    )
    .unwrap()
}

fn check(
    name: &str,
    mesh: &Mesh,
    cam: &Camera,
    m: &Method,
    tf: &fits::TransferFunction,
    worst: &mut (f64, String, usize),
) {
    let rc = renderers::raycast::render(mesh, cam, m);
    let order = mpvo_order(mesh, cam);
    let (img, st) = render(
        mesh,
        tf,
        cam,
        &order,
        &Shading::Segment(m),
        &PtOptions {
            interp: Interp::Perspective,
            ..PtOptions::default()
        },
    );
    assert_eq!(rc.stats.stuck, 0, "{name}: a ray walk did not finish");
    assert_eq!(
        rc.stats.non_finite, 0,
        "{name}: non-finite segment in the ray caster"
    );
    let mut max = 0.0f64;
    let mut cov_diff = 0;
    let (ca, cb) = (img.coverage.as_ref().unwrap(), rc.image.coverage.as_ref());
    for (k, (a, b)) in img.data.iter().zip(&rc.image.data).enumerate() {
        assert!(
            a.iter().chain(b).all(|x| x.is_finite()),
            "{name}: non-finite pixel {k}: PT {a:?}, ray caster {b:?} ({st:?})"
        );
        for c in 0..4 {
            max = max.max((a[c] - b[c]).abs() as f64);
        }
        if let Some(cb) = cb {
            cov_diff += ((ca[k] > 0.0) != (cb[k] > 0.0)) as usize;
        }
    }
    assert!(
        max <= CELL_MAX_DIFF,
        "{name}: PT and the ray caster differ by {max:e} (a lost or double-counted segment?)"
    );
    assert!(
        cov_diff <= EDGE_COVERAGE_PX,
        "{name}: coverage differs at {cov_diff} px"
    );
    if max > worst.0 {
        *worst = (max, name.to_string(), worst.2);
    }
    worst.2 = worst.2.max(cov_diff);
}

#[test]
fn awkward_cells_render_as_the_reference_without_nan() {
    let tf = fits::tf::builtin("smooth").unwrap();
    // Scaled so that a unit-size cell is far from transparent (α ≈ 0.5–0.9).
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let mut r = Pcg64::seed_from_u64(9);
    let mut worst = (0.0, String::new(), 0);
    let mut refused = 0;
    let mut rendered = 0;
    for (kind, p) in shapes(&mut r) {
        let s = [r.random(), r.random(), r.random(), r.random()];
        // Refused or excluded by validation (zero volume): nothing to draw either way.
        let Some(mesh) = one_cell(p, s).filter(|m| !m.tets().is_empty()) else {
            refused += 1;
            continue;
        };
        rendered += 1;
        check(kind, &mesh, &ortho(), &m, &tf, &mut worst);
        // Perspective: from outside, with the eye inside the cell (near-plane path), and
        // looking away (the cell behind the eye).
        let c = (p[0] + p[1] + p[2] + p[3]) / 4.0;
        for (what, eye, look, up) in [
            ("perspective", c + DVec3::new(0.3, -2.0, 1.5), c, DVec3::Z),
            ("eye inside", c, c + DVec3::new(0.2, 1.0, 0.1), DVec3::Z),
            (
                "cell behind the eye",
                c + DVec3::new(0.0, 0.0, 2.0),
                c + DVec3::new(0.0, 0.0, 4.0),
                DVec3::Y,
            ),
        ] {
            let persp = Projection::Perspective { fov_deg: 60.0 };
            let cam = Camera::look_at(eye, look, up, persp, 32, 32).unwrap();
            check(&format!("{kind}, {what}"), &mesh, &cam, &m, &tf, &mut worst);
        }
    }
    // Vertices exactly on pixel centres and on pixel edges: rays graze vertices and edges.
    let px = |i: f64| i / 32.0;
    for (name, p) in [
        (
            "vertices on pixel centres",
            [
                DVec3::new(px(4.5), px(4.5), 0.2),
                DVec3::new(px(27.5), px(6.5), 0.4),
                DVec3::new(px(12.5), px(28.5), 0.6),
                DVec3::new(px(16.5), px(14.5), 0.9),
            ],
        ),
        (
            "edges through pixel centres",
            [
                DVec3::new(px(2.5), px(2.5), 0.2),
                DVec3::new(px(29.5), px(29.5), 0.5),
                DVec3::new(px(2.5), px(29.5), 0.3),
                DVec3::new(px(29.5), px(2.5), 0.8),
            ],
        ),
    ] {
        let mesh = one_cell(p, [0.1, 0.9, 0.4, 0.7]).unwrap();
        rendered += 1;
        check(name, &mesh, &ortho(), &m, &tf, &mut worst);
    }
    eprintln!(
        "geometry stress: {rendered} cells ({refused} refused as zero-volume), worst PT vs ray \
         caster {:.3e} ({}), at most {} px of differing coverage",
        worst.0, worst.1, worst.2
    );
    assert!(rendered >= 40, "most shapes pass validation: {rendered}");
}
