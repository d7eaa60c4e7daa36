//! Printing that neither panics nor stops the work when stdout or stderr is closed.
//!
//! `println!` panics when its write fails, and a write to a pipe whose reader has gone
//! fails: `ptbench render … | head -1` panicked at the second line ("failed printing to
//! stdout: Broken pipe") and never wrote its image. What ptbench prints is a report of the
//! work; the work's results are its files. So the `ptbench` binary calls [`set_direct`]
//! first, and then [`outln!`](crate::outln), [`out!`](crate::out) and
//! [`errln!`](crate::errln) write to stdout and stderr and drop a failed write. Elsewhere (the test suites, which call the commands in-process) they are
//! `println!` and its kin, whose output the test harness captures.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static DIRECT: AtomicBool = AtomicBool::new(false);

/// Makes the printing macros write to the process's stdout and stderr themselves, dropping
/// failed writes (the `ptbench` binary calls it first).
pub fn set_direct() {
    DIRECT.store(true, Ordering::Relaxed);
}

/// Whether [`set_direct`] was called.
pub fn direct() -> bool {
    DIRECT.load(Ordering::Relaxed)
}

/// Writes `args` (and a line break when `newline`) to `w`, dropping a failed write.
pub fn write_to(w: &mut impl Write, args: std::fmt::Arguments, newline: bool) {
    let _ = w.write_fmt(args);
    if newline {
        let _ = w.write_all(b"\n");
    }
    let _ = w.flush();
}

/// `args` to stdout, as `print!` (`newline`: `println!`), a failed write dropped.
pub fn stdout(args: std::fmt::Arguments, newline: bool) {
    write_to(&mut std::io::stdout().lock(), args, newline);
}

/// `args` to stderr (`newline`: as `eprintln!`), a failed write dropped.
pub fn stderr(args: std::fmt::Arguments, newline: bool) {
    write_to(&mut std::io::stderr().lock(), args, newline);
}

/// `println!` that drops a failed write in the `ptbench` binary (see [`crate::out`]).
#[macro_export]
macro_rules! outln {
    () => {
        $crate::outln!("")
    };
    ($($arg:tt)+) => {
        if $crate::out::direct() {
            $crate::out::stdout(format_args!($($arg)+), true)
        } else {
            println!($($arg)+)
        }
    };
}

/// `print!` that drops a failed write in the `ptbench` binary (see [`crate::out`]).
#[macro_export]
macro_rules! out {
    ($($arg:tt)+) => {
        if $crate::out::direct() {
            $crate::out::stdout(format_args!($($arg)+), false)
        } else {
            print!($($arg)+)
        }
    };
}

/// `eprintln!` that drops a failed write in the `ptbench` binary (see [`crate::out`]).
#[macro_export]
macro_rules! errln {
    () => {
        $crate::errln!("")
    };
    ($($arg:tt)+) => {
        if $crate::out::direct() {
            $crate::out::stderr(format_args!($($arg)+), true)
        } else {
            eprintln!($($arg)+)
        }
    };
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_write_to_a_closed_pipe_is_dropped() {
        let (reader, mut writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        // println! would panic here ("Broken pipe"); this returns.
        super::write_to(&mut writer, format_args!("line {}", 1), true);
    }
}
