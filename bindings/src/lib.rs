//! `dfid._core`: numpy views in, arrays out, core errors raised as `dfid.exceptions` classes.
//!
//! No algorithm lives here. The Python layer (`python/dfid`) validates and converts every
//! argument (C-contiguous float64, shapes, finiteness) before calling in; the checks the core
//! repeats turn into the same exception classes if anything slips through.

// pyo3 extracts every argument by value; taking them by reference is not an option.
#![allow(clippy::needless_pass_by_value)]
// `|py| py.check_signals()` cannot be a method path: the closure is generic over 'py.
#![allow(clippy::redundant_closure_for_method_calls)]

use dfid_core::era::{self, Order};
use dfid_core::fir::FirBank;
use dfid_core::fxlms;
use dfid_core::lms::{self, Options, Variant};
use dfid_core::plant::{
    self, ContinuousStateSpace, DiscreteStateSpace, FeedbackChannel, LurePlant, Nonlinearity,
    Plant as CorePlant,
};
use dfid_core::pulse_train::PulseTrainFxLms;
use dfid_core::{cut, lstsq, rainflow, slew, srs, welch, Error};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

type Arr1<'py> = Bound<'py, PyArray1<f64>>;
type Arr2<'py> = Bound<'py, PyArray2<f64>>;
type Arr3<'py> = Bound<'py, PyArray3<f64>>;

pyo3::import_exception!(dfid.exceptions, ShapeError);
pyo3::import_exception!(dfid.exceptions, ParameterError);
pyo3::import_exception!(dfid.exceptions, NonFiniteError);
pyo3::import_exception!(dfid.exceptions, DivergenceError);
pyo3::import_exception!(dfid.exceptions, SingularError);

/// A core error as the Python exception of its kind.
struct CoreError(Error);

impl From<Error> for CoreError {
    fn from(e: Error) -> Self {
        Self(e)
    }
}

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> Self {
        match e.0 {
            Error::Shape(m) => ShapeError::new_err(m),
            Error::Parameter(m) => ParameterError::new_err(m),
            Error::NonFinite(m) => NonFiniteError::new_err(m),
            Error::Diverged(m) => DivergenceError::new_err(m),
            Error::Singular(m) => SingularError::new_err(m),
            Error::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"),
        }
    }
}

/// Run `f` with the GIL released, giving it an interrupt poll that runs Python's signal
/// handlers; a `KeyboardInterrupt` (or any error a handler raises) stops the loop and is
/// re-raised here.
fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&mut dyn FnMut() -> bool) -> Result<T, Error> + Send,
) -> PyResult<T> {
    let mut raised: Option<PyErr> = None;
    let result = py.detach(|| {
        let mut poll = || match Python::attach(|py| py.check_signals()) {
            Ok(()) => false,
            Err(e) => {
                raised = Some(e);
                true
            }
        };
        f(&mut poll)
    });
    match (result, raised) {
        (Err(Error::Interrupted), Some(e)) => Err(e),
        (r, _) => r.map_err(|e| CoreError(e).into()),
    }
}

fn slice<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    name: &str,
    a: &'a numpy::PyReadonlyArray<'_, T, D>,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| ShapeError::new_err(format!("{name} must be a C-contiguous array")))
}

fn matrix(py: Python<'_>, v: Vec<f64>, rows: usize, cols: usize) -> PyResult<Arr2<'_>> {
    PyArray1::from_vec(py, v).reshape([rows, cols])
}

/// Apply an `(N, M, Q)` FIR bank to `x` `(K, M)`: returns `(y (K, N), zf (Q - 1, M))`.
#[pyfunction]
#[pyo3(signature = (taps, x, zi=None))]
fn fir_apply<'py>(
    py: Python<'py>,
    taps: PyReadonlyArray3<'py, f64>,
    x: PyReadonlyArray2<'py, f64>,
    zi: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(Arr2<'py>, Arr2<'py>)> {
    let bank = bank_of(&taps)?;
    let (n, m, q) = (bank.n_outputs(), bank.n_inputs(), bank.n_taps());
    let xs = slice("x", &x)?;
    let zs = zi.as_ref().map(|z| slice("zi", z)).transpose()?;
    let k = x.shape()[0];
    let (y, zf) = detached(py, |poll| bank.apply(xs, zs, poll))?;
    Ok((matrix(py, y, k, n)?, matrix(py, zf, q - 1, m)?))
}

/// LMS identification: returns `(taps (N, M, Q), a-priori nee (passes, N), frozen-model
/// nee (passes, N) or None)`.
#[pyfunction]
#[pyo3(signature = (x, d, taps, mu, normalized, eps, leakage, passes, score_passes, initial=None))]
fn lms_identify<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    d: PyReadonlyArray2<'py, f64>,
    taps: usize,
    mu: f64,
    normalized: bool,
    eps: f64,
    leakage: f64,
    passes: usize,
    score_passes: bool,
    initial: Option<PyReadonlyArray3<'py, f64>>,
) -> PyResult<(Arr3<'py>, Arr2<'py>, Option<Arr2<'py>>)> {
    let (m, n) = (x.shape()[1], d.shape()[1]);
    let (xs, ds) = (slice("drive", &x)?, slice("response", &d)?);
    let init = initial.as_ref().map(|a| slice("initial", a)).transpose()?;
    let opts = Options {
        mu,
        variant: if normalized {
            Variant::Normalized { eps }
        } else {
            Variant::Plain
        },
        leakage,
        passes,
        score_passes,
    };
    let fit = detached(py, |poll| {
        lms::identify_from(xs, ds, m, n, taps, &opts, init, poll)
    })?;
    let model_nee = if score_passes {
        Some(matrix(py, fit.model_nee, passes, n)?)
    } else {
        None
    };
    Ok((
        PyArray1::from_vec(py, fit.taps).reshape([n, m, taps])?,
        matrix(py, fit.nee, passes, n)?,
        model_nee,
    ))
}

/// The eq 2.28 step bound `1 / (Q Σ_m power_m)` for drive `x` `(K, M)`.
#[pyfunction]
fn lms_step_bound(x: PyReadonlyArray2<'_, f64>, taps: usize) -> PyResult<f64> {
    Ok(lms::step_bound(slice("drive", &x)?, x.shape()[1], taps).map_err(CoreError)?)
}

/// Least-squares FIR fit, its factorization on `workers` threads: returns taps `(N, M, Q)`.
#[pyfunction]
#[pyo3(signature = (x, d, taps, ridge, workers = 1))]
fn lstsq_fit<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    d: PyReadonlyArray2<'py, f64>,
    taps: usize,
    ridge: f64,
    workers: usize,
) -> PyResult<Arr3<'py>> {
    let (m, n) = (x.shape()[1], d.shape()[1]);
    let (xs, ds) = (slice("drive", &x)?, slice("response", &d)?);
    let h = detached(py, |poll| {
        lstsq::fit(xs, ds, m, n, taps, ridge, workers, poll)
    })?;
    PyArray1::from_vec(py, h).reshape([n, m, taps])
}

/// Least-squares FIR fit from lagged correlations `cxx (Q, M, M)`, `cdx (Q, N, M)` and the
/// record's last `Q - 1` drive rows `tail (Q - 1, M)`, its factorization on `workers`
/// threads: returns taps `(N, M, Q)`.
#[pyfunction]
#[pyo3(signature = (cxx, cdx, tail, ridge, workers = 1))]
fn lstsq_fit_correlated<'py>(
    py: Python<'py>,
    cxx: PyReadonlyArray3<'py, f64>,
    cdx: PyReadonlyArray3<'py, f64>,
    tail: PyReadonlyArray2<'py, f64>,
    ridge: f64,
    workers: usize,
) -> PyResult<Arr3<'py>> {
    let (q, n, m) = (cdx.shape()[0], cdx.shape()[1], cdx.shape()[2]);
    let (cs, ds, ts) = (
        slice("cxx", &cxx)?,
        slice("cdx", &cdx)?,
        slice("tail", &tail)?,
    );
    let h = detached(py, |poll| {
        lstsq::fit_correlated(cs, ds, ts, m, n, q, ridge, workers, poll)
    })?;
    PyArray1::from_vec(py, h).reshape([n, m, q])
}

/// Rainflow cycles of one channel `x (K,)`: returns `(ranges, counts)`.
#[pyfunction]
fn rainflow_count<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Arr1<'py>, Arr1<'py>)> {
    let xs = slice("signal", &x)?;
    let (r, n) = py.detach(|| rainflow::count(xs)).map_err(CoreError)?;
    Ok((PyArray1::from_vec(py, r), PyArray1::from_vec(py, n)))
}

/// SRS peaks of one channel `x (K,)` at `freqs (F,)` Hz: `(primary +, primary -,
/// residual +, residual -)`, each `(F,)`.
#[pyfunction]
fn srs_peaks<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    fs: f64,
    freqs: PyReadonlyArray1<'py, f64>,
    q: f64,
) -> PyResult<(Arr1<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>)> {
    let (xs, fr) = (slice("signal", &x)?, slice("freqs", &freqs)?);
    let p = py.detach(|| srs::peaks(xs, fs, fr, q)).map_err(CoreError)?;
    Ok((
        PyArray1::from_vec(py, p.primary_positive),
        PyArray1::from_vec(py, p.primary_negative),
        PyArray1::from_vec(py, p.residual_positive),
        PyArray1::from_vec(py, p.residual_negative),
    ))
}

/// Summed segment periodograms of the channels `first..last` of `x (K, C)`:
/// `(last - first, n / 2 + 1)` (see `dfid_core::welch::segment_power`).
#[pyfunction]
fn welch_power<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    window: PyReadonlyArray1<'py, f64>,
    step: usize,
    first: usize,
    last: usize,
) -> PyResult<Arr2<'py>> {
    let channels = x.shape()[1];
    let (xs, w) = (slice("x", &x)?, slice("window", &window)?);
    let p = py
        .detach(|| welch::segment_power(xs, channels, w, step, first, last))
        .map_err(CoreError)?;
    matrix(py, p, last - first, w.len() / 2 + 1)
}

/// `Σ n S^m` over the rainflow cycles of one channel `x (K,)`.
#[pyfunction]
fn rainflow_damage(py: Python<'_>, x: PyReadonlyArray1<'_, f64>, exponent: f64) -> PyResult<f64> {
    let xs = slice("signal", &x)?;
    Ok(py
        .detach(|| rainflow::pseudo_damage(xs, exponent))
        .map_err(CoreError)?)
}

/// The pseudo-damage of one channel `x (K,)` per window of `window` samples and per
/// exponent: `(windows, exponents)` (see `dfid_core::rainflow::window_damage`).
#[pyfunction]
fn rainflow_window_damage<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    exponents: PyReadonlyArray1<'py, f64>,
    window: usize,
) -> PyResult<Arr2<'py>> {
    let (xs, ms) = (slice("signal", &x)?, slice("exponents", &exponents)?);
    let d = py
        .detach(|| rainflow::window_damage(xs, ms, window))
        .map_err(CoreError)?;
    let windows = d.len() / ms.len();
    matrix(py, d, windows, ms.len())
}

/// The windows to keep, `(windows,)` bool, of the cheapest cut of `cost (windows,)` with a
/// gap of at least `min_gap` windows costing `gap_cost` (see `dfid_core::cut::cheapest_cut`).
#[pyfunction]
fn cheapest_cut<'py>(
    py: Python<'py>,
    cost: PyReadonlyArray1<'py, f64>,
    must: PyReadonlyArray1<'py, bool>,
    min_gap: usize,
    gap_cost: f64,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let (c, m) = (slice("cost", &cost)?, slice("must", &must)?);
    let keep = py
        .detach(|| cut::cheapest_cut(c, m, min_gap, gap_cost))
        .map_err(CoreError)?;
    Ok(PyArray1::from_vec(py, keep))
}

/// The drive nearest to `u (K, C)` within `lo (C,) ≤ u ≤ hi (C,)` and `|Δu| ≤ steps (C,)`.
#[pyfunction]
fn nearest_within<'py>(
    py: Python<'py>,
    u: PyReadonlyArray2<'py, f64>,
    lo: PyReadonlyArray1<'py, f64>,
    hi: PyReadonlyArray1<'py, f64>,
    steps: PyReadonlyArray1<'py, f64>,
) -> PyResult<Arr2<'py>> {
    let (k, c) = (u.shape()[0], u.shape()[1]);
    let mut v = slice("drive", &u)?.to_vec();
    let (lo, hi) = (slice("lo", &lo)?, slice("hi", &hi)?);
    let ss = slice("steps", &steps)?;
    detached(py, |poll| slew::nearest_within(&mut v, lo, hi, ss, poll))?;
    matrix(py, v, k, c)
}

fn bank_of(taps: &PyReadonlyArray3<'_, f64>) -> PyResult<FirBank> {
    let [n, m, q] = [taps.shape()[0], taps.shape()[1], taps.shape()[2]];
    Ok(FirBank::new(slice("taps", taps)?, n, m, q).map_err(CoreError)?)
}

/// One literal PT-Fx-LMS pass (eq 4.10): returns the updated drive `(K, M)`.
#[pyfunction]
fn pt_batch_pass<'py>(
    py: Python<'py>,
    taps: PyReadonlyArray3<'py, f64>,
    mu: PyReadonlyArray2<'py, f64>,
    drive: PyReadonlyArray2<'py, f64>,
    error: PyReadonlyArray2<'py, f64>,
    wrap: bool,
) -> PyResult<Arr2<'py>> {
    let bank = bank_of(&taps)?;
    let (mus, es) = (slice("mu", &mu)?, slice("error", &error)?);
    let mut w = slice("drive", &drive)?.to_vec();
    let (k, m) = (drive.shape()[0], drive.shape()[1]);
    detached(py, |poll| {
        PulseTrainFxLms::new(&bank, mus, wrap)?.batch_pass(&mut w, es, poll)
    })?;
    matrix(py, w, k, m)
}

/// One online PT-Fx-LMS pass with `plant` stepped inside: returns `(drive, response)`.
#[pyfunction]
fn pt_online_pass<'py>(
    py: Python<'py>,
    plant: &mut PyPlant,
    taps: PyReadonlyArray3<'py, f64>,
    mu: PyReadonlyArray2<'py, f64>,
    drive: PyReadonlyArray2<'py, f64>,
    target: PyReadonlyArray2<'py, f64>,
    wrap: bool,
) -> PyResult<(Arr2<'py>, Arr2<'py>)> {
    let bank = bank_of(&taps)?;
    let (mus, ds) = (slice("mu", &mu)?, slice("target", &target)?);
    let mut w = slice("drive", &drive)?.to_vec();
    let (k, m, n) = (drive.shape()[0], drive.shape()[1], bank.n_outputs());
    let inner = &mut plant.inner;
    let y = detached(py, |poll| {
        PulseTrainFxLms::new(&bank, mus, wrap)?.online_pass(inner.as_mut(), &mut w, ds, poll)
    })?;
    Ok((matrix(py, w, k, m)?, matrix(py, y, k, n)?))
}

/// Fx-LMS delayed inverse: returns `(taps (M, N, L), nee (passes, N))`.
#[pyfunction]
fn fxlms_inverse<'py>(
    py: Python<'py>,
    taps: PyReadonlyArray3<'py, f64>,
    reference: PyReadonlyArray2<'py, f64>,
    length: usize,
    delay: usize,
    mu: f64,
    passes: usize,
) -> PyResult<(Arr3<'py>, Arr2<'py>)> {
    let bank = bank_of(&taps)?;
    let rs = slice("reference", &reference)?;
    let inv = detached(py, |poll| {
        fxlms::inverse(&bank, rs, length, delay, mu, passes, poll)
    })?;
    let (n, m) = (bank.n_outputs(), bank.n_inputs());
    Ok((
        PyArray1::from_vec(py, inv.taps).reshape([m, n, length])?,
        matrix(py, inv.nee, passes, n)?,
    ))
}

type Realized<'py> = (Arr2<'py>, Arr2<'py>, Arr2<'py>, Arr2<'py>, Arr1<'py>);

/// ERA from Markov parameters `(N, M, L)`: returns `(A, B, C, D, singular_values)`.
#[pyfunction]
#[pyo3(signature = (markov, rows, cols, order=None, tol=1e-8))]
fn era_realize<'py>(
    py: Python<'py>,
    markov: PyReadonlyArray3<'py, f64>,
    rows: usize,
    cols: usize,
    order: Option<usize>,
    tol: f64,
) -> PyResult<Realized<'py>> {
    let [n, m, l] = [markov.shape()[0], markov.shape()[1], markov.shape()[2]];
    let ys = slice("markov", &markov)?;
    let order = order.map_or(Order::Tolerance(tol), Order::Fixed);
    let r = py
        .detach(|| era::realize(ys, n, m, l, rows, cols, order))
        .map_err(CoreError)?;
    let p = r.order;
    Ok((
        matrix(py, r.a, p, p)?,
        matrix(py, r.b, p, m)?,
        matrix(py, r.c, n, p)?,
        matrix(py, r.d, n, m)?,
        PyArray1::from_vec(py, r.singular_values),
    ))
}

/// One feedback channel as the Python layer passes it: `(kind, params, state_weights,
/// input_weights, state_injection, output_injection)`.
type ChannelSpec = (String, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn nonlinearity(kind: &str, p: Vec<f64>) -> PyResult<Nonlinearity> {
    let pair = |p: &[f64]| -> PyResult<(f64, f64)> {
        match p {
            [lo, hi] => Ok((*lo, *hi)),
            _ => Err(ShapeError::new_err(format!("{kind} takes (lower, upper)"))),
        }
    };
    match kind {
        "polynomial" => Ok(Nonlinearity::Polynomial(p)),
        "piecewise_linear" => {
            // [value_at_first, breakpoints..., slopes...]: p = 1 + B + (B + 1).
            if p.len() < 4 || p.len() % 2 != 0 {
                return Err(ShapeError::new_err(
                    "piecewise_linear takes value_at_first, B breakpoints and B + 1 slopes",
                ));
            }
            let b = (p.len() - 2) / 2;
            Ok(Nonlinearity::PiecewiseLinear {
                value_at_first: p[0],
                breakpoints: p[1..=b].to_vec(),
                slopes: p[b + 1..].to_vec(),
            })
        }
        "saturation" => pair(&p).map(|(lower, upper)| Nonlinearity::Saturation { lower, upper }),
        "dead_zone" => pair(&p).map(|(lower, upper)| Nonlinearity::DeadZone { lower, upper }),
        other => Err(ParameterError::new_err(format!(
            "unknown nonlinearity {other:?}; use polynomial, piecewise_linear, saturation or dead_zone"
        ))),
    }
}

/// A simulated plant stepped in Rust (see `dfid.plants` for the Python face).
#[pyclass(name = "Plant", module = "dfid._core")]
struct PyPlant {
    inner: Box<dyn CorePlant>,
}

fn abcd<'a>(
    a: &'a PyReadonlyArray2<'_, f64>,
    b: &'a PyReadonlyArray2<'_, f64>,
    c: &'a PyReadonlyArray2<'_, f64>,
    d: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<([&'a [f64]; 4], [usize; 3])> {
    let dims = [a.shape()[0], b.shape()[1], c.shape()[0]];
    Ok((
        [
            slice("A", a)?,
            slice("B", b)?,
            slice("C", c)?,
            slice("D", d)?,
        ],
        dims,
    ))
}

#[pymethods]
impl PyPlant {
    /// Continuous-time linear plant integrated by RK4 with `substeps` per sample of `dt` s.
    #[staticmethod]
    fn continuous(
        a: PyReadonlyArray2<'_, f64>,
        b: PyReadonlyArray2<'_, f64>,
        c: PyReadonlyArray2<'_, f64>,
        d: PyReadonlyArray2<'_, f64>,
        dt: f64,
        substeps: usize,
    ) -> PyResult<Self> {
        let ([a, b, c, d], [ns, m, n]) = abcd(&a, &b, &c, &d)?;
        let p = ContinuousStateSpace::new(a, b, c, d, ns, m, n, dt, substeps).map_err(CoreError)?;
        Ok(Self { inner: Box::new(p) })
    }

    /// Lur'e plant: the continuous linear part closed through static nonlinear channels.
    #[staticmethod]
    fn lure(
        a: PyReadonlyArray2<'_, f64>,
        b: PyReadonlyArray2<'_, f64>,
        c: PyReadonlyArray2<'_, f64>,
        d: PyReadonlyArray2<'_, f64>,
        dt: f64,
        substeps: usize,
        channels: Vec<ChannelSpec>,
    ) -> PyResult<Self> {
        let ([a, b, c, d], [ns, m, n]) = abcd(&a, &b, &c, &d)?;
        let linear =
            ContinuousStateSpace::new(a, b, c, d, ns, m, n, dt, substeps).map_err(CoreError)?;
        let channels = channels
            .into_iter()
            .map(|(kind, params, sw, iw, si, oi)| {
                Ok(FeedbackChannel {
                    state_weights: sw,
                    input_weights: iw,
                    nonlinearity: nonlinearity(&kind, params)?,
                    state_injection: si,
                    output_injection: oi,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let p = LurePlant::new(linear, channels).map_err(CoreError)?;
        Ok(Self { inner: Box::new(p) })
    }

    /// Discrete-time linear plant `x[k+1] = A x[k] + B u[k]`, `y[k] = C x[k] + D u[k]`.
    #[staticmethod]
    fn discrete(
        a: PyReadonlyArray2<'_, f64>,
        b: PyReadonlyArray2<'_, f64>,
        c: PyReadonlyArray2<'_, f64>,
        d: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Self> {
        let ([a, b, c, d], [ns, m, n]) = abcd(&a, &b, &c, &d)?;
        let p = DiscreteStateSpace::new(a, b, c, d, ns, m, n).map_err(CoreError)?;
        Ok(Self { inner: Box::new(p) })
    }

    #[getter]
    fn n_inputs(&self) -> usize {
        self.inner.n_inputs()
    }
    #[getter]
    fn n_outputs(&self) -> usize {
        self.inner.n_outputs()
    }
    #[getter]
    fn n_states(&self) -> usize {
        self.inner.n_states()
    }
    #[getter]
    fn get_state<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        PyArray1::from_slice(py, self.inner.state())
    }
    #[setter]
    fn set_state(&mut self, x: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        Ok(self
            .inner
            .set_state(slice("state", &x)?)
            .map_err(CoreError)?)
    }

    /// Return to rest.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// One sample: `u` `(M,)` in, `y` `(N,)` out.
    fn step<'py>(&mut self, py: Python<'py>, u: PyReadonlyArray1<'py, f64>) -> PyResult<Arr1<'py>> {
        let mut y = vec![0.0; self.inner.n_outputs()];
        self.inner
            .step(slice("u", &u)?, &mut y)
            .map_err(CoreError)?;
        Ok(PyArray1::from_vec(py, y))
    }

    /// Run `u` `(K, M)` from the current state: returns `y` `(K, N)`.
    fn simulate<'py>(
        &mut self,
        py: Python<'py>,
        u: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Arr2<'py>> {
        let us = slice("drive", &u)?;
        let (k, n) = (u.shape()[0], self.inner.n_outputs());
        let inner = &mut self.inner;
        let y = detached(py, |poll| plant::simulate(inner.as_mut(), us, poll))?;
        matrix(py, y, k, n)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fir_apply, m)?)?;
    m.add_function(wrap_pyfunction!(lms_identify, m)?)?;
    m.add_function(wrap_pyfunction!(lms_step_bound, m)?)?;
    m.add_function(wrap_pyfunction!(lstsq_fit, m)?)?;
    m.add_function(wrap_pyfunction!(lstsq_fit_correlated, m)?)?;
    m.add_function(wrap_pyfunction!(era_realize, m)?)?;
    m.add_function(wrap_pyfunction!(rainflow_count, m)?)?;
    m.add_function(wrap_pyfunction!(rainflow_damage, m)?)?;
    m.add_function(wrap_pyfunction!(rainflow_window_damage, m)?)?;
    m.add_function(wrap_pyfunction!(cheapest_cut, m)?)?;
    m.add_function(wrap_pyfunction!(srs_peaks, m)?)?;
    m.add_function(wrap_pyfunction!(welch_power, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_within, m)?)?;
    m.add_function(wrap_pyfunction!(fxlms_inverse, m)?)?;
    m.add_function(wrap_pyfunction!(pt_batch_pass, m)?)?;
    m.add_function(wrap_pyfunction!(pt_online_pass, m)?)?;
    m.add_class::<PyPlant>()?;
    Ok(())
}
