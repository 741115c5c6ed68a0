//! One error type for the whole crate.
//!
//! Every input error names the file, the place in it and what to do about it, because the
//! person reading it is a user with a scene file open, not a developer with a debugger.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, with enough context to fix it.
#[derive(Debug)]
pub enum Error {
    /// Bad input: a scene, heightmap or polyline that cannot be used as given.
    Input {
        /// The file at fault (empty when the input was built in code).
        file: PathBuf,
        /// Where in the file: a line, a key, a cell or a vertex.
        place: String,
        /// What is wrong.
        message: String,
        /// What the user can do about it.
        fix: String,
    },
    /// The operating system refused a read or a write.
    Io {
        /// The file being read or written.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The simulation left the range where the model holds (blow-up, NaN) and was stopped.
    Numerical(String),
}

impl Error {
    /// An input error; `place` and `fix` may be empty strings.
    pub fn input(
        file: impl AsRef<Path>,
        place: impl Into<String>,
        message: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Error::Input {
            file: file.as_ref().to_path_buf(),
            place: place.into(),
            message: message.into(),
            fix: fix.into(),
        }
    }

    /// Wraps an I/O error with the file it concerns.
    pub fn io(file: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            file: file.as_ref().to_path_buf(),
            source,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input {
                file,
                place,
                message,
                fix,
            } => {
                if file.as_os_str().is_empty() {
                    write!(f, "invalid input")?;
                } else {
                    write!(f, "{}", file.display())?;
                }
                if !place.is_empty() {
                    write!(f, ", {place}")?;
                }
                write!(f, ": {message}")?;
                if !fix.is_empty() {
                    write!(f, "\n  fix: {fix}")?;
                }
                Ok(())
            }
            Error::Io { file, source } => write!(f, "{}: {source}", file.display()),
            Error::Numerical(m) => write!(f, "numerical failure: {m}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// `path` made absolute through its folder, where that folder exists: the path a user can
/// check.
pub(crate) fn tried(path: &Path) -> PathBuf {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::canonicalize(dir)
        .map(|d| d.join(path.file_name().unwrap_or_default()))
        .unwrap_or_else(|_| path.to_path_buf())
}
