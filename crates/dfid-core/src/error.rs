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

/// `len(dims)`-dimensional zeros, or a `Parameter` error naming `what` when the size
/// overflows or the allocator refuses it: a size from the caller never aborts the process.
pub(crate) fn zeros(dims: &[usize], what: &str) -> Result<Vec<f64>> {
    let mut v = with_capacity(dims, what)?;
    v.resize(v.capacity(), 0.0);
    Ok(v)
}

/// An empty vector with room for the product of `dims`, refused as [`zeros`] is.
pub(crate) fn with_capacity(dims: &[usize], what: &str) -> Result<Vec<f64>> {
    let refuse = |len: Option<usize>| {
        let size = len.map_or("more than the address space".to_string(), |n| {
            format!("{:.3} GiB", n as f64 * 8.0 / (1u64 << 30) as f64)
        });
        Error::Parameter(format!("cannot allocate {what} ({size})"))
    };
    let len = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|n| n.checked_mul(8).is_some())
        .ok_or_else(|| refuse(None))?;
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| refuse(Some(len)))?;
    Ok(v)
}

/// How many samples a long loop runs between two polls of its interrupt callback.
pub const POLL_EVERY: usize = 4096;
