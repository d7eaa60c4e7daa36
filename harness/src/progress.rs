//! Progress bars (indicatif) for long work; hidden with `--quiet`. Where stderr is not a
//! terminal (a batch job's log, `nohup`, CI), indicatif draws nothing, so a plain line
//! is printed instead every [`LOG_EVERY`] (position, share, elapsed time, estimate left,
//! message) until the bar finishes or is dropped.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How often the plain progress line is printed where stderr is not a terminal.
pub const LOG_EVERY: Duration = Duration::from_secs(60);

/// A bar of `len` steps titled `what`.
pub fn bar(len: u64, what: &str, quiet: bool) -> ProgressBar {
    let pb = ProgressBar::new(len);
    if quiet {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {elapsed_precise} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    if !quiet && !std::io::stderr().is_terminal() {
        log_lines(&pb, LOG_EVERY);
    }
    pb
}

/// One plain line describing `pb` now.
pub fn log_line(pb: &ProgressBar) -> String {
    let (pos, len) = (pb.position(), pb.length().unwrap_or(0));
    let pct = if len > 0 {
        100.0 * pos as f64 / len as f64
    } else {
        0.0
    };
    let mins = |d: Duration| format!("{:.1} min", d.as_secs_f64() / 60.0);
    let left = if pos > 0 {
        format!(", about {} left", mins(pb.eta()))
    } else {
        String::new()
    };
    let msg = pb.message();
    format!(
        "{}: {pos}/{len} ({pct:.0} %), {} elapsed{left}{}",
        pb.prefix(),
        mins(pb.elapsed()),
        if msg.is_empty() {
            String::new()
        } else {
            format!("; {msg}")
        }
    )
}

/// Prints [`log_line`] to stderr every `every` from a thread that holds only a weak
/// reference, so it ends when the bar is finished or dropped.
fn log_lines(pb: &ProgressBar, every: Duration) {
    let weak = pb.downgrade();
    std::thread::spawn(move || {
        let tick = Duration::from_millis(250);
        let mut waited = Duration::ZERO;
        loop {
            std::thread::sleep(tick);
            waited += tick;
            let Some(pb) = weak.upgrade() else { break };
            if pb.is_finished() {
                break;
            }
            if waited >= every {
                waited = Duration::ZERO;
                crate::errln!("{}", log_line(&pb));
            }
        }
    });
}
