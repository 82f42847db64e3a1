//! Typed errors. Every error names the file it concerns and, where it applies, the JSON pointer of
//! the offending glTF object. The binary maps [`ErrorClass`] to a distinct exit code.

use std::path::{Path, PathBuf};

/// Broad class of a failure; each has its own process exit code (see [`ErrorClass::exit_code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorClass {
    /// Bad command-line usage or option values.
    Usage,
    /// An input file is missing, unreadable or invalid.
    Input,
    /// The input is valid but uses a feature shbake does not support (e.g. Draco).
    Unsupported,
    /// The output could not be written.
    Output,
    /// A bug in shbake.
    Internal,
}

impl ErrorClass {
    /// Process exit code for this class (0 is success, 1 is reserved for panics).
    #[must_use]
    pub fn exit_code(self) -> i32 {
        match self {
            ErrorClass::Usage => 2,
            ErrorClass::Input => 3,
            ErrorClass::Unsupported => 4,
            ErrorClass::Output => 5,
            ErrorClass::Internal => 70,
        }
    }
}

/// An shbake error: what went wrong, in which file, and where in it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Invalid option or argument.
    #[error("{0}")]
    Usage(String),
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is invalid; `pointer` is a JSON pointer for glTF inputs.
    #[error("{}: {}{message}", path.display(), pointer.as_ref().map(|p| format!("{p}: ")).unwrap_or_default())]
    Invalid {
        path: PathBuf,
        pointer: Option<String>,
        message: String,
    },
    /// The input uses a feature that shbake does not support.
    #[error("{}: {message}", path.display())]
    Unsupported { path: PathBuf, message: String },
    /// The output could not be written.
    #[error("{}: cannot write: {message}", path.display())]
    Output { path: PathBuf, message: String },
    /// A bug.
    #[error("internal error: {0}")]
    Internal(String),
}

impl Error {
    /// Invalid content in `path` (no JSON pointer).
    pub fn invalid(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            pointer: None,
            message: message.into(),
        }
    }

    /// Invalid content in glTF `path` at JSON `pointer` (e.g. `/accessors/3`).
    pub fn invalid_at(
        path: impl AsRef<Path>,
        pointer: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            pointer: Some(pointer.into()),
            message: message.into(),
        }
    }

    /// Unsupported feature in `path`.
    pub fn unsupported(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Unsupported {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// I/O failure reading `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// Failure writing `path`.
    pub fn output(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Output {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// The class of this error, which selects the exit code.
    #[must_use]
    pub fn class(&self) -> ErrorClass {
        match self {
            Error::Usage(_) => ErrorClass::Usage,
            Error::Io { .. } | Error::Invalid { .. } => ErrorClass::Input,
            Error::Unsupported { .. } => ErrorClass::Unsupported,
            Error::Output { .. } => ErrorClass::Output,
            Error::Internal(_) => ErrorClass::Internal,
        }
    }
}

/// Result with an shbake [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
