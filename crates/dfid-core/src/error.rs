//! The failures of the core, each a variant the bindings map to one Python exception class.

use std::fmt;

/// Every way a core routine can refuse its input or fail while running.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An array has the wrong length or its dimensions disagree with another.
    Shape(String),
    /// A scalar argument is out of its valid range (a step size ≤ 0, zero taps, ...).
    Parameter(String),
    /// An input holds NaN or infinity.
    NonFinite(String),
    /// An adaptive loop blew up: its weights or error left the finite range.
    Diverged(String),
    /// A linear system was singular or not positive definite.
    Singular(String),
    /// The caller asked the loop to stop (Ctrl-C reaches here through the bindings).
    Interrupted,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Shape(m)
            | Error::Parameter(m)
            | Error::NonFinite(m)
            | Error::Diverged(m)
            | Error::Singular(m) => f.write_str(m),
            Error::Interrupted => f.write_str("interrupted"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

/// Check that `len == expected`, naming the argument in the error.
pub(crate) fn check_len(name: &str, len: usize, expected: usize) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(Error::Shape(format!(
            "{name} has {len} elements but {expected} were expected"
        )))
    }
}

/// Check that every value is finite, naming the argument in the error.
pub(crate) fn check_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::NonFinite(format!(
            "{name} holds a non-finite value ({}) at flat index {i}",
            values[i]
        ))),
    }
}

/// How many samples a long loop runs between two polls of its interrupt callback.
pub const POLL_EVERY: usize = 4096;
