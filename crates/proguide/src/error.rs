//! The library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong with user-provided input or numerics.
///
/// Every variant names *where* the problem is (a file, a line, a field) so a
/// command-line front end can print it as one clear line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents are malformed. `location` is e.g. `line 12` or `field "mean"`.
    #[error("{path}: {location}: {message}")]
    Parse {
        /// The file involved.
        path: PathBuf,
        /// Where in the file (line, field).
        location: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter or a piece of data is invalid; `field` names it.
    #[error("{field}: {message}")]
    Invalid {
        /// The offending field or parameter (e.g. `basis.n`, `--iterations`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A numerical procedure failed (e.g. a matrix is not positive definite).
    #[error("numerical error: {0}")]
    Numerical(String),
}

/// `s` with line breaks escaped (`\n`, `\r`).
fn one_line(s: String) -> String {
    if s.contains(['\n', '\r']) {
        s.replace('\n', "\\n").replace('\r', "\\r")
    } else {
        s
    }
}

/// Result alias used throughout the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::Invalid`]. Line breaks (from echoed input) are
    /// escaped, so the error stays one line.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            field: one_line(field.into()),
            message: one_line(message.into()),
        }
    }

    /// Shorthand for [`Error::Parse`].
    pub fn parse(
        path: impl Into<PathBuf>,
        location: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Parse {
            path: path.into(),
            location: one_line(location.into()),
            message: one_line(message.into()),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// Prefix the location of a parse/invalid error with a file path.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            Error::Invalid { field, message } => Error::Parse {
                path: path.into(),
                location: format!("field \"{field}\""),
                message,
            },
            other => other,
        }
    }
}

/// Check that every value is finite; `field` names the data in the error.
pub fn check_finite(field: &str, values: &[f64]) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            field,
            format!("value {} at index {i} is not finite", values[i]),
        ));
    }
    Ok(())
}
