//! The library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong with user-provided input or numerics.
///
/// Every variant names *where* the problem is (a file, a line, a field, a
/// socket) so a command-line front end can print it as one clear line, and
/// carries that place as typed fields so a program can tell a dimension
/// mismatch from a matrix that is not positive definite. New variants may be
/// added in minor releases (`#[non_exhaustive]`): match with a `_` arm.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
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
    /// A socket or a thread of a network service failed (the guide server,
    /// its benchmark client).
    #[error("{endpoint}: {source}")]
    Network {
        /// What failed, e.g. `guide server socket 127.0.0.1:9870`.
        endpoint: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents are malformed at `location` (a line, a field).
    #[error("{path}: {location}: {message}")]
    Parse {
        /// The file involved.
        path: PathBuf,
        /// Where in the file.
        location: Location,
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
    /// Two pieces of data that must agree in size do not (an environment
    /// with the wrong number of values for a mapping, a weight vector of
    /// another ProMP shape).
    #[error("{what}: expected {expected} {unit}, got {found}")]
    Dimension {
        /// The data whose size is wrong (e.g. `env`).
        what: String,
        /// The size it must have.
        expected: usize,
        /// The size it has.
        found: usize,
        /// What is counted (`values`, `DoFs`, `weights`).
        unit: &'static str,
    },
    /// A matrix that must be symmetric positive definite is not (its
    /// Cholesky factorisation failed, with the documented jitter where the
    /// procedure adds one).
    #[error("numerical error: {matrix} is not positive definite{detail}")]
    NotPositiveDefinite {
        /// The matrix, e.g. `the GP matrix K + Sigma of 40 environments`.
        matrix: String,
        /// What was tried and what to change, from `" even with jitter"`
        /// on; empty when there is nothing to add.
        detail: String,
    },
    /// Another numerical procedure failed (an eigendecomposition, a
    /// non-finite result, a solver that did not converge).
    #[error("numerical error: {0}")]
    Numerical(String),
}

/// Where in a file a [`Error::Parse`] is.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Location {
    /// A line (1-based), with the column where known.
    Line {
        /// Line number, from 1.
        line: usize,
        /// Column, from 1, where known.
        column: Option<usize>,
    },
    /// A field or key, as it is written in the file (e.g. `field "mean"`,
    /// `dof_names[2]`, `objectives[0].weight`).
    Field(String),
}

impl Location {
    /// A line, from 1.
    pub fn line(line: usize) -> Self {
        Location::Line { line, column: None }
    }

    /// A field or key.
    pub fn field(name: impl Into<String>) -> Self {
        Location::Field(one_line(name.into()))
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::Line { line, column: None } => write!(f, "line {line}"),
            Location::Line {
                line,
                column: Some(c),
            } => write!(f, "line {line}, column {c}"),
            Location::Field(s) => f.write_str(s),
        }
    }
}

/// Reads `line N` and `line N, column C` as a line; anything else is a field.
impl From<String> for Location {
    fn from(s: String) -> Self {
        let s = one_line(s);
        let parsed = s.strip_prefix("line ").and_then(|rest| {
            let (l, c) = match rest.split_once(", column ") {
                Some((l, c)) => (l, Some(c.parse::<usize>().ok()?)),
                None => (rest, None),
            };
            Some(Location::Line {
                line: l.parse().ok()?,
                column: c,
            })
        });
        parsed.unwrap_or(Location::Field(s))
    }
}

impl From<&str> for Location {
    fn from(s: &str) -> Self {
        Location::from(s.to_string())
    }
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
        location: impl Into<Location>,
        message: impl Into<String>,
    ) -> Self {
        Error::Parse {
            path: path.into(),
            location: location.into(),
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

    /// Shorthand for [`Error::Network`].
    pub fn network(endpoint: impl Into<String>, source: std::io::Error) -> Self {
        Error::Network {
            endpoint: one_line(endpoint.into()),
            source,
        }
    }

    /// Shorthand for [`Error::Dimension`].
    pub fn dimension(
        what: impl Into<String>,
        expected: usize,
        found: usize,
        unit: &'static str,
    ) -> Self {
        Error::Dimension {
            what: one_line(what.into()),
            expected,
            found,
            unit,
        }
    }

    /// Shorthand for [`Error::NotPositiveDefinite`] without detail.
    pub fn not_positive_definite(matrix: impl Into<String>) -> Self {
        Error::NotPositiveDefinite {
            matrix: one_line(matrix.into()),
            detail: String::new(),
        }
    }

    /// The message of a numerical failure without the `numerical error: `
    /// prefix (`None` for other errors).
    pub fn numerical_message(&self) -> Option<String> {
        self.is_numerical().then(|| {
            let s = self.to_string();
            s.strip_prefix("numerical error: ")
                .unwrap_or(&s)
                .to_string()
        })
    }

    /// Whether this is a numerical failure ([`Error::NotPositiveDefinite`]
    /// or [`Error::Numerical`]) rather than bad input.
    pub fn is_numerical(&self) -> bool {
        matches!(
            self,
            Error::Numerical(_) | Error::NotPositiveDefinite { .. }
        )
    }

    /// Prefix the location of a parse/invalid error with a file path.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            Error::Invalid { field, message } => Error::Parse {
                path: path.into(),
                location: Location::Field(format!("field \"{field}\"")),
                message,
            },
            other => other,
        }
    }
}

/// Check that every value is finite; `field` names the data in the error.
pub fn check_finite(field: &str, values: &[f64]) -> Result<()> {
    // A pass without early exit first (it vectorises): all finite is the
    // common case (`|v| < inf` is false for infinities and NaN).
    if values
        .chunks(16)
        .all(|c| c.iter().fold(true, |ok, v| ok & (v.abs() < f64::INFINITY)))
    {
        return Ok(());
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            field,
            format!("value {} at index {i} is not finite", values[i]),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_are_typed_and_print_as_written() {
        let cases = [
            ("line 12", Location::line(12)),
            (
                "line 3, column 17",
                Location::Line {
                    line: 3,
                    column: Some(17),
                },
            ),
            ("field \"mean\"", Location::Field("field \"mean\"".into())),
            ("dof_names[2]", Location::Field("dof_names[2]".into())),
            // Not a line number: kept as written.
            ("line x", Location::Field("line x".into())),
            ("line 4, column", Location::Field("line 4, column".into())),
        ];
        for (text, want) in cases {
            let got = Location::from(text);
            assert_eq!(got, want, "{text}");
            assert_eq!(got.to_string(), text);
        }
        let e = Error::parse("a.csv", "line 7", "bad\nvalue");
        assert!(matches!(
            &e,
            Error::Parse {
                location: Location::Line {
                    line: 7,
                    column: None
                },
                ..
            }
        ));
        assert_eq!(e.to_string(), "a.csv: line 7: bad\\nvalue");
    }

    #[test]
    fn typed_numerical_and_dimension_errors() {
        let e = Error::not_positive_definite("K: matrix");
        assert!(e.is_numerical());
        assert_eq!(
            e.to_string(),
            "numerical error: K: matrix is not positive definite"
        );
        assert_eq!(
            e.numerical_message().as_deref(),
            Some("K: matrix is not positive definite")
        );
        assert_eq!(Error::invalid("x", "y").numerical_message(), None);
        let d = Error::dimension("env", 4, 3, "values");
        assert!(!d.is_numerical());
        assert!(matches!(
            d,
            Error::Dimension {
                expected: 4,
                found: 3,
                ..
            }
        ));
        assert_eq!(d.to_string(), "env: expected 4 values, got 3");
        let n = Error::network(
            "guide server socket 127.0.0.1:1",
            std::io::Error::from(std::io::ErrorKind::AddrInUse),
        );
        assert!(n
            .to_string()
            .starts_with("guide server socket 127.0.0.1:1: "));
    }
}
