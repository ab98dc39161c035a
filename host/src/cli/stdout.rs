//! The CLI's standard output. A closed stdout (`dexmulti library show LIB | head`) must
//! not panic, as `println!` does: the first failed write marks stdout gone, later output
//! is dropped, and the command runs to its end, so that what it records or closes is
//! still recorded and closed. Use [`outln!`](crate::outln) and [`out!`](crate::out).

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};

/// Whether a write to stdout has failed; nothing more is written then.
static STDOUT_GONE: AtomicBool = AtomicBool::new(false);

/// Writes `args` (and a newline if `newline`) to stdout; on failure marks stdout gone.
pub fn write(args: fmt::Arguments<'_>, newline: bool) {
    if STDOUT_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut out = io::stdout().lock();
    let written = out
        .write_fmt(args)
        .and_then(|()| {
            if newline {
                out.write_all(b"\n")
            } else {
                Ok(())
            }
        })
        .and_then(|()| out.flush());
    if let Err(error) = written {
        STDOUT_GONE.store(true, Ordering::Relaxed);
        if error.kind() != io::ErrorKind::BrokenPipe {
            tracing::warn!("standard output failed ({error}); further output is dropped");
        }
    }
}

/// Whether stdout has gone away: a command whose only product is its output (a
/// monitor) stops then.
pub fn gone() -> bool {
    STDOUT_GONE.load(Ordering::Relaxed)
}
