//! Records the commit that the `ptbench` binary is built from (`PTBENCH_COMMIT`, with
//! `-dirty` where the sources that go into it differ from that commit), so that every
//! result file names the code that made it wherever it is run. It was `git` run in the
//! working folder at run time: `unknown` outside the checkout, and another repository's
//! commit inside one.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace members and files whose changes change the binary.
const SOURCES: [&str; 5] = ["fits", "renderers", "harness", "Cargo.toml", "Cargo.lock"];

fn git(root: &Path, args: &[&str]) -> Option<String> {
    Command::new("git")
        .arg("-C")
        .arg(root)
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let root = manifest
        .parent()
        .expect("harness/ is in the workspace")
        .to_path_buf();
    for s in SOURCES {
        println!("cargo:rerun-if-changed={}", root.join(s).display());
    }
    let commit = match git(&root, &["rev-parse", "--short=12", "HEAD"]) {
        Some(c) => {
            // Rerun when HEAD moves: its file, the branch's ref and the packed refs.
            let abs = |p: String| {
                let p = PathBuf::from(p);
                if p.is_absolute() { p } else { root.join(p) }
            };
            // Only files that exist: cargo reruns a build script on every build when one
            // named does not.
            let watch = |p: PathBuf| {
                if p.exists() {
                    println!("cargo:rerun-if-changed={}", p.display());
                }
            };
            if let Some(d) = git(&root, &["rev-parse", "--git-dir"]).map(abs) {
                watch(d.join("HEAD"));
            }
            if let Some(d) = git(&root, &["rev-parse", "--git-common-dir"]).map(abs) {
                watch(d.join("packed-refs"));
                if let Some(r) = git(&root, &["symbolic-ref", "-q", "HEAD"]) {
                    watch(d.join(r));
                }
            }
            let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
            status.extend(SOURCES);
            let dirty = git(&root, &status).is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=PTBENCH_COMMIT={commit}");
}
