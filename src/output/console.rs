//! Lines to the standard output and error that never panic: `println!`
//! and `eprintln!` panic when the stream is closed (`vepic check … | head
//! -1`) or full (`> /dev/full`).
//!
//! [`say!`](crate::say) writes a line to the standard output and returns
//! [`StdoutFailed`] from the enclosing function when that fails; the
//! binary ends quietly with status 0 on a closed pipe (as `grep` does) and
//! with status 1 and a message on another write error. [`note!`](crate::note)
//! writes a line to the standard error and drops a failure: there is
//! nowhere left to report it, and a command's file outputs matter more
//! than its messages.

use std::io::Write;

/// The standard output failed: a closed pipe, or another write error (a full disk).
#[derive(Debug, thiserror::Error)]
#[error("cannot write to the standard output: {0}")]
pub struct StdoutFailed(pub std::io::Error);

/// One line to the standard output ([`say!`](crate::say)).
pub fn say_line(line: std::fmt::Arguments) -> Result<(), StdoutFailed> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(line)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush())
        .map_err(StdoutFailed)
}

/// Text to the standard output as it is (no line added).
pub fn say_text(text: &str) -> Result<(), StdoutFailed> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(StdoutFailed)
}

/// One line to the standard error, a failure dropped ([`note!`](crate::note)).
pub fn note_line(line: std::fmt::Arguments) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(line).and_then(|()| err.write_all(b"\n"));
}

/// Text to the standard error as it is (no line added), a failure dropped.
pub fn note_text(line: std::fmt::Arguments) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(line).and_then(|()| err.flush());
}

/// One line to the standard output; a failed write returns
/// [`StdoutFailed`](crate::output::console::StdoutFailed) from the
/// enclosing function (through `?`).
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::output::console::say_line(format_args!($($arg)*))?
    };
}

/// One line to the standard error; a failed write is dropped.
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {
        $crate::output::console::note_line(format_args!($($arg)*))
    };
}
