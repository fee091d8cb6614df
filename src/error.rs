//! Errors, typed by cause.
//!
//! Every message starts with the module that raised it (`"ply: ..."`, `"zerotree: ..."`), so a
//! user reading a log line knows which stage failed. Parsers of untrusted bytes return
//! [`Error::Decode`] or [`Error::Limit`]; they never panic.

use std::fmt;
use std::path::PathBuf;

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong in ztmesh.
#[derive(Debug)]
pub enum Error {
    /// An I/O error on a named file.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system reported.
        source: std::io::Error,
    },
    /// A mesh file is malformed: which file, where in it, and what was wrong.
    Format {
        /// The file.
        path: PathBuf,
        /// Where in it: `"line 12"`, `"byte 4096"`, `"header"`.
        at: String,
        /// What was wrong.
        what: String,
    },
    /// A bitstream is malformed (truncated, corrupted or inconsistent).
    Decode(String),
    /// A bitstream or input asks for more than the decoder's limits allow (see [`crate::limits`]).
    Limit(String),
    /// A valid feature that this build does not support.
    Unsupported(String),
    /// A configuration value is out of range; the message names the value and the valid range.
    Config(String),
    /// A mesh cannot be coded (empty after cleaning, non-finite coordinates, ...).
    Mesh(String),
    /// Any other error, raised while working on a named file (one frame of a sequence, say):
    /// the file the message would otherwise not name.
    InFile {
        /// The file.
        path: PathBuf,
        /// The error.
        source: Box<Error>,
    },
    /// Any other error, raised while doing `what` (one frame at one rate point of an
    /// evaluation, say): the cause keeps its own kind.
    During {
        /// What was being done.
        what: String,
        /// The error.
        source: Box<Error>,
    },
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// This error, naming `path` if it does not already name a file: what a command that works
    /// on many files reports, so that "no faces left after cleaning" says which frame had none.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            Error::Io { .. } | Error::Format { .. } | Error::InFile { .. } | Error::During { .. } => self,
            other => Error::InFile { path: path.into(), source: Box::new(other) },
        }
    }

    /// This error, as raised while doing `what`.
    pub fn during(self, what: impl Into<String>) -> Self {
        Error::During { what: what.into(), source: Box::new(self) }
    }
}

/// A malformed-bitstream error.
pub fn decode_error<T>(msg: impl Into<String>) -> Result<T> {
    Err(Error::Decode(msg.into()))
}

/// A limit-exceeded error.
pub fn limit_error<T>(msg: impl Into<String>) -> Result<T> {
    Err(Error::Limit(msg.into()))
}

/// A configuration error.
pub fn config_error<T>(msg: impl Into<String>) -> Result<T> {
    Err(Error::Config(msg.into()))
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, source } => write!(f, "{}: {}", path.display(), source),
            Error::Format { path, at, what } => write!(f, "{}: {}: {}", path.display(), at, what),
            Error::Decode(m) => write!(f, "decode error: {m}"),
            Error::Limit(m) => write!(f, "limit exceeded: {m}"),
            Error::Unsupported(m) => write!(f, "unsupported: {m}"),
            Error::Config(m) => write!(f, "invalid configuration: {m}"),
            Error::Mesh(m) => write!(f, "mesh: {m}"),
            Error::InFile { path, source } => write!(f, "{}: {source}", path.display()),
            Error::During { what, source } => write!(f, "{what}: {source}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::InFile { source, .. } | Error::During { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}
