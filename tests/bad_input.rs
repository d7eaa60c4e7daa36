//! The bad-input table of `docs/BAD_INPUT.md`, every row a test: the command fails without
//! a panic, with a message containing the row's text.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use clap::Parser;
use harness::cli::Cli;

fn run(args: &[String]) -> Result<(), String> {
    let cli =
        Cli::try_parse_from(std::iter::once("ptbench".to_string()).chain(args.iter().cloned()))
            .map_err(|e| e.to_string())?;
    harness::cli::run(cli)
        .map(|_| ())
        .map_err(|e| format!("{e:#}"))
}

/// The hand-made files the rows name (`$D/…`).
fn fixtures(d: &Path) {
    let vtk_head = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n";
    let tet = |pts: &str, cell: &str, s: &str| {
        format!(
            "{vtk_head}POINTS 4 double\n{pts}CELLS 1 5\n{cell}\nCELL_TYPES 1\n10\nPOINT_DATA 4\n\
             SCALARS s double 1\nLOOKUP_TABLE default\n{s}"
        )
    };
    let unit = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
    let files: Vec<(&str, Vec<u8>)> = vec![
        (
            "trunc.vtk",
            format!("{vtk_head}POINTS 4 double\n0 0 0\n1 0 0\n").into_bytes(),
        ),
        (
            "nan.vtk",
            tet(unit, "4 0 1 2 3", "0\nnan\n0.5\n1\n").into_bytes(),
        ),
        (
            "flat.vtk",
            tet("0 0 0\n1 0 0\n0 1 0\n2 2 0\n", "4 0 1 2 3", "0\n0.2\n0.5\n1\n").into_bytes(),
        ),
        (
            "bigs.vtk",
            tet(unit, "4 0 1 2 3", "0\n1e39\n2e39\n3e39\n").into_bytes(),
        ),
        (
            "badindex.vtk",
            tet(unit, "4 0 1 2 7", "0\n0.2\n0.5\n1\n").into_bytes(),
        ),
        ("empty.vtk", Vec::new()),
        ("le.xyz", {
            let mut b: Vec<u8> = [2i32, 2, 2].iter().flat_map(|x| x.to_le_bytes()).collect();
            b.extend(vec![0u8; 96]);
            b
        }),
        ("big.xyz", {
            let mut b: Vec<u8> = [1000i32, 1000, 1000]
                .iter()
                .flat_map(|x| x.to_be_bytes())
                .collect();
            b.extend(vec![0u8; 96]);
            b
        }),
        ("short.xyz", {
            let mut b: Vec<u8> = [3i32, 3, 3].iter().flat_map(|x| x.to_be_bytes()).collect();
            b.extend(vec![0u8; 50]);
            b
        }),
        (
            "empty_tf.json",
            br#"{"name":"e","color_points":[],"extinction_points":[]}"#.to_vec(),
        ),
        (
            "neg_tf.json",
            br#"{"name":"e","color_points":[[0,1,0,0],[1,0,0,1]],"extinction_points":[[0,-1],[1,1]]}"#.to_vec(),
        ),
        (
            "unsorted_tf.json",
            br#"{"name":"e","color_points":[[1,1,0,0],[0,0,0,1]],"extinction_points":[[0,1],[1,1]]}"#.to_vec(),
        ),
        ("trunc_tf.json", b"{\"name\":\"e\", \"color_points\": [[0,1,0\n".to_vec()),
        (
            "span_tf.json",
            br#"{"name":"e","color_points":[[-1e308,1,0,0],[1e308,0,0,1]],"extinction_points":[[-1e308,1],[1e308,2]]}"#.to_vec(),
        ),
        (
            "f32span_tf.json",
            br#"{"name":"wide","color_points":[[-1e40,1,0,0],[1e40,0,0,1]],"extinction_points":[[-1e40,1],[1e40,2]]}"#.to_vec(),
        ),
        (
            "inf_tf.json",
            br#"{"name":"e","color_points":[[0,1,0,0],[1,0,0,1]],"extinction_points":[[0,1e999],[1,1]]}"#.to_vec(),
        ),
        (
            "nan_tf.json",
            br#"{"name":"e","color_points":[[0,1,0,0],[1,0,0,1]],"extinction_points":[[0,NaN],[1,1]]}"#.to_vec(),
        ),
        (
            "unknownkey_tf.json",
            br#"{"name":"e","color_points":[[0,1,0,0],[1,0,0,1]],"extinction_points":[[0,1],[1,1]],"extra":1}"#.to_vec(),
        ),
        (
            "pv_tf.json",
            br#"[{"Name":"pv","RGBPoints":[0,1,0,0,1,0,0,1],"Points":[0,0.5,0.5,0,1,0.5,0.5,0]}]"#.to_vec(),
        ),
        (
            "pv_unsorted.json",
            br#"[{"Name":"pv","RGBPoints":[1,1,0,0,0,0,0,1],"Points":[0,0.5,0.5,0,1,0.5,0.5,0]}]"#.to_vec(),
        ),
        ("short.csv", b"sf,sb,l\n0.1,0.2\n".to_vec()),
        ("nan.csv", b"sf,sb,l\n0.1,nan,0.5\n".to_vec()),
        ("hdr.csv", b"a,b,c\n0.1,0.2,0.5\n".to_vec()),
        ("hugel.csv", b"sf,sb,l\n0.1,0.9,1e308\n".to_vec()),
        ("semi.csv", b"sf,sb,l\n0.1;0.9;1\n".to_vec()),
        ("trail.csv", b"sf,sb,l\n0.1,0.9,1,\n".to_vec()),
        ("negl.csv", b"sf,sb,l\n0.1,0.9,-1\n".to_vec()),
        ("infl.csv", b"sf,sb,l\n0.1,0.9,inf\n".to_vec()),
        ("ok.csv", b"sf,sb,l\n0.1,0.9,1\n".to_vec()),
        ("noscenes.toml", b"name = \"x\"\n[axes]\nmethods = [\"stein\"]\n".to_vec()),
        ("broken.toml", b"name = \"x\"\n[axes\n".to_vec()),
        (
            "badmethod.toml",
            b"name = \"x\"\n[[scenes]]\nmesh = \"prototype:400\"\n[axes]\nmethods = [\"nope\"]\n"
                .to_vec(),
        ),
        (
            "typo_rule.toml",
            b"name = \"x\"\n[[scenes]]\nmesh = \"prototype:400\"\n[axes]\nmethods = [\"poly2\"]\n\
              [[only]]\nif = { method = \"poly2\" }\nthen = { framebuffer = \"f47\" }\n"
                .to_vec(),
        ),
        ("x.q", vec![0u8; 64]),
        ("x.png", {
            let mut b = b"\x89PNG\r\n\x1a\n".to_vec();
            b.extend([0u8; 64]);
            b
        }),
        // A 3×3×3 PLOT3D grid and a solution whose stagnation energy is not stored (all
        // zeros, as in VTK's combustor): density 1..2, momentum 0.1·p in x.
        ("g.xyz", {
            let mut b: Vec<u8> = [3i32, 3, 3].iter().flat_map(|x| x.to_be_bytes()).collect();
            for a in 0..3 {
                for p in 0..27usize {
                    let c = [p % 3, (p / 3) % 3, p / 9][a] as f32;
                    b.extend(c.to_be_bytes());
                }
            }
            b
        }),
        ("noenergy.q", {
            let mut b: Vec<u8> = [3i32, 3, 3].iter().flat_map(|x| x.to_be_bytes()).collect();
            b.extend([0u8; 16]);
            let var = |f: &dyn Fn(usize) -> f32| -> Vec<u8> {
                (0..27).flat_map(|p| f(p).to_be_bytes()).collect()
            };
            b.extend(var(&|p| 1.0 + p as f32 / 26.0));
            b.extend(var(&|p| 0.1 * p as f32));
            b.extend(var(&|_| 0.0));
            b.extend(var(&|_| 0.0));
            b.extend(var(&|_| 0.0));
            b
        }),
        (
            "m.vtu",
            b"<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\">\n\
              <UnstructuredGrid><Piece NumberOfPoints=\"4\" NumberOfCells=\"1\">\n"
                .to_vec(),
        ),
        ("h5.exo", {
            let mut b = b"\x89HDF\r\n\x1a\n".to_vec();
            b.extend((0..4000u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8));
            b
        }),
        ("cdf5.exo", {
            let mut b = b"CDF\x05".to_vec();
            b.extend(vec![0u8; 200]);
            b
        }),
        (
            "negpts.vtk",
            format!("{vtk_head}POINTS -4 double\n{unit}").into_bytes(),
        ),
        (
            "cellsz.vtk",
            format!("{vtk_head}POINTS 4 double\n{unit}CELLS 1 9\n4 0 1 2 3\nCELL_TYPES 1\n10\n")
                .into_bytes(),
        ),
        (
            "emptyaxis.toml",
            b"name = \"x\"\n[[scenes]]\nmesh = \"prototype:400\"\n[axes]\nmethods = []\n".to_vec(),
        ),
        ("notes.txt", b"bluntfin run 3: density, 40x32x32\n".to_vec()),
        (
            "eyelook.toml",
            b"name = \"x\"\n[[scenes]]\nmesh = \"prototype:400\"\n\
              cameras = [{ eye = [0, 0, 0], look = [0, 0, 0] }]\n"
                .to_vec(),
        ),
        (
            "twoscenes.toml",
            b"name = \"x\"\n[[scenes]]\nmesh = \"prototype:400\"\n\
              [[scenes]]\nmesh = \"prototype:400\"\ncameras = [\"orbit:2\"]\n"
                .to_vec(),
        ),
        (
            "samelabel.toml",
            b"name = \"x\"\n[[scenes]]\nname = \"s\"\nmesh = \"prototype:400\"\n\
              [[scenes]]\nname = \"s\"\nmesh = \"prototype:800\"\n"
                .to_vec(),
        ),
        (
            "widefov.toml",
            b"name = \"x\"\n[[scenes]]\nmesh = \"prototype:400\"\ncameras = [\"orbit:2:fov179.5\"]\n"
                .to_vec(),
        ),
    ];
    for (name, bytes) in files {
        std::fs::write(d.join(name), bytes).unwrap();
    }
    let s = |p: PathBuf| p.to_str().unwrap().to_string();
    let base = |tf: &str, out: PathBuf, cmd: &str| -> Vec<String> {
        [
            cmd,
            "--mesh",
            "prototype:400",
            "--size",
            "40x30",
            "--tf",
            tf,
            "--out",
        ]
        .iter()
        .map(|x| x.to_string())
        .chain([s(out)])
        .collect()
    };
    let mut r = base("smooth", d.join("ref.exr"), "reference");
    r.push("--no-cache".into());
    run(&r).unwrap();
    // ref.exr declaring one 100000x100000 tile (a header that asks for 40 GB a channel;
    // `compare` aborted allocating it).
    let mut huge = std::fs::read(d.join("ref.exr")).unwrap();
    let mut patch = |key: &[u8], at: usize, bytes: &[u8]| {
        let i = huge.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4 + at;
        huge[i..i + bytes.len()].copy_from_slice(bytes);
    };
    let le = |v: &[i32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    patch(b"tiles\0tiledesc\0", 0, &le(&[100000, 100000]));
    patch(b"dataWindow\0box2i\0", 0, &le(&[0, 0, 99999, 99999]));
    std::fs::write(d.join("huge.exr"), huge).unwrap();
    run(&base("spiky", d.join("spiky.exr"), "render")).unwrap();
    // A segment sweep of spiky (l_max 1), for advise --from.
    let segs = [
        "segments",
        "--tf",
        "spiky",
        "--methods",
        "stein",
        "--samples",
        "16",
        "--timing-seconds",
        "0.01",
        "--no-plots",
        "--quiet",
        "--out-dir",
    ];
    let mut a: Vec<String> = segs.iter().map(|x| x.to_string()).collect();
    a.push(s(d.join("segs")));
    run(&a).unwrap();
}

/// The rows of the table: (number, command, expected text).
fn rows() -> Vec<(usize, String, String)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/BAD_INPUT.md");
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(" | ").map(str::trim).collect();
            let n: usize = cells.first()?.trim_start_matches('|').trim().parse().ok()?;
            let tick = |c: &str| c.trim_end_matches('|').trim().trim_matches('`').to_string();
            Some((n, tick(cells.get(2)?), tick(cells.get(3)?)))
        })
        .collect()
}

#[test]
fn every_row_of_the_bad_input_table_holds() {
    let d = std::env::temp_dir().join(format!("ptbench-bad-input-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    fixtures(&d);
    let rows = rows();
    assert!(rows.len() >= 90, "the table has {} rows", rows.len());
    let mut failed = Vec::new();
    for (n, cmd, want) in &rows {
        let args: Vec<String> = cmd
            .split_whitespace()
            .map(|a| a.replace("$D", d.to_str().unwrap()))
            .collect();
        // Rows that need the real data folder's layout still fail: the folder is $D's.
        match catch_unwind(AssertUnwindSafe(|| run(&args))) {
            Err(_) => failed.push(format!("row {n}: `{cmd}` panicked")),
            Ok(Ok(())) => failed.push(format!("row {n}: `{cmd}` succeeded")),
            Ok(Err(msg)) if !msg.contains(want.as_str()) => failed.push(format!(
                "row {n}: `{cmd}` said\n    {msg}\n  expected it to contain\n    {want}"
            )),
            Ok(Err(_)) => {}
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
    let _ = std::fs::remove_dir_all(&d);
}
