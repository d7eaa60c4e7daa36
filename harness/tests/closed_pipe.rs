//! The `ptbench` binary with its stdout or stderr closed (`ptbench render … | head -1`):
//! what it prints is dropped, the work goes on and writes its files, and nothing panics.
//! `println!` panicked there ("failed printing to stdout: Broken pipe") before the image
//! was written.

use std::process::{Command, Stdio};

fn render_with(closed_stdout: bool) {
    let d = std::env::temp_dir().join(format!(
        "ptbench-closed-pipe-{}-{closed_stdout}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("o.exr");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ptbench"));
    cmd.args([
        "render",
        "--mesh",
        "prototype:400",
        "--size",
        "40x30",
        "--out",
    ])
    .arg(&out);
    if closed_stdout {
        cmd.stdout(Stdio::from(writer)).stderr(Stdio::piped());
    } else {
        // An error message into a closed stderr: the exit status still says it failed.
        cmd.arg("--fov")
            .arg("200")
            .stdout(Stdio::piped())
            .stderr(Stdio::from(writer));
    }
    let r = cmd.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(!text.contains("panicked"), "{text}");
    if closed_stdout {
        assert!(r.status.success(), "{:?}: {text}", r.status);
        assert!(out.is_file(), "no image written: {text}");
        assert!(d.join("o.json").is_file(), "no record written: {text}");
    } else {
        assert_eq!(r.status.code(), Some(1), "{text}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn render_into_a_closed_stdout_writes_its_image_without_a_panic() {
    render_with(true);
}

#[test]
fn an_error_into_a_closed_stderr_exits_1_without_a_panic() {
    render_with(false);
}

/// `--out /dev/stdout` into a pipe (`ptbench integrate … --out /dev/stdout | head`): the
/// link `/dev/stdout` → `/proc/self/fd/1` → `pipe:[N]` names no path, and the write was
/// refused ("the symbolic link does not resolve") although a file as stdout worked.
#[cfg(target_os = "linux")]
#[test]
fn integrate_writes_its_csv_into_a_piped_dev_stdout() {
    let d = std::env::temp_dir().join(format!("ptbench-dev-stdout-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let segs = d.join("s.csv");
    std::fs::write(&segs, "sf,sb,l\n0.1,0.2,0.3\n").unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_ptbench"))
        .args([
            "integrate",
            "--tf",
            "smooth",
            "--method",
            "stein",
            "--segments",
        ])
        .arg(&segs)
        .args(["--out", "/dev/stdout"])
        .output()
        .unwrap();
    let (out, err) = (
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr),
    );
    assert!(r.status.success(), "{:?}: {err}", r.status);
    // The provenance lines, then the CSV.
    assert!(out.starts_with("# ptbench "), "{out}\n{err}");
    let data = out
        .lines()
        .filter(|l| !l.starts_with('#'))
        .collect::<Vec<_>>();
    assert!(
        data.len() >= 2 && data[0] == "sf,sb,l,r,g,b,a" && data[1].starts_with("0.1,0.2,0.3,"),
        "{out}\n{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
