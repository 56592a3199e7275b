//! dfid-core: the per-sample loops and dense linear algebra behind `dfid`.
//!
//! Pure Rust, no Python: FIR banks with streaming state ([`fir`]), LMS identification
//! ([`lms`]), least-squares FIR fits ([`lstsq`]), the simulated plants of the thesis test
//! benches ([`plant`]), the eigensystem realization algorithm ([`era`]), rainflow counting
//! ([`rainflow`]) and the cheapest cut of a record's windows ([`cut`]), shock response
//! spectra ([`srs`]), Welch spectra ([`welch`]) and the nearest drive within amplitude and
//! rate limits ([`slew`]). Arrays are flat row-major slices; a time series is
//! `(K samples, channels)`.

pub mod cut;
pub mod era;
pub mod error;
pub mod fir;
pub mod fxlms;
pub mod kernels;
pub mod lms;
pub mod lstsq;
pub mod plant;
pub mod pulse_train;
pub mod rainflow;
pub mod slew;
pub mod srs;
#[cfg(test)]
mod test_signals;
pub mod welch;

pub use error::{Error, Result};
