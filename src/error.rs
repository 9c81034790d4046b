//! The crate's error type, grouped by what the caller can do about it.
//!
//! * [`Error::Invalid`] — the user's input is wrong (scene file, OBJ, command line):
//!   fix the input. Carries the file and line where there is one. Exit code 2.
//! * [`Error::Io`] — reading an input file failed (missing, unreadable). Exit 2.
//! * [`Error::Write`] — writing an output failed. Exit 1.
//! * [`Error::NotSupported`] — valid input that staa cannot handle (yet). Exit 2.
//! * [`Error::Aborted`] — the render was interrupted (SIGINT/SIGTERM). Exit 1.
//! * [`Error::Internal`] — a bug or a library failure (Embree device error). Exit 1.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in an input file an error was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub file: PathBuf,
    /// 1-based line, when known.
    pub line: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}", self.file.display(), line),
            None => write!(f, "{}", self.file.display()),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad user input. `at` names the file (and line) when the input came from one.
    #[error("{}{message}", at.as_ref().map(|l| format!("{l}: ")).unwrap_or_default())]
    Invalid { at: Option<Location>, message: String },

    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// Writing an output file failed (disk full, permissions). Exit code 1.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("not supported: {0}")]
    NotSupported(String),

    #[error("aborted: {0}")]
    Aborted(String),

    #[error("internal error: {0}")]
    Internal(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Bad input without a file location (command line, `--set`).
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid { at: None, message: message.into() }
    }

    /// Bad input at `file`, optionally at a 1-based `line`.
    pub fn invalid_at(file: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        Error::Invalid {
            at: Some(Location { file: file.to_path_buf(), line }),
            message: message.into(),
        }
    }

    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io { path: path.to_path_buf(), source }
    }

    pub fn write(path: &Path, source: std::io::Error) -> Self {
        Error::Write { path: path.to_path_buf(), source }
    }

    /// The process exit code the CLI uses for this error: 2 for anything the user
    /// can fix in their input, 1 for everything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Invalid { .. } | Error::NotSupported(_) | Error::Io { .. } => 2,
            Error::Write { .. } | Error::Aborted(_) | Error::Internal(_) => 1,
        }
    }
}
