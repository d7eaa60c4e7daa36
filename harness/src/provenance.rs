//! How a result was made: command, git commit, machine, date, options. Every result file
//! starts with these as `#` comment lines (CSV readers here skip `#` lines).

use std::io::Write;
use std::time::SystemTime;

/// Provenance of one run of `ptbench`.
#[derive(Clone, Debug)]
pub struct Provenance {
    /// The command line, each word as a shell reads it back ([`shell_word`]).
    pub command: String,
    /// The commit the binary was built from (with `-dirty` where the sources that go into
    /// it differed from that commit), or `unknown`.
    pub commit: String,
    /// Host, CPU model and core count.
    pub machine: String,
    /// UTC date and time (RFC 3339).
    pub date: String,
}

impl Provenance {
    /// Captures the current process's provenance.
    pub fn capture() -> Self {
        let command = std::env::args_os()
            .map(|a| shell_word(&a))
            .collect::<Vec<_>>()
            .join(" ");
        Provenance {
            command,
            commit: git_commit(),
            machine: machine(),
            date: humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
        }
    }

    /// Writes the `#` header lines, plus one `# options:` line.
    pub fn write_header(&self, w: &mut impl Write, options: &str) -> std::io::Result<()> {
        writeln!(w, "# ptbench {}", env!("CARGO_PKG_VERSION"))?;
        writeln!(w, "# command: {}", self.command)?;
        writeln!(w, "# commit: {}", self.commit)?;
        writeln!(w, "# machine: {}", self.machine)?;
        writeln!(w, "# date: {}", self.date)?;
        writeln!(w, "# options: {options}")
    }
}

/// `arg` as one word of a POSIX shell command line, so that the `# command:` line pasted
/// runs the same command: as it is where it holds no character a shell reads specially,
/// else in single quotes, else (a control character, a byte that is not UTF-8) in `$'…'`
/// with escapes. `std::env::args` panicked on an argument that is not UTF-8 (`--out
/// $'\xff.csv'`), a path with a space was written unquoted (`--out o ü.exr`), and a line
/// break in one ended the `#` line inside a CSV's header.
pub fn shell_word(arg: &std::ffi::OsStr) -> String {
    #[cfg(unix)]
    let bytes = std::os::unix::ffi::OsStrExt::as_bytes(arg).to_vec();
    #[cfg(not(unix))]
    let bytes = arg.to_string_lossy().into_owned().into_bytes();
    let safe = |c: char| {
        c.is_ascii_alphanumeric() || "_-./=:,@%+^".contains(c) || (!c.is_ascii() && !c.is_control())
    };
    let chunks: Vec<_> = bytes.utf8_chunks().collect();
    let clean = chunks.iter().all(|c| c.invalid().is_empty());
    let text: String = chunks.iter().map(|c| c.valid()).collect();
    if clean && !text.is_empty() && text.chars().all(safe) {
        return text;
    }
    if clean && !text.chars().any(char::is_control) {
        return format!("'{}'", text.replace('\'', "'\\''"));
    }
    let mut out = String::from("$'");
    for c in &chunks {
        for ch in c.valid().chars() {
            match ch {
                '\n' => out.push_str("\\n"),
                '\t' => out.push_str("\\t"),
                '\r' => out.push_str("\\r"),
                '\\' => out.push_str("\\\\"),
                '\'' => out.push_str("\\'"),
                c if c.is_control() => {
                    let mut b = [0u8; 4];
                    for x in c.encode_utf8(&mut b).bytes() {
                        out.push_str(&format!("\\x{x:02x}"));
                    }
                }
                c => out.push(c),
            }
        }
        for x in c.invalid() {
            out.push_str(&format!("\\x{x:02x}"));
        }
    }
    out.push('\'');
    out
}

/// The commit the binary was built from (`build.rs`), `-dirty` where its sources differed
/// from it, or `unknown` where it was not built from a git checkout.
fn git_commit() -> String {
    env!("PTBENCH_COMMIT").to_string()
}

fn machine() -> String {
    let host = std::fs::read_to_string("/etc/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown-host".into());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{host}, {cpu}, {cores} cores, {}", std::env::consts::OS)
}
