//! Standard output that never panics.
//!
//! `println!` panics when stdout is closed (`granlab validate FILE --json | head -c 1500`:
//! the reader goes away, the next write fails with a broken pipe). The commands print
//! through [`outln!`](crate::outln) and [`out!`](crate::out) instead: a failed write is
//! remembered, later writes are dropped, and the command carries on to its end, so whatever
//! it writes elsewhere (a recording, CSV files) is finished as usual. [`crate::cli::main`]
//! then exits quietly with [`CLOSED_EXIT`] (128 + SIGPIPE, what a shell reports for a
//! process a closed pipe ended), unless the command failed for another reason first.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// The exit code of a command whose standard output was closed under it.
pub const CLOSED_EXIT: u8 = 141;

static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes `args` to stdout (and flushes it); after a failed write, nothing more is written.
pub fn write(args: std::fmt::Arguments<'_>) {
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut stdout = std::io::stdout().lock();
    if stdout
        .write_fmt(args)
        .and_then(|()| stdout.flush())
        .is_err()
    {
        CLOSED.store(true, Ordering::Relaxed);
    }
}

/// Whether a write to stdout failed (the reader of a pipe went away).
pub fn closed() -> bool {
    CLOSED.load(Ordering::Relaxed)
}

/// `println!` that never panics: see [`crate::cli::out`].
#[macro_export]
macro_rules! outln {
    () => {
        $crate::cli::out::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cli::out::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that never panics: see [`crate::cli::out`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::out::write(format_args!($($arg)*))
    };
}
