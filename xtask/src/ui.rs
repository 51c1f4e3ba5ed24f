//! Standard output and standard error as writes that return errors.
//!
//! `println!` and `eprintln!` panic when a write fails: on a full disk (`> /dev/full`) and
//! on a pipe whose reader has gone (`| head -1`). Every line the commands print goes
//! through [`outln!`] or [`errln!`] instead, which return an [`OutputError`]; `main` turns a
//! closed pipe into a quiet stop (as `rg | head` does) and anything else into exit 1.

use std::fmt;
use std::io::{self, Write};
use std::process::ExitCode;

/// Exit status of a command stopped by a closed pipe before its work was done: 128 + SIGPIPE,
/// what a shell reports for a program that the signal ended.
pub const CLOSED_PIPE_EXIT: u8 = 128 + 13;

/// Which standard stream a write went to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Standard output.
    Out,
    /// Standard error.
    Err,
}

/// A write to standard output or standard error failed.
#[derive(Debug)]
pub struct OutputError {
    /// The stream written to.
    pub stream: Stream,
    /// The underlying error.
    pub source: io::Error,
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self.stream {
            Stream::Out => "standard output",
            Stream::Err => "standard error",
        };
        write!(f, "writing to {name}: {}", self.source)
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

impl OutputError {
    /// The reader of a pipe went away (EPIPE): not a failure of this program.
    pub fn is_closed_pipe(&self) -> bool {
        self.source.kind() == io::ErrorKind::BrokenPipe
    }
}

/// Writes `args` to `stream` and flushes, so a failure is seen now rather than lost when the
/// buffer is dropped at exit.
pub fn write(stream: Stream, args: fmt::Arguments<'_>) -> Result<(), OutputError> {
    let result = match stream {
        Stream::Out => {
            let mut out = io::stdout().lock();
            out.write_fmt(args).and_then(|()| out.flush())
        }
        Stream::Err => {
            let mut err = io::stderr().lock();
            err.write_fmt(args).and_then(|()| err.flush())
        }
    };
    result.map_err(|source| OutputError { stream, source })
}

/// Like `println!`, returning `Result<(), OutputError>`.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::ui::write($crate::ui::Stream::Out, format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// Like `eprintln!`, returning `Result<(), OutputError>`.
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::ui::write($crate::ui::Stream::Err, format_args!("{}\n", format_args!($($arg)*)))
    };
}

pub(crate) use {errln, outln};

/// For the lines a command prints once its work is done (files written, report computed):
/// a closed pipe there loses nothing the reader wanted, so the command ends with `code`.
/// Other write errors stay errors.
pub fn after_work(
    code: ExitCode,
    print: impl FnOnce() -> Result<(), OutputError>,
) -> anyhow::Result<ExitCode> {
    match print() {
        Ok(()) => Ok(code),
        Err(e) if e.is_closed_pipe() => Ok(code),
        Err(e) => Err(e.into()),
    }
}

/// The error's chain as one line, `outer: cause: …`, leaving out a cause whose text the line
/// already holds: library errors print their source themselves (`{path}: {source}`), and
/// anyhow's `{:#}` would print it a second time.
pub fn chain_message(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// The exit status for a failed command, after telling standard error why (when it can).
pub fn fail(err: &anyhow::Error) -> ExitCode {
    if let Some(out) = err.downcast_ref::<OutputError>() {
        if out.is_closed_pipe() {
            // The reader stopped the command before its work was done: quietly, as SIGPIPE would.
            return ExitCode::from(CLOSED_PIPE_EXIT);
        }
        if out.stream == Stream::Err {
            // Standard error itself failed: there is nowhere to say so.
            return ExitCode::from(1);
        }
    }
    // If this fails too, the exit status is all that is left to tell.
    let _ = errln!("error: {}", chain_message(err));
    ExitCode::from(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct WithSource(&'static str, io::Error);
    impl fmt::Display for WithSource {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{}: {}", self.0, self.1)
        }
    }
    impl std::error::Error for WithSource {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.1)
        }
    }

    fn not_found() -> io::Error {
        io::Error::from(io::ErrorKind::NotFound)
    }

    #[test]
    fn a_source_already_in_the_message_is_not_repeated() {
        let err = anyhow::Error::new(WithSource("m.cafm", not_found()));
        let os = not_found().to_string();
        assert_eq!(chain_message(&err), format!("m.cafm: {os}"));
        // Context that adds words keeps them, and the cause appears once.
        let err = err.context("loading the model");
        assert_eq!(
            chain_message(&err),
            format!("loading the model: m.cafm: {os}")
        );
    }

    #[test]
    fn a_new_cause_is_appended() {
        let err = anyhow::Error::new(not_found()).context("reading m.cafm");
        assert_eq!(
            chain_message(&err),
            format!("reading m.cafm: {}", not_found())
        );
    }
}
