//! Simulated plants: what a rig looks like from the drive side.
//!
//! Output timing: `step(u)` returns `y[k] = C x[k] + D u[k]` (+ nonlinear output terms) at the
//! start of sample k, then advances the state over the sample with `u[k]` held (zero-order
//! hold). A plant with `D = 0` is therefore strictly proper: `u[k]` first shows in `y[k + 1]`.

pub mod lure;
pub mod nonlinearity;
pub mod state_space;

pub use lure::{FeedbackChannel, LurePlant};
pub use nonlinearity::Nonlinearity;
pub use state_space::{ContinuousStateSpace, DiscreteStateSpace};

use crate::error::{check_finite, check_len, Error, Result, POLL_EVERY};

/// A time-invariant plant stepped one sample at a time.
pub trait Plant: Send + Sync {
    fn n_inputs(&self) -> usize;
    fn n_outputs(&self) -> usize;
    fn n_states(&self) -> usize;
    /// The state, `(n_states,)`.
    fn state(&self) -> &[f64];
    /// Overwrite the state.
    fn set_state(&mut self, x: &[f64]) -> Result<()>;
    /// Return to rest (zero state).
    fn reset(&mut self);
    /// Write `y[k]` for input `u[k]` and advance one sample. No checks: see [`simulate`].
    fn step_unchecked(&mut self, u: &[f64], y: &mut [f64]);

    /// One checked step: `u` `(M,)` in, `y` `(N,)` out.
    fn step(&mut self, u: &[f64], y: &mut [f64]) -> Result<()> {
        check_len("u", u.len(), self.n_inputs())?;
        check_len("y", y.len(), self.n_outputs())?;
        check_finite("u", u)?;
        self.step_unchecked(u, y);
        if y.iter().any(|v| !v.is_finite()) || self.state().iter().any(|v| !v.is_finite()) {
            return Err(blew_up(0));
        }
        Ok(())
    }
}

/// Run `plant` over `u` `(K, M)` from its current state and return `y` `(K, N)`.
///
/// Fails with [`Error::Diverged`] if the state leaves the finite range, and with
/// [`Error::Interrupted`] when `interrupt` asks to stop (polled every few thousand samples).
pub fn simulate(
    plant: &mut dyn Plant,
    u: &[f64],
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Vec<f64>> {
    let (m, n) = (plant.n_inputs(), plant.n_outputs());
    if u.len() % m != 0 {
        return Err(Error::Shape(format!(
            "drive has {} values, not a whole number of rows of {m} inputs",
            u.len()
        )));
    }
    check_finite("drive", u)?;
    let k = u.len() / m;
    let mut y = vec![0.0; k * n];
    for (t, (uk, yk)) in u.chunks_exact(m).zip(y.chunks_exact_mut(n)).enumerate() {
        if t % POLL_EVERY == 0 && interrupt() {
            return Err(Error::Interrupted);
        }
        plant.step_unchecked(uk, yk);
        if !yk.iter().all(|v| v.is_finite()) {
            return Err(blew_up(t));
        }
    }
    if plant.state().iter().any(|v| !v.is_finite()) {
        return Err(blew_up(k));
    }
    Ok(y)
}

fn blew_up(sample: usize) -> Error {
    Error::Diverged(format!(
        "the plant's state left the finite range at sample {sample}: the drive is too large \
         for this plant or the integration needs more substeps"
    ))
}

/// Validate `(rows, cols)` matrix dimensions of a state-space quadruple.
pub(crate) fn check_abcd(
    a: &[f64],
    b: &[f64],
    c: &[f64],
    d: &[f64],
    n_states: usize,
    n_inputs: usize,
    n_outputs: usize,
) -> Result<()> {
    if n_inputs == 0 || n_outputs == 0 {
        return Err(Error::Shape(format!(
            "a plant needs at least one input and one output, got {n_inputs} and {n_outputs}"
        )));
    }
    check_len("A", a.len(), n_states * n_states)?;
    check_len("B", b.len(), n_states * n_inputs)?;
    check_len("C", c.len(), n_outputs * n_states)?;
    check_len("D", d.len(), n_outputs * n_inputs)?;
    for (name, v) in [("A", a), ("B", b), ("C", c), ("D", d)] {
        check_finite(name, v)?;
    }
    Ok(())
}

/// `out = mat (rows, cols) · v + add`, all row-major.
#[inline]
pub(crate) fn mat_vec_add(mat: &[f64], v: &[f64], add: &[f64], out: &mut [f64]) {
    let cols = v.len();
    for (r, o) in out.iter_mut().enumerate() {
        let row = &mat[r * cols..(r + 1) * cols];
        let mut acc = add[r];
        for (a, x) in row.iter().zip(v) {
            acc += a * x;
        }
        *o = acc;
    }
}

/// `out = mat (rows, cols) · v`.
#[inline]
pub(crate) fn mat_vec(mat: &[f64], v: &[f64], out: &mut [f64]) {
    let cols = v.len();
    for (r, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (a, x) in mat[r * cols..(r + 1) * cols].iter().zip(v) {
            acc += a * x;
        }
        *o = acc;
    }
}

/// `y = C x + D u`.
#[inline]
pub(crate) fn cx_plus_du(c: &[f64], x: &[f64], d: &[f64], u: &[f64], y: &mut [f64]) {
    let (n, m) = (x.len(), u.len());
    for (r, yr) in y.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (cv, xv) in c[r * n..(r + 1) * n].iter().zip(x) {
            acc += cv * xv;
        }
        for (dv, uv) in d[r * m..(r + 1) * m].iter().zip(u) {
            acc += dv * uv;
        }
        *yr = acc;
    }
}

/// `state = x` after checking its length and values.
pub(crate) fn overwrite_state(state: &mut [f64], x: &[f64]) -> Result<()> {
    check_len("state", x.len(), state.len())?;
    check_finite("state", x)?;
    state.copy_from_slice(x);
    Ok(())
}
