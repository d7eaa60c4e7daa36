//! The mesh layer: every real data set under `shared/data` loads with the counts and ranges
//! of its README/SOURCE.md; the parity five-split and the hexahedron six-split are
//! conforming; every built mesh is positively oriented with symmetric adjacency; the
//! presets have the paper's counts; every kind of bad input gives its error message.

use renderers::generate::{PRESETS, PresetSpec, fields::truncated_icosahedron};
use renderers::io::{self, VtkEncoding, to_vtk_bytes};
use renderers::mesh::{BOUNDARY, Mesh, MeshError, ZERO_VOLUME_REL, signed_volume6};
use std::collections::HashMap;
use std::path::PathBuf;

/// The ranges in `shared/data/README.md` and the SOURCE.md files are printed with 5–6
/// significant digits; a relative tolerance of 1e-4 of the range's span (or of the value)
/// covers that rounding and nothing more.
const STATED_RANGE_REL: f64 = 1e-4;

/// Presets must match the paper's tetrahedron counts within 1 % (issue 3).
const PRESET_COUNT_REL: f64 = 0.01;

fn data(rel: &str) -> Option<PathBuf> {
    ptbench_tests::shared_path(&format!("data/{rel}"))
}

fn close(got: f64, want: f64, scale: f64) -> bool {
    (got - want).abs() <= STATED_RANGE_REL * scale.abs().max(want.abs()).max(1e-300)
}

fn assert_range(mesh: &Mesh, name: &str, want: (f64, f64)) {
    let mut m = mesh.clone();
    m.set_scalar(name).expect("scalar exists");
    let (lo, hi) = m.scalar_range();
    let span = want.1 - want.0;
    assert!(
        close(lo, want.0, span) && close(hi, want.1, span),
        "{}: scalar {name} range [{lo}, {hi}], stated [{}, {}]",
        mesh.source(),
        want.0,
        want.1
    );
}

/// The invariants of every built mesh: positive volume above the zero threshold, outward
/// face order, symmetric adjacency across identical faces, boundary list = BOUNDARY entries.
fn check_invariants(mesh: &Mesh) {
    let p = mesh.positions();
    let tets = mesh.tets();
    let nb = mesh.neighbors();
    let mut boundary = 0;
    for (t, &tet) in tets.iter().enumerate() {
        let v6 = signed_volume6(p, tet);
        assert!(v6 > 0.0, "{}: tet {t} has volume6 {v6}", mesh.source());
        for f in 0..4 {
            // Outward: the face normal points away from the opposite vertex.
            let [a, b, c] = mesh.face(t, f).map(|v| p[v as usize]);
            let d = p[tet[f] as usize];
            let n = cross(sub(b, a), sub(c, a));
            assert!(dot(n, sub(d, a)) < 0.0, "tet {t} face {f} not outward");
            let o = nb[t][f];
            if o == BOUNDARY {
                boundary += 1;
                continue;
            }
            let o = o as usize;
            let back = (0..4).filter(|&g| nb[o][g] == t as u32).collect::<Vec<_>>();
            assert_eq!(mesh.across(t, f), Some((o as u32, back[0] as u8)));
            assert_eq!(
                back.len(),
                1,
                "tet {t} face {f}: neighbour {o} does not point back once"
            );
            // No fold: the neighbour's opposite vertex lies on the outer side of the face
            // (the library's own test, written again here from the geometry).
            let d_o = p[tets[o][back[0]] as usize];
            assert!(
                dot(n, sub(d_o, a)) > 0.0,
                "{}: tet {t} and {o} lie on the same side of their shared face",
                mesh.source()
            );
            let mut k1 = mesh.face(t, f);
            let mut k2 = mesh.face(o, back[0]);
            k1.sort_unstable();
            k2.sort_unstable();
            assert_eq!(
                k1, k2,
                "tet {t} and {o} are neighbours across different faces"
            );
        }
    }
    assert_eq!(boundary, mesh.boundary_faces().len());
    for bf in mesh.boundary_faces() {
        assert_eq!(nb[bf.tet as usize][bf.face as usize], BOUNDARY);
    }
    for (t, &l) in mesh.thickness().iter().enumerate() {
        let tet = tets[t];
        let mut longest: f64 = 0.0;
        for i in 0..4 {
            for j in i + 1..4 {
                longest = longest.max(norm(sub(p[tet[i] as usize], p[tet[j] as usize])));
            }
        }
        assert_eq!(l, longest);
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Face multiplicities of a tetrahedron list, computed independently of the library:
/// (faces seen once, faces seen more than twice).
fn face_census(tets: &[[u32; 4]]) -> (usize, usize) {
    let mut m: HashMap<[u32; 3], u32> = HashMap::new();
    for t in tets {
        for skip in 0..4 {
            let mut k = [0u32; 3];
            let mut n = 0;
            for (i, &v) in t.iter().enumerate() {
                if i != skip {
                    k[n] = v;
                    n += 1;
                }
            }
            k.sort_unstable();
            *m.entry(k).or_default() += 1;
        }
    }
    (
        m.values().filter(|&&c| c == 1).count(),
        m.values().filter(|&&c| c > 2).count(),
    )
}

fn total_volume(mesh: &Mesh) -> f64 {
    (0..mesh.tets().len()).map(|t| mesh.volume6(t)).sum::<f64>() / 6.0
}

// ---------------------------------------------------------------- real data

#[test]
fn tetra_mesh_small_loads() {
    let Some(p) = data("tetra_mesh_small/tetraMesh.vtk") else {
        return;
    };
    let m = io::load_path(&p, None, None).unwrap();
    assert_eq!((m.positions().len(), m.tets().len()), (55, 160));
    assert_eq!(
        m.report().reoriented.count,
        80,
        "SOURCE.md: 80 of 160 negative"
    );
    assert_eq!(m.boundary_faces().len(), 80);
    assert_eq!(m.scalar_name(), "scalars");
    assert_eq!(m.scalar_range(), (0.0, 4.0));
    check_invariants(&m);
}

#[test]
fn cylinder_tets_loads() {
    let Some(p) = data("cylinder_tets/CylinderLinear.vtk") else {
        return;
    };
    let m = io::load_path(&p, None, None).unwrap();
    assert_eq!((m.positions().len(), m.tets().len()), (465, 1522));
    assert_eq!(m.boundary_faces().len(), 726);
    assert_eq!(m.report().reoriented.count, 0, "SOURCE.md: all positive");
    assert_eq!(m.scalar_name(), "vel_norm", "the natural scalar");
    assert_range(&m, "vel_norm", (0.0, 1.004399));
    assert_range(&m, "velocity-z", (-1.0044, 0.0778));
    check_invariants(&m);
}

#[test]
fn post_tets_loads() {
    let Some(p) = data("post_tets/post.vtk") else {
        return;
    };
    let m = io::load_path(&p, None, None).unwrap();
    assert_eq!((m.positions().len(), m.tets().len()), (2288, 8750));
    assert_eq!(m.boundary_faces().len(), 1980);
    assert_eq!(m.report().reoriented.count, 0);
    assert_eq!(m.report().zero_volume.count, 0);
    assert_eq!(m.report().note(), None);
    assert_range(&m, "Pressure", (0.355368, 1.641240));
    assert!(
        close(total_volume(&m), 27.795, 27.795),
        "volume {}",
        total_volume(&m)
    );
    check_invariants(&m);
}

#[test]
fn disk_out_ref_exodus_loads_conforming() {
    let Some(p) = data("disk_out_ref/disk_out_ref.ex2") else {
        return;
    };
    let m = io::load_path(&p, None, None).unwrap();
    assert_eq!((m.positions().len(), m.tets().len()), (8499, 44_832));
    // 1,988 boundary quads → 3,976 triangles: the split is conforming (a fixed local
    // diagonal leaves 10,584 unmatched triangles, SOURCE.md).
    assert_eq!(m.boundary_faces().len(), 3976);
    assert_eq!(m.scalar_name(), "Temp");
    assert_range(&m, "Temp", (293.15, 913.15));
    assert_range(&m, "Pres", (0.0067855, 0.0288185));
    assert_range(&m, "H2", (0.807613, 0.917688));
    check_invariants(&m);
}

#[test]
fn bluntfin_loads_with_77_zero_volume_tets() {
    let (Some(x), Some(q)) = (
        data("bluntfin/bluntfinxyz.bin"),
        data("bluntfin/bluntfinq.bin"),
    ) else {
        return;
    };
    let raw = io::read_path(&x, Some(&q)).unwrap();
    assert_eq!(raw.positions.len(), 40 * 32 * 32);
    assert_eq!(raw.tets.len(), 187_395, "39·31·31·5, the paper's count");
    // Conformity of the parity split, counted independently: 13,516 boundary triangles =
    // 2 × boundary quads, no face in more than two tetrahedra.
    let quads = 2 * (39 * 31 + 39 * 31 + 31 * 31);
    assert_eq!(face_census(&raw.tets), (2 * quads, 0));
    let m = Mesh::build(raw, None).unwrap();
    eprintln!("blunt fin: {}", m.report());
    assert_eq!(m.report().input_tets, 187_395);
    assert_eq!(
        m.report().zero_volume.count,
        77,
        "SOURCE.md: 77 with the parity split"
    );
    assert_eq!(m.tets().len(), 187_395 - 77);
    assert_eq!(
        m.report().coincident_vertices,
        39,
        "40,921 distinct of 40,960"
    );
    assert_eq!(m.scalar_name(), "density");
    assert_range(&m, "density", (0.1926, 4.9775));
    assert_range(&m, "velocity-magnitude", (0.0, 3.1229));
    assert_range(&m, "pressure", (0.25955, 10.0127));
    assert_range(&m, "momentum-x", (-2.1835, 5.7903));
    let b = m.bounds();
    assert!(close(b.min[0], -7.8157, 22.0) && close(b.max[0], 14.3622, 22.0));
    check_invariants(&m);
}

#[test]
fn combustor_loads() {
    let (Some(x), Some(q)) = (data("combustor/combxyz.bin"), data("combustor/combq.bin")) else {
        return;
    };
    let raw = io::read_path(&x, Some(&q)).unwrap();
    assert_eq!(face_census(&raw.tets), (15_616, 0));
    let m = Mesh::build(raw, None).unwrap();
    // The grid is inverted at one hexahedron corner on each side of the symmetry plane
    // (y = ±4.72): that corner tetrahedron is the one re-oriented cell, and it is folded over
    // both its neighbours (measured: |6V| 6.5e-4 against 2.6e-2 and 3.1e-2 for them).
    let r = m.report();
    assert_eq!(r.reoriented.count, 2, "{r}");
    assert_eq!(
        (r.folded_faces.count, r.folded_excluded.count),
        (4, 2),
        "{r}"
    );
    assert_eq!(
        r.folded_excluded.examples,
        [
            "hexahedron (i,j,k) = (39,0,0), tetrahedron 1 of 5",
            "hexahedron (i,j,k) = (39,31,0), tetrahedron 2 of 5"
        ]
    );
    assert_eq!(r.folded_excluded.examples, r.reoriented.examples);
    assert!(r.warning().is_some_and(|w| w.contains("combxyz.bin")));
    assert_eq!((m.positions().len(), m.tets().len()), (47_025, 215_038));
    assert_eq!(r.zero_volume.count, 0);
    assert_eq!(m.scalar_name(), "density");
    assert_range(&m, "density", (0.197813, 0.710419));
    assert_range(&m, "velocity-magnitude", (0.0, 1528.9));
    // SOURCE.md: the stagnation energy is all 0 (not stored), so energy and pressure
    // ((γ − 1)(e₀ − ½ρ|v|²) = −0.2·ρ|v|², in [−118486, 0]) are withheld with the reason.
    let names: Vec<&str> = m.fields().iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "density",
            "momentum-x",
            "momentum-y",
            "momentum-z",
            "velocity-magnitude"
        ]
    );
    let withheld: Vec<&str> = m.withheld().iter().map(|w| w.name.as_str()).collect();
    assert_eq!(withheld, ["energy", "pressure"]);
    for name in ["pressure", "Energy"] {
        let e = io::load_path(&x, Some(&q), Some(name))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("is not offered")
                && e.contains("combq.bin")
                && e.contains("energy is 0 at every point")
                && e.contains("available: density"),
            "{e}"
        );
    }
    let mut m = m;
    let e = m.set_scalar("pressure").unwrap_err().to_string();
    assert!(e.contains("is not offered"), "{e}");
    check_invariants(&m);
}

#[test]
fn lox_post_loads_with_iblank() {
    let (Some(x), Some(q)) = (data("lox_post/postxyz.bin"), data("lox_post/postq.bin")) else {
        return;
    };
    // Expected count, independently: hexahedra with all 8 corners unblanked (IBLANK > 0).
    let bytes = std::fs::read(&x).unwrap();
    let (ni, nj, nk) = (38usize, 76usize, 38usize);
    let n = ni * nj * nk;
    let ib = |p: usize| {
        let o = 12 + 12 * n + 4 * p;
        i32::from_be_bytes(bytes[o..o + 4].try_into().unwrap())
    };
    let mut hexes = 0;
    for k in 0..nk - 1 {
        for j in 0..nj - 1 {
            for i in 0..ni - 1 {
                let all = (0..8).all(|c| {
                    ib((i + (c & 1)) + ni * ((j + ((c >> 1) & 1)) + nj * (k + ((c >> 2) & 1)))) > 0
                });
                hexes += all as usize;
            }
        }
    }
    let m = io::load_path(&x, Some(&q), None).unwrap();
    eprintln!(
        "lox_post: {} of 102,675 hexahedra unblanked → {} tets",
        hexes,
        m.tets().len()
    );
    assert_eq!(m.positions().len(), 109_744);
    assert_eq!(m.tets().len(), 5 * hexes);
    assert_eq!(m.report().zero_volume.count, 0);
    assert_eq!(
        m.scalar_name(),
        "velocity-magnitude",
        "density ≡ 1 is not the default"
    );
    assert_range(&m, "velocity-magnitude", (0.0, 1.39144));
    assert_range(&m, "density", (1.0, 1.0));
    check_invariants(&m);
}

// ---------------------------------------------------------------- generated

#[test]
fn preset_counts_match_the_paper() {
    for (name, want) in [
        ("prototype", 12_936),
        ("buckyball", 176_856),
        ("bluntfin-size", 187_395),
        ("bonsai-size", 538_937),
        ("trumpet-size", 1_567_755),
    ] {
        let s = PresetSpec::parse(name).unwrap().unwrap();
        let got = s.tet_count();
        let rel = (got as f64 - want as f64).abs() / want as f64;
        eprintln!(
            "{name}: {got} tets ({:?} cells), {:.3} % off",
            s.cells,
            100.0 * rel
        );
        assert!(rel <= PRESET_COUNT_REL, "{name}: {got} vs {want}");
    }
    assert_eq!(
        PresetSpec::parse("bluntfin-size")
            .unwrap()
            .unwrap()
            .tet_count(),
        187_395
    );
    let s = PresetSpec::parse("marschner-lobb:250000").unwrap().unwrap();
    assert!((s.tet_count() as f64 / 250_000.0 - 1.0).abs() <= PRESET_COUNT_REL);
}

#[test]
fn buckyball_builds_clean_with_its_count() {
    let s = PresetSpec::parse("buckyball").unwrap().unwrap();
    let m = Mesh::build(s.generate(7), None).unwrap();
    assert_eq!(m.tets().len(), s.tet_count());
    assert!(m.report().is_clean(), "{}", m.report());
    check_invariants(&m);
    let (lo, hi) = m.scalar_range();
    assert!(lo >= 0.0 && hi > 0.5, "buckyball field range [{lo}, {hi}]");
}

#[test]
#[ignore = "1.5 M tets: run with --ignored (a few seconds in the test profile)"]
fn trumpet_size_builds() {
    let s = PresetSpec::parse("trumpet-size").unwrap().unwrap();
    let m = Mesh::build(s.generate(1), None).unwrap();
    assert_eq!(m.tets().len(), s.tet_count());
    assert!(m.report().is_clean());
    check_invariants(&m);
}

#[test]
fn every_small_preset_is_valid_and_deterministic() {
    for p in PRESETS.iter().filter(|p| p.tets <= 100_000) {
        let s = PresetSpec::parse(p.name).unwrap().unwrap();
        let a = s.generate(11);
        let b = s.generate(11);
        assert_eq!(a.positions, b.positions, "{}: same seed, same mesh", p.name);
        assert_ne!(
            a.positions,
            s.generate(12).positions,
            "{}: seed matters",
            p.name
        );
        let m = Mesh::build(a, None).unwrap();
        assert_eq!(m.tets().len(), s.tet_count(), "{}", p.name);
        assert!(m.report().is_clean(), "{}: {}", p.name, m.report());
        // A generated mesh fills its cube exactly (minus the removed cells).
        let cube = 8.0;
        let vol = total_volume(&m);
        assert!(vol <= cube * (1.0 + 1e-12), "{}: volume {vol}", p.name);
        check_invariants(&m);
    }
}

#[test]
fn grid_parity_split_is_conforming() {
    let s = PresetSpec::parse("prototype").unwrap().unwrap();
    let raw = s.generate(3);
    let [a, b, c] = s.cells;
    let quads = 2 * (a * b + b * c + a * c);
    assert_eq!(face_census(&raw.tets), (2 * quads, 0));
    let m = Mesh::build(raw, None).unwrap();
    assert!(
        (total_volume(&m) - 8.0).abs() < 1e-12,
        "the box [-1,1]^3 exactly"
    );
}

#[test]
fn nonconvex_presets_have_inner_boundary() {
    // Cavity: some boundary faces lie well inside the cube (around the removed sphere).
    let m = Mesh::build(
        PresetSpec::parse("cavity").unwrap().unwrap().generate(1),
        None,
    )
    .unwrap();
    let inner = m
        .boundary_faces()
        .iter()
        .filter(|bf| {
            let f = m.face(bf.tet as usize, bf.face as usize);
            f.iter().all(|&v| norm(m.positions()[v as usize]) < 0.7)
        })
        .count();
    assert!(inner > 100, "cavity has {inner} inner boundary faces");
    assert!(total_volume(&m) < 8.0 - 0.2);
    // L-shape: the notch faces at x = 0 or y = 0 (within jitter) inside the removed quarter.
    let m = Mesh::build(
        PresetSpec::parse("lshape").unwrap().unwrap().generate(1),
        None,
    )
    .unwrap();
    let notch = m
        .boundary_faces()
        .iter()
        .filter(|bf| {
            let f = m.face(bf.tet as usize, bf.face as usize);
            f.iter().all(|&v| {
                let q = m.positions()[v as usize];
                q[0] > -0.3 && q[1] > -0.3 && q[0].abs() < 0.99 && q[1].abs() < 0.99
            })
        })
        .count();
    assert!(notch > 50, "L-shape has {notch} notch faces");
}

#[test]
fn sliver_preset_has_slivers_above_the_zero_threshold() {
    let m = Mesh::build(
        PresetSpec::parse("slivers").unwrap().unwrap().generate(1),
        None,
    )
    .unwrap();
    assert_eq!(m.report().zero_volume.count, 0);
    let rel = (0..m.tets().len())
        .map(|t| m.volume6(t) / m.thickness()[t].powi(3))
        .fold(f64::INFINITY, f64::min);
    eprintln!("slivers: smallest 6V/L^3 = {rel:.3e}");
    assert!(
        rel < 1e-5 && rel > 1e3 * ZERO_VOLUME_REL,
        "smallest 6V/L^3 {rel}"
    );
    check_invariants(&m);
}

#[test]
fn buckyball_atoms_are_a_truncated_icosahedron() {
    let v = truncated_icosahedron();
    assert_eq!(v.len(), 60);
    let r0 = norm(v[0]);
    for (i, a) in v.iter().enumerate() {
        assert!((norm(*a) - r0).abs() < 1e-12, "same circumradius");
        let edges = v
            .iter()
            .filter(|b| (norm(sub(*a, **b)) - 2.0).abs() < 1e-9)
            .count();
        assert_eq!(edges, 3, "vertex {i} has 3 neighbours at edge length 2");
        assert!(v.iter().filter(|b| norm(sub(*a, **b)) < 1e-9).count() == 1);
    }
}

// ---------------------------------------------------------------- round trip, hex split

#[test]
fn vtk_export_round_trips() {
    let m = Mesh::build(
        PresetSpec::parse("cavity:3000")
            .unwrap()
            .unwrap()
            .generate(5),
        None,
    )
    .unwrap();
    for enc in [VtkEncoding::Binary, VtkEncoding::Ascii] {
        let bytes = to_vtk_bytes(&m, enc);
        let back = Mesh::build(io::vtk::read(&bytes, "export.vtk").unwrap(), None).unwrap();
        assert_eq!(back.positions(), m.positions(), "{enc:?}");
        assert_eq!(back.tets(), m.tets(), "{enc:?}");
        assert_eq!(back.scalar(), m.scalar(), "{enc:?}");
        assert_eq!(back.scalar_name(), m.scalar_name());
    }
}

/// The export of a mesh whose active scalar is not its first field reads back with that
/// scalar (the LOx post's export, velocity-magnitude active, read back as density ≡ 1).
#[test]
fn vtk_export_keeps_the_active_scalar() {
    let text = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n\
                POINTS 4 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 0 1 2 3\n\
                CELL_TYPES 1\n10\nPOINT_DATA 4\nSCALARS flat double 1\nLOOKUP_TABLE default\n\
                1\n1\n1\n1\nSCALARS temp double 1\nLOOKUP_TABLE default\n0\n0.25\n0.5\n1\n";
    let mut m = Mesh::build(io::vtk::read(text.as_bytes(), "two.vtk").unwrap(), None).unwrap();
    assert_eq!(m.scalar_name(), "flat");
    m.set_scalar("temp").unwrap();
    for enc in [VtkEncoding::Binary, VtkEncoding::Ascii] {
        let bytes = to_vtk_bytes(&m, enc);
        let back = Mesh::build(io::vtk::read(&bytes, "export.vtk").unwrap(), None).unwrap();
        assert_eq!(back.scalar_name(), "temp", "{enc:?}");
        assert_eq!(back.scalar(), m.scalar(), "{enc:?}");
        assert_eq!(back.fields().len(), 2, "{enc:?}");
    }
}

/// A 3×3×3-block unstructured VTK mesh with shuffled point ids (so that local numbering says
/// nothing about the global one), each block cell given as one hexahedron (12) or voxel
/// (11), two wedges (13), or six pyramids (14) around an extra centre point.
fn block_vtk(cell_type: u32) -> String {
    let n = 4usize;
    let perm: Vec<usize> = (0..n * n * n)
        .map(|i| (i * 37 + 11) % (n * n * n))
        .collect();
    let mut pts = vec![[0.0; 3]; n * n * n];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                pts[perm[i + n * (j + n * k)]] = [i as f64, j as f64 * 1.5, k as f64 * 0.5];
            }
        }
    }
    let id = |i: usize, j: usize, k: usize| perm[i + n * (j + n * k)];
    let mut cells: Vec<Vec<usize>> = Vec::new();
    for k in 0..3 {
        for j in 0..3 {
            for i in 0..3 {
                // VTK hexahedron order.
                let h = [
                    id(i, j, k),
                    id(i + 1, j, k),
                    id(i + 1, j + 1, k),
                    id(i, j + 1, k),
                    id(i, j, k + 1),
                    id(i + 1, j, k + 1),
                    id(i + 1, j + 1, k + 1),
                    id(i, j + 1, k + 1),
                ];
                match cell_type {
                    12 => cells.push(h.to_vec()),
                    11 => cells.push(vec![h[0], h[1], h[3], h[2], h[4], h[5], h[7], h[6]]),
                    13 => {
                        cells.push(vec![h[0], h[1], h[2], h[4], h[5], h[6]]);
                        cells.push(vec![h[0], h[2], h[3], h[4], h[6], h[7]]);
                    }
                    _ => {
                        let c = pts.len();
                        pts.push([
                            i as f64 + 0.5,
                            (j as f64 + 0.5) * 1.5,
                            (k as f64 + 0.5) * 0.5,
                        ]);
                        for f in renderers::io::vtk::HEX_FACES {
                            let mut cell: Vec<usize> = f.iter().map(|&x| h[x]).collect();
                            cell.push(c);
                            cells.push(cell);
                        }
                    }
                }
            }
        }
    }
    let mut s = format!(
        "# vtk DataFile Version 2.0\nblock\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n",
        pts.len()
    );
    for p in &pts {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    let size: usize = cells.iter().map(|c| c.len() + 1).sum();
    s += &format!("CELLS {} {size}\n", cells.len());
    for c in &cells {
        let ids: Vec<String> = c.iter().map(|x| x.to_string()).collect();
        s += &format!("{} {}\n", c.len(), ids.join(" "));
    }
    s += &format!("CELL_TYPES {}\n", cells.len());
    for _ in &cells {
        s += &format!("{cell_type}\n");
    }
    s += &format!(
        "POINT_DATA {}\nSCALARS s float\nLOOKUP_TABLE default\n",
        pts.len()
    );
    for p in &pts {
        s += &format!("{}\n", p[0] + p[2]);
    }
    s
}

#[test]
fn hexahedra_voxels_wedges_pyramids_split_conformingly() {
    for (ty, per_block) in [(12, 6), (11, 6), (13, 6), (14, 12)] {
        let raw = io::vtk::read(block_vtk(ty).as_bytes(), "block.vtk").unwrap();
        assert_eq!(raw.tets.len(), 27 * per_block, "type {ty}");
        // 6 sides × 9 quads, two triangles each; nothing shared by more than two.
        assert_eq!(face_census(&raw.tets), (2 * 6 * 9, 0), "type {ty}");
        let m = Mesh::build(raw, None).unwrap();
        assert_eq!(m.report().zero_volume.count, 0);
        assert!(
            (total_volume(&m) - 3.0 * 4.5 * 1.5).abs() < 1e-12,
            "type {ty}"
        );
        check_invariants(&m);
    }
}

// ---------------------------------------------------------------- bad input

const TET_HEAD: &str = "# vtk DataFile Version 2.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n";

/// A small ASCII VTK text: 5 points, the given cells (type 10 unless `types` says otherwise).
fn tiny_vtk(points: &str, cells: &[&[i64]], types: &[u32], scalars: &str) -> String {
    let size: usize = cells.iter().map(|c| c.len() + 1).sum();
    let mut s = format!(
        "{TET_HEAD}POINTS 5 double\n{points}\nCELLS {} {size}\n",
        cells.len()
    );
    for c in cells {
        s += &format!(
            "{} {}\n",
            c.len(),
            c.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    s += &format!("CELL_TYPES {}\n", cells.len());
    for t in types {
        s += &format!("{t}\n");
    }
    s += &format!("POINT_DATA 5\nSCALARS rho double 1\nLOOKUP_TABLE default\n{scalars}\n");
    s
}

const PTS: &str = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1";
const SCAL: &str = "0 1 2 3 4";

fn load_text(text: &str) -> Result<Mesh, MeshError> {
    Mesh::build(io::vtk::read(text.as_bytes(), "bad.vtk")?, None)
}

fn err_text(text: &str) -> String {
    let e = load_text(text).expect_err("must be rejected");
    let s = e.to_string();
    eprintln!("{s}");
    assert!(s.starts_with("bad.vtk"), "names the file: {s}");
    s
}

#[test]
fn good_tiny_mesh_loads() {
    let m = load_text(&tiny_vtk(
        PTS,
        &[&[0, 1, 2, 3], &[1, 2, 3, 4]],
        &[10, 10],
        SCAL,
    ))
    .unwrap();
    assert_eq!(m.tets().len(), 2);
    assert_eq!(
        m.neighbors()[0].iter().filter(|&&n| n != BOUNDARY).count(),
        1
    );
}

#[test]
fn bad_garbage_header() {
    let s = err_text("hello world\nmore\n");
    assert!(
        s.contains("line 1") && s.contains("# vtk DataFile Version"),
        "{s}"
    );
    // Garbage keyword after a valid header.
    let s = err_text(&format!("{TET_HEAD}POINTZ 5 double\n"));
    assert!(s.contains("line 5") && s.contains("POINTZ"), "{s}");
    // Text that is not legacy VTK is not read as PLOT3D (whose grid is binary, and which
    // made "grid dimensions" of its first bytes): the message says it is a text file.
    let dir = ptbench_tests::TempDir::new("mesh", "text");
    let f = dir.join("garbage.xyz");
    std::fs::write(&f, b"not a mesh at all, just text").unwrap();
    let s = io::read_path(&f, None).unwrap_err().to_string();
    assert!(
        s.contains("garbage.xyz")
            && s.contains("this is a text file")
            && s.contains("a PLOT3D grid is binary"),
        "{s}"
    );
}

#[test]
fn bad_truncated_ascii_and_binary() {
    let full = tiny_vtk(PTS, &[&[0, 1, 2, 3]], &[10], SCAL);
    let cut = &full[..full.find("1 1 1").unwrap()];
    let s = err_text(cut);
    assert!(
        s.contains("end of file") && s.contains("POINTS") && s.contains("truncated"),
        "{s}"
    );
    let m = Mesh::build(
        PresetSpec::parse("prototype").unwrap().unwrap().generate(1),
        None,
    )
    .unwrap();
    let bytes = to_vtk_bytes(&m, VtkEncoding::Binary);
    let e = io::vtk::read(&bytes[..bytes.len() / 3], "cut.vtk").unwrap_err();
    let s = e.to_string();
    eprintln!("{s}");
    assert!(matches!(e, MeshError::Truncated { .. }), "{s}");
    assert!(
        s.starts_with("cut.vtk") && s.contains("from byte") && s.contains("truncated"),
        "{s}"
    );
}

#[test]
fn bad_out_of_range_index() {
    let s = err_text(&tiny_vtk(
        PTS,
        &[&[0, 1, 2, 3], &[1, 2, 3, 99]],
        &[10, 10],
        SCAL,
    ));
    assert!(
        s.contains("cell 1") && s.contains("point 99") && s.contains("5 points"),
        "{s}"
    );
    let s = err_text(&tiny_vtk(PTS, &[&[0, 1, 2, -1]], &[10], SCAL));
    assert!(s.contains("cell 0") && s.contains("point -1"), "{s}");
}

#[test]
fn bad_nan_coordinate_and_scalar() {
    let pts = "0 0 0\n1 0 0\nnan 1 0\n0 0 1\n1 1 1";
    let s = err_text(&tiny_vtk(pts, &[&[0, 1, 2, 3]], &[10], SCAL));
    assert!(
        s.contains("coordinate of point 2 is NaN") && s.contains("finite"),
        "{s}"
    );
    let s = err_text(&tiny_vtk(PTS, &[&[0, 1, 2, 3]], &[10], "0 inf 2 3 4"));
    assert!(s.contains("scalar 'rho' of point 1 is inf"), "{s}");
    // On an unused point (4) a NaN is only reported.
    let m = load_text(&tiny_vtk(PTS, &[&[0, 1, 2, 3]], &[10], "0 1 2 3 nan")).unwrap();
    assert_eq!(m.report().non_finite_unused, 1);
    assert_eq!(m.report().unused_vertices.count, 1);
}

#[test]
fn bad_non_manifold_face() {
    // Three tets on the face 1-2-3: apexes 0, 4 and a sixth point beyond 4.
    let pts = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1";
    let text = tiny_vtk(
        pts,
        &[&[0, 1, 2, 3], &[1, 2, 3, 4], &[4, 1, 2, 3]],
        &[10, 10, 10],
        SCAL,
    );
    // The third cell repeats the second's point set: that is a duplicate, checked first.
    let s = err_text(&text);
    assert!(
        s.contains("duplicate tetrahedron") && s.contains("cell 1") && s.contains("cell 2"),
        "{s}"
    );
    let text = format!(
        "{TET_HEAD}POINTS 6 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1\n2 2 2\nCELLS 3 15\n4 0 1 2 3\n4 1 2 3 4\n4 1 2 3 5\nCELL_TYPES 3\n10\n10\n10\n"
    );
    let e = load_text(&format!(
        "{text}POINT_DATA 6\nSCALARS rho double\nLOOKUP_TABLE default\n0 1 2 3 4 5\n"
    ))
    .unwrap_err();
    let s = e.to_string();
    eprintln!("{s}");
    assert!(matches!(e, MeshError::NonManifold { n: 3, .. }), "{s}");
    assert!(
        s.contains("[1, 2, 3]")
            && s.contains("cell 0")
            && s.contains("cell 2")
            && s.contains("non-manifold"),
        "{s}"
    );
}

#[test]
fn bad_duplicate_tet() {
    let s = err_text(&tiny_vtk(
        PTS,
        &[&[0, 1, 2, 3], &[3, 2, 1, 0]],
        &[10, 10],
        SCAL,
    ));
    assert!(
        s.contains("duplicate tetrahedron: cell 0 and cell 1") && s.contains("[0, 1, 2, 3]"),
        "{s}"
    );
}

#[test]
fn bad_unsupported_cell_type() {
    let s = err_text(&tiny_vtk(
        PTS,
        &[&[0, 1, 2, 3], &[0, 1, 2, 3, 4, 0, 1, 2, 3, 4]],
        &[10, 24],
        SCAL,
    ));
    assert!(
        s.contains("cell 1 has VTK cell type 24 (quadratic or higher-order cell)")
            && s.contains("Tetrahedralize"),
        "{s}"
    );
    // 2-D cells are skipped with a note, not refused.
    let m = load_text(&tiny_vtk(PTS, &[&[0, 1, 2, 3], &[0, 1, 2]], &[10, 5], SCAL)).unwrap();
    assert_eq!(m.tets().len(), 1);
    assert!(
        m.report()
            .notes
            .iter()
            .any(|n| n.contains("1 0-D/1-D/2-D cells"))
    );
}

#[test]
fn zero_volume_tets_are_reported_and_excluded() {
    // Cell 1 is flat (point 4 moved into the plane of 1-2-3), cell 2 repeats a point.
    let pts = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n0.25 0.25 0.5";
    let m = load_text(&tiny_vtk(
        pts,
        &[&[0, 1, 2, 3], &[1, 2, 3, 4], &[0, 1, 1, 2]],
        &[10, 10, 10],
        SCAL,
    ))
    .unwrap();
    assert_eq!(m.tets().len(), 1);
    assert_eq!(m.report().zero_volume.count, 2);
    let text = m.report().to_string();
    eprintln!("{text}");
    assert!(
        text.contains("zero-volume, excluded from rendering: 2"),
        "{text}"
    );
    assert!(
        text.contains("cell 1 [1, 2, 3, 4]: coincident or coplanar points"),
        "{text}"
    );
    assert!(
        text.contains("cell 2 [0, 1, 1, 2]: repeated point index"),
        "{text}"
    );
    // Face 1-2-3 (shared with the flat cell 1) and face 0-1-2 (with cell 2).
    assert_eq!(m.report().faces_opened_by_exclusion, 2);
    // What every command that loads it prints: the drawn count is short of the file's.
    let note = m.report().note().expect("a note for zero-volume cells");
    assert!(note.contains("2 of 3 cells have zero volume"), "{note}");
    // Nothing left: an error.
    let s = err_text(&tiny_vtk(pts, &[&[1, 2, 3, 4]], &[10], SCAL));
    assert!(
        s.contains("no tetrahedra to render") && s.contains("zero volume"),
        "{s}"
    );
}

// ---------------------------------------------------------------- found by fuzzing

/// `fuzz/` target `vtk` (crash-691c24ba…, a mutated binary export of `prototype:40`): a
/// multi-component array with 0 components divided the point count by zero. A component
/// count is now 1 to 2^16, refused by name otherwise.
#[test]
fn fuzz_found_vtk_zero_components() {
    let head = "POINT_DATA 5\nSCALARS rho double 1\nLOOKUP_TABLE default\n0 1 2 3 4\n";
    let good = tiny_vtk(PTS, &[&[0, 1, 2, 3]], &[10], SCAL);
    for (bad, what) in [
        ("SCALARS rho double 0\nLOOKUP_TABLE default\n", "SCALARS"),
        ("FIELD f 1\nv 0 5 double\n", "FIELD"),
        ("FIELD f 1\nv 70000 5 double\n", "FIELD, too many"),
    ] {
        let text = good.replace(head, &format!("POINT_DATA 5\n{bad}"));
        assert_ne!(text, good);
        let s = err_text(&text);
        assert!(
            s.contains("a number of components from 1 to 65536"),
            "{what}: {s}"
        );
    }
    // The fuzzer's own input, kept as found.
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/fuzz/vtk-crash-691c24ba.vtk"
    );
    let bytes = std::fs::read(path).unwrap();
    let e = io::vtk::read(&bytes, "crash.vtk").unwrap_err().to_string();
    assert!(
        e.starts_with("crash.vtk") && e.contains("components"),
        "{e}"
    );
}

/// `fuzz/` target `exodus` (crash-0a7793f9…, a mutated tiny Exodus file from
/// `fuzz/seeds.sh`): a variable whose data offset lies past the end of the file, read with
/// zero length, sliced out of range. Now a truncation error naming the file.
#[test]
fn fuzz_found_exodus_offset_past_the_end() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/fuzz/exodus-crash-0a7793f9.ex2"
    );
    let bytes = std::fs::read(path).unwrap();
    let e = io::exodus::read(&bytes, "crash.ex2").unwrap_err();
    let s = e.to_string();
    eprintln!("{s}");
    assert!(matches!(e, MeshError::Truncated { .. }), "{s}");
    assert!(s.starts_with("crash.ex2: truncated"), "{s}");
}

/// `fuzz/` target `exodus` (crash-8aa6fe0c…): a node id of −1.6e29 in `connect1`
/// saturated to `i64::MIN` and the 1-based → 0-based subtraction overflowed. Now an index
/// error naming the element.
#[test]
fn fuzz_found_exodus_huge_negative_node_id() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/fuzz/exodus-crash-8aa6fe0c.ex2"
    );
    let bytes = std::fs::read(path).unwrap();
    let e = io::exodus::read(&bytes, "crash.ex2").unwrap_err();
    let s = e.to_string();
    eprintln!("{s}");
    assert!(matches!(e, MeshError::IndexOutOfRange { .. }), "{s}");
    assert!(s.starts_with("crash.ex2: element"), "{s}");
}

/// Every input under `tests/data/fuzz/` (what the `fuzz/` targets found, named by target)
/// gives `Ok` or an error through its reader, never a panic.
#[test]
fn fuzz_found_inputs_never_panic() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/fuzz");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let bytes = std::fs::read(&p).unwrap();
        let target = name.split('-').next().unwrap();
        match target {
            "vtk" => {
                if let Ok(raw) = io::vtk::read(&bytes, &name) {
                    let _ = Mesh::build(raw, None);
                }
            }
            "exodus" => {
                if let Ok(raw) = io::exodus::read(&bytes, &name) {
                    let _ = Mesh::build(raw, None);
                }
            }
            "plot3d" => {
                let k = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
                let (xyz, q) = bytes[4..].split_at(k.min(bytes.len() - 4));
                let q = (!q.is_empty()).then_some((q, "q"));
                if let Ok(raw) = io::plot3d::read(xyz, &name, q) {
                    let _ = Mesh::build(raw, None);
                }
            }
            "sweep_toml" => {
                // A 10,907-case grid whose rule names framebuffer "f47": took 11 s to expand
                // in the fuzz build (a timeout), and the typo silently dropped cases. Now
                // refused before the product is built.
                let e = harness::sweep_spec::SweepFile::read(&p)
                    .and_then(|f| f.expand())
                    .unwrap_err();
                assert!(
                    format!("{e:#}").contains("can match no case"),
                    "{name}: {e:#}"
                );
            }
            _ => continue,
        }
        n += 1;
    }
    assert!(n > 0, "no fuzz inputs in {dir}");
}

/// Issue 9, defect 7: two tetrahedra on the same side of their shared face (point 4 lies
/// inside cell 0, so cell 1 = 1-2-3-4 lies inside it too) used to pass validation, and the
/// ray caster then needed recovered steps. Now the fold is reported with both records and
/// the face, the flatter cell is excluded, a warning says so, and the renderers agree.
#[test]
fn overlapping_cells_are_reported_and_one_excluded() {
    let pts = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n0.2 0.2 0.2";
    let text = tiny_vtk(pts, &[&[0, 1, 2, 3], &[1, 2, 3, 4]], &[10, 10], SCAL);
    let m = load_text(&text).unwrap();
    let r = m.report();
    eprintln!("{r}");
    assert_eq!(r.folded_faces.count, 1, "{r}");
    assert_eq!(
        r.folded_faces.examples,
        ["cell 0 and cell 1 across face [1, 2, 3]"]
    );
    // |6V|/L³: cell 0 1/√8 = 0.354, cell 1 0.4/√8 = 0.141: cell 1 is the flatter.
    assert_eq!(r.folded_excluded.examples, ["cell 1"]);
    assert_eq!(m.tets().len(), 1);
    assert_eq!(m.describe_tet(0), "cell 0");
    assert_eq!(r.faces_opened_by_exclusion, 1);
    assert!(!r.is_clean());
    let text = r.to_string();
    assert!(
        text.contains("folded faces (both cells on one side: overlapping cells): 1")
            && text.contains("folded cells, excluded from rendering: 1 (e.g. cell 1)"),
        "{text}"
    );
    let w = r.warning().expect("a fold is a warning");
    assert!(
        w.starts_with("warning: bad.vtk:")
            && w.contains("cell 0 and cell 1")
            && w.contains("repair"),
        "{w}"
    );
    check_invariants(&m);
    // The same two cells in the opposite order: the same cell (now cell 0) is excluded.
    let m = load_text(&tiny_vtk(
        pts,
        &[&[1, 2, 3, 4], &[0, 1, 2, 3]],
        &[10, 10],
        SCAL,
    ))
    .unwrap();
    assert_eq!(m.report().folded_excluded.examples, ["cell 0"]);
    // Point 4 mirrored to the far side of face 1-2-3: a valid mesh, no fold.
    let m = load_text(&tiny_vtk(
        PTS,
        &[&[0, 1, 2, 3], &[1, 2, 3, 4]],
        &[10, 10],
        SCAL,
    ))
    .unwrap();
    assert_eq!(m.report().folded_faces.count, 0);
    assert!(m.report().warning().is_none());
}

/// A folded cell inside a grid (one point of a 2×2×2-cell prototype pushed through its
/// neighbours): every fold found, each fold resolved, and the ray caster walks the rest
/// without a recovered step. (With the folded cells kept, measured: 250,650 recovered steps
/// and 5 stuck rays at 48×48.)
#[test]
fn a_folded_grid_point_is_resolved_for_the_ray_caster() {
    use glam::DVec3;
    let s = PresetSpec::parse("prototype:40").unwrap().unwrap();
    let mut raw = s.generate(1);
    let clean = Mesh::build(raw.clone(), None).unwrap();
    assert_eq!(clean.report().folded_faces.count, 0);
    // The point nearest the centre, moved far along +x: the cells around it fold over their
    // neighbours on that side.
    let c = (0..raw.positions.len())
        .min_by(|&a, &b| norm(raw.positions[a]).total_cmp(&norm(raw.positions[b])))
        .unwrap();
    let h = clean
        .thickness()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    raw.positions[c][0] += 1.5 * h;
    let m = Mesh::build(raw, None).unwrap();
    let r = m.report();
    eprintln!("{r}");
    assert!(
        r.folded_faces.count > 0 && r.folded_excluded.count > 0,
        "{r}"
    );
    check_invariants(&m);
    let b = m.bounds();
    let cam =
        renderers::camera::Camera::framing(DVec3::from(b.min), DVec3::from(b.max), 48, 48).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let method = fits::Method::build("analytic", &tf, &fits::TableSpec::default()).unwrap();
    let st = renderers::raycast::render(&m, &cam, &method).stats;
    assert_eq!((st.recovered, st.stuck), (0, 0), "{st:?}");
}

#[test]
fn bad_counts_and_names() {
    let s = err_text(
        &tiny_vtk(PTS, &[&[0, 1, 2, 3]], &[10, 10], SCAL).replace("CELL_TYPES 1", "CELL_TYPES 2"),
    );
    assert!(
        s.contains("CELL_TYPES has 2 entries for 1 cells; give one type per cell"),
        "{s}"
    );
    let e = Mesh::build(
        io::vtk::read(
            tiny_vtk(PTS, &[&[0, 1, 2, 3]], &[10], SCAL).as_bytes(),
            "ok.vtk",
        )
        .unwrap(),
        Some("temp"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no point scalar named 'temp'; available: rho"),
        "{e}"
    );
    let e = renderers::source::MeshSource::parse("no-such-thing", None, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("neither an existing file nor a preset") && e.contains("buckyball"),
        "{e}"
    );
    let e = renderers::source::MeshSource::parse("prototype:abc", None, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("prototype") && e.contains("tetrahedron count"),
        "{e}"
    );
}

#[test]
fn bad_plot3d_inputs() {
    let dir = ptbench_tests::TempDir::new("p3d", "bad");
    let mut xyz = Vec::new();
    for d in [3i32, 3, 3] {
        xyz.extend_from_slice(&d.to_be_bytes());
    }
    for a in 0..3 {
        for p in 0..27usize {
            let c = [p % 3, (p / 3) % 3, p / 9][a] as f32;
            xyz.extend_from_slice(&c.to_be_bytes());
        }
    }
    let fx = dir.join("g.xyz");
    std::fs::write(&fx, &xyz).unwrap();
    // Good grid, no q: counts work, but there is no scalar to render.
    let raw = io::read_path(&fx, None).unwrap();
    assert_eq!(raw.tets.len(), 40);
    let e = Mesh::build(raw, None).unwrap_err().to_string();
    assert!(e.contains("--q"), "{e}");
    // Truncated grid.
    let ft = dir.join("t.xyz");
    std::fs::write(&ft, &xyz[..200]).unwrap();
    let e = io::read_path(&ft, None).unwrap_err().to_string();
    eprintln!("{e}");
    assert!(
        e.contains("t.xyz") && e.contains("truncated") && e.contains("Y coordinates"),
        "{e}"
    );
    // Solution with other dimensions.
    let mut q = Vec::new();
    for d in [3i32, 3, 4] {
        q.extend_from_slice(&d.to_be_bytes());
    }
    q.extend_from_slice(&[0u8; 16 + 5 * 36 * 4]);
    let fq = dir.join("g.q");
    std::fs::write(&fq, &q).unwrap();
    let e = io::read_path(&fx, Some(&fq)).unwrap_err().to_string();
    eprintln!("{e}");
    assert!(
        e.contains("g.q") && e.contains("[3, 3, 4]") && e.contains("[3, 3, 3]"),
        "{e}"
    );
    // Little-endian grid: the hint says so.
    let mut le = xyz.clone();
    for w in le[..12].chunks_exact_mut(4) {
        w.reverse();
    }
    let fl = dir.join("le.xyz");
    std::fs::write(&fl, &le).unwrap();
    let e = io::read_path(&fl, None).unwrap_err().to_string();
    assert!(e.contains("little-endian"), "{e}");
    // Zero density: velocity is NaN; rendering it is an error naming point and scalar.
    let mut q = Vec::new();
    for d in [3i32, 3, 3] {
        q.extend_from_slice(&d.to_be_bytes());
    }
    q.extend_from_slice(&[0u8; 16 + 5 * 27 * 4]);
    std::fs::write(&fq, &q).unwrap();
    let e = io::load_path(&fx, Some(&fq), Some("velocity-magnitude"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("scalar 'velocity-magnitude' of point 0 is NaN"),
        "{e}"
    );
    // Energy stored (not all 0): energy and pressure are offered, pressure
    // (γ − 1)(e₀ − ½ρ|v|²) = 0.4·(2 − 0.5) = 0.6 at every point (ρ = 1, |ρv| = 1, e₀ = 2).
    let mut q = Vec::new();
    for d in [3i32, 3, 3] {
        q.extend_from_slice(&d.to_be_bytes());
    }
    q.extend_from_slice(&[0u8; 16]);
    for value in [1.0f32, 1.0, 0.0, 0.0, 2.0] {
        for _ in 0..27 {
            q.extend_from_slice(&value.to_be_bytes());
        }
    }
    std::fs::write(&fq, &q).unwrap();
    let m = io::load_path(&fx, Some(&fq), Some("pressure")).unwrap();
    assert!(m.withheld().is_empty());
    assert!(m.scalar().iter().all(|&p| (p - 0.6).abs() < 1e-12));
    assert!(m.fields().iter().any(|f| f.name == "energy"));
}

#[test]
fn bad_exodus_truncated() {
    let Some(p) = data("disk_out_ref/disk_out_ref.ex2") else {
        return;
    };
    let bytes = std::fs::read(&p).unwrap();
    let e = io::exodus::read(&bytes[..bytes.len() / 2], "half.ex2")
        .unwrap_err()
        .to_string();
    eprintln!("{e}");
    assert!(
        e.starts_with("half.ex2") && e.contains("truncated") && e.contains("from byte"),
        "{e}"
    );
}

/// Truncating or corrupting any loader's input gives `Ok` or a `MeshError`, never a panic
/// (deterministic byte flips and cuts, PCG64).
#[test]
fn corrupt_inputs_never_panic() {
    use rand::{Rng, SeedableRng};
    let m = Mesh::build(
        PresetSpec::parse("lshape:2000")
            .unwrap()
            .unwrap()
            .generate(2),
        None,
    )
    .unwrap();
    let mut inputs: Vec<(&str, Vec<u8>)> = vec![
        ("bin.vtk", to_vtk_bytes(&m, VtkEncoding::Binary)),
        ("ascii.vtk", to_vtk_bytes(&m, VtkEncoding::Ascii)),
    ];
    if let Some(p) = data("disk_out_ref/disk_out_ref.ex2") {
        inputs.push(("disk.ex2", std::fs::read(p).unwrap()));
    }
    if let Some(p) = data("bluntfin/bluntfinxyz.bin") {
        inputs.push(("fin.xyz", std::fs::read(p).unwrap()));
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(99);
    let mut outcomes = (0, 0);
    for (name, bytes) in &inputs {
        for trial in 0..60 {
            let mut b = bytes.clone();
            if trial % 2 == 0 {
                b.truncate(rng.random_range(0..b.len()));
            } else {
                // Corrupt the first 4 KiB more often: that is where headers and counts are.
                for _ in 0..4 {
                    let hi = if rng.random_bool(0.7) {
                        b.len().min(4096)
                    } else {
                        b.len()
                    };
                    let i = rng.random_range(0..hi);
                    b[i] = rng.random();
                }
            }
            let r = match io::detect(&b) {
                io::Format::VtkLegacy => io::vtk::read(&b, name),
                io::Format::Exodus => io::exodus::read(&b, name),
                io::Format::Plot3d => io::plot3d::read(&b, name, None),
            };
            match r.and_then(|raw| {
                let has = !raw.fields.is_empty();
                Mesh::build(raw, None).or_else(|e| if has { Err(e) } else { Ok(m.clone()) })
            }) {
                Ok(_) => outcomes.0 += 1,
                Err(e) => {
                    assert!(e.to_string().contains(name), "{e}");
                    outcomes.1 += 1;
                }
            }
        }
    }
    eprintln!(
        "corrupt inputs: {} loaded, {} rejected",
        outcomes.0, outcomes.1
    );
    assert!(outcomes.1 > 0);
}

// ---------------------------------------------------------------- scenes and commands

#[test]
fn scenes_build_or_say_what_is_missing() {
    use renderers::scene::Scene;
    let s = Scene::named("prototype", None, 1).unwrap();
    assert_eq!(s.mesh.tets().len(), 12_960);
    assert_eq!(s.scalar_domain, s.mesh.scalar_range());
    let e = Scene::named("bluntfin", None, 1).unwrap_err().to_string();
    assert!(
        e.contains("bluntfin") && e.contains("--data-dir") && e.contains("PTBENCH_DATA_DIR"),
        "{e}"
    );
    let e = Scene::named("bluntfin", Some(std::path::Path::new("/nonexistent")), 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/bluntfin/bluntfinxyz.bin"), "{e}");
    let Some(dir) = ptbench_tests::shared_path("data") else {
        return;
    };
    let s = Scene::named("bluntfin", Some(&dir), 1).unwrap();
    assert_eq!(s.mesh.tets().len(), 187_395 - 77);
    assert_eq!(s.mesh.scalar_name(), "density");
    assert!(close(s.scalar_domain.1, 4.9775, 4.8));
}

#[test]
fn mesh_info_and_export_commands() {
    use harness::mesh_cmd::{
        ExportArgs, MeshInfoArgs, MeshOpts, MeshSpec, mesh_info_text, run_export, run_mesh_info,
    };
    let opts = MeshOpts {
        seed: 4,
        ..Default::default()
    };
    let (m, t) = opts.load("lshape:5000").unwrap();
    let text = mesh_info_text(&m, &t);
    eprintln!("{text}");
    for want in [
        "mesh: preset:lshape",
        &format!("tetrahedra: {}", m.tets().len()),
        "boundary",
        "bounds: x [-1.000000, 1.000000]",
        "scalar: prototype in [",
        "thickness l_max (longest edge): min",
        "validation of preset:lshape",
        "time: read",
    ] {
        assert!(text.contains(want), "mesh-info lacks '{want}'");
    }
    run_mesh_info(&MeshInfoArgs {
        mesh: MeshSpec::new("prototype"),
        opts: opts.clone(),
    })
    .unwrap();
    let e = run_mesh_info(&MeshInfoArgs {
        mesh: MeshSpec::new("prototype"),
        opts: MeshOpts {
            scalar: Some("nope".into()),
            ..opts.clone()
        },
    })
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("no point scalar named 'nope'"),
        "{e:#}"
    );
    let out = std::env::temp_dir().join(format!("ptbench-export-{}.vtk", std::process::id()));
    run_export(&ExportArgs {
        mesh: MeshSpec::new("lshape:5000"),
        opts: opts.clone(),
        out: out.clone(),
        ascii: false,
    })
    .unwrap();
    let back = io::load_path(&out, None, None).unwrap();
    assert_eq!(back.tets(), m.tets());
    assert_eq!(back.positions(), m.positions());
    let _ = std::fs::remove_file(out);
}

/// `l_max` (the longest edge) bounds every chord and every vertex-to-face height, and is
/// attained (by that edge): random tetrahedra, random pairs of interior points (PCG64).
#[test]
fn thickness_is_the_longest_chord() {
    use rand::{Rng, SeedableRng};
    use renderers::mesh::{min_height, thickness};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    for _ in 0..200 {
        let p: Vec<[f64; 3]> = (0..4)
            .map(|_| {
                [
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    rng.random::<f64>() * 3.0,
                ]
            })
            .collect();
        let t = [0, 1, 2, 3];
        let l = thickness(&p, t);
        let bary = |rng: &mut rand_pcg::Pcg64| {
            let w: [f64; 4] = std::array::from_fn(|_| -rng.random::<f64>().ln());
            let s: f64 = w.iter().sum();
            let mut q = [0.0; 3];
            for (i, wi) in w.iter().enumerate() {
                for a in 0..3 {
                    q[a] += wi / s * p[i][a];
                }
            }
            q
        };
        for _ in 0..200 {
            let (a, b) = (bary(&mut rng), bary(&mut rng));
            assert!(norm(sub(a, b)) <= l * (1.0 + 1e-12));
        }
        let v6 = signed_volume6(&p, t).abs();
        for f in 0..4 {
            let [a, b, c] = [(f + 1) % 4, (f + 2) % 4, (f + 3) % 4].map(|i| p[i]);
            let h = v6 / norm(cross(sub(b, a), sub(c, a)));
            assert!(h <= l * (1.0 + 1e-12), "height {h} > l_max {l}");
            assert!(min_height(&p, t) <= h * (1.0 + 1e-12));
        }
    }
}

/// A hand-built `RawMesh` with an index past the points is an error, not a panic.
#[test]
fn bad_hand_built_raw_mesh() {
    use renderers::mesh::{RawMesh, Records, ScalarField};
    let raw = RawMesh {
        source: "hand".into(),
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        tets: vec![[0, 1, 2, 3], [0, 1, 2, 7]],
        fields: vec![ScalarField::new("s", vec![0.0; 4])],
        default_field: None,
        withheld: Vec::new(),
        records: Records::Identity,
        notes: vec![],
    };
    let e = Mesh::build(raw, None).unwrap_err().to_string();
    assert!(
        e.contains("hand: tetrahedron 1 refers to point 7, but there are 4 points"),
        "{e}"
    );
}
