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
        let file = self.file.display().to_string();
        let file = printable(&file);
        match self.line {
            Some(line) => write!(f, "{file}:{line}"),
            None => write!(f, "{file}"),
        }
    }
}

/// Whether `c` must not reach a terminal raw: a control character (C0, DEL, C1) or
/// a bidirectional override, which could rewrite or hide what is shown around it.
fn unprintable(c: char) -> bool {
    c.is_control() || matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

fn escape_into(out: &mut String, c: char) {
    match c {
        '\n' => out.push_str("\\n"),
        '\r' => out.push_str("\\r"),
        '\t' => out.push_str("\\t"),
        c => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
    }
}

/// `s` with every control character escaped (`\n`, `\u{1b}`): for a name or a
/// path quoted in a message, so that what a user's input holds cannot write to the
/// terminal or forge a line.
pub fn printable(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.chars().any(unprintable) {
        return s.into();
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if unprintable(c) {
            escape_into(&mut out, c);
        } else {
            out.push(c);
        }
    }
    out.into()
}

/// A whole message: like [`printable`] but keeping its line breaks (a message may
/// quote its input's line below it).
pub fn printable_text(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.chars().any(|c| c != '\n' && unprintable(c)) {
        return s.into();
    }
    s.split('\n').map(printable).collect::<Vec<_>>().join("\n").into()
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad user input. `at` names the file (and line) when the input came from one.
    #[error("{}{}", at.as_ref().map(|l| format!("{l}: ")).unwrap_or_default(), printable_text(message))]
    Invalid { at: Option<Location>, message: String },

    #[error("{}: {source}", printable(&path.display().to_string()))]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// Writing an output file failed (disk full, permissions). Exit code 1.
    #[error("cannot write {}: {source}", printable(&path.display().to_string()))]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("not supported: {}", printable_text(.0))]
    NotSupported(String),

    #[error("aborted: {}", printable_text(.0))]
    Aborted(String),

    #[error("internal error: {}", printable_text(.0))]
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_never_reach_the_terminal_raw() {
        assert_eq!(printable("a\u{1b}[2Jb\n\r\t\u{7f}\u{9b}\u{202e}"), "a\\u{1b}[2Jb\\n\\r\\t\\u{7f}\\u{9b}\\u{202e}");
        assert_eq!(printable("plain ü ✓"), "plain ü ✓");
        let e = Error::invalid_at(Path::new("s\u{7}.toml"), Some(3), "object `x\u{1b}y`: bad\n    quoted \u{8}line");
        assert_eq!(e.to_string(), "s\\u{7}.toml:3: object `x\\u{1b}y`: bad\n    quoted \\u{8}line");
        let e = Error::io(Path::new("a\nb"), std::io::Error::other("x"));
        assert_eq!(e.to_string(), "a\\nb: x");
    }
}
