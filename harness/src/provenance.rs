//! How a result was made: command, git commit, machine, date, options. Every result file
//! starts with these as `#` comment lines (CSV readers here skip `#` lines).

use std::io::Write;
use std::time::SystemTime;

/// Provenance of one run of `ptbench`.
#[derive(Clone, Debug)]
pub struct Provenance {
    /// The command line, as typed.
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
        let command = std::env::args().collect::<Vec<_>>().join(" ");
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
