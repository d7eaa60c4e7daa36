//! Writing output files safely (issue 9, defect 4): every file ptbench writes goes to a
//! temporary file beside its target, which is renamed over the target only once it is
//! completely written and synced, so a failed write (a full disk, a file-size limit)
//! leaves the previous file as it was and never a truncated one. A target that exists and
//! is not a regular file (a device such as `/dev/null`, a FIFO) is written into as it is,
//! and is never replaced or removed; a folder is refused. Every error names the file.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an output file could not be written.
#[derive(thiserror::Error, Debug)]
#[error("{}: cannot write: {msg}", path.display())]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub msg: String,
}

/// What a writer closure may fail with.
pub type WriteResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// Writes `path` through `write` (given a buffered file), safely (see the module
/// documentation). The temporary file is `.<name>.ptbench-tmp-<pid>-<n>` in the target's
/// folder, removed again on any error.
pub fn write_file(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> WriteResult,
) -> Result<(), WriteError> {
    let err = |msg: String| WriteError {
        path: path.to_path_buf(),
        msg,
    };
    // A symbolic link is followed: the file it names is replaced, the link is kept.
    let target = if path.is_symlink() {
        match std::fs::canonicalize(path) {
            Ok(t) => t,
            // A link to what is no path (`/dev/stdout` → `/proc/self/fd/1` → `pipe:[N]` when
            // stdout is a pipe) but opens as a device or FIFO: written into through the link.
            // `--out /dev/stdout | head` was refused: "the symbolic link does not resolve".
            Err(_) if std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir()) => {
                path.to_path_buf()
            }
            Err(e) => return Err(err(format!("the symbolic link does not resolve: {e}"))),
        }
    } else {
        path.to_path_buf()
    };
    match std::fs::metadata(&target) {
        Ok(m) if m.is_dir() => return Err(err("is a folder; give a file name".into())),
        Ok(m) if !m.is_file() => {
            // A device, FIFO or socket: write into it; never replace or remove it.
            let f = OpenOptions::new()
                .write(true)
                .open(&target)
                .map_err(|e| err(e.to_string()))?;
            let mut w = BufWriter::new(f);
            write(&mut w).map_err(|e| err(e.to_string()))?;
            return w.flush().map_err(|e| err(e.to_string()));
        }
        _ => {}
    }
    let name = target
        .file_name()
        .ok_or_else(|| err("has no file name".into()))?;
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let tmp = dir.join(format!(
        ".{}.ptbench-tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| -> WriteResult {
        let f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut w = BufWriter::new(f);
        write(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp); // ours, and a regular file
        return Err(err(e.to_string()));
    }
    std::fs::rename(&tmp, &target).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(format!("cannot move the finished file over it: {e}"))
    })
}

/// True when `path` exists and is neither a regular file nor a folder (a device such as
/// `/dev/null`, a FIFO, a socket): it is written into, never replaced, and no files are
/// derived from its name.
pub fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// [`write_file`] of a byte string.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_file(path, |w| Ok(w.write_all(bytes)?))
}
