//! LMS system identification (thesis 2.2.3, eq 2.25), SISO and MIMO.
//!
//! Each output is an adaptive linear combiner over the tap windows of all M inputs:
//! `ŷ[k] = Σ_m w_m · x_m[k..k-Q+1]`, `e[k] = d[k] - ŷ[k]`, and the weights move by
//! `w ← (1 - 2μγ) w + 2μ e[k] x[k]` (γ the leakage). The normalized variant divides the
//! step by `max(ε, ‖x[k]‖²)`, the energy of the whole regressor floored at ε. Inputs are zero
//! before k = 0.

use crate::error::{check_finite, check_len, zeros, Error, Result, POLL_EVERY};
use crate::fir::extended_columns;
use crate::kernels::{dot, update_then_dot, AlignedRows};

/// Error energy above this multiple of the target energy within one pass means divergence.
const DIVERGED_NEE: f64 = 1e6;

/// How the step is scaled at each sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variant {
    /// `2μ e x` (eq 2.25); stable for `0 < μ < 1 / λmax(R)`.
    Plain,
    /// `2μ e x / max(ε, ‖x‖²)`; stable for `0 < μ < 1`.
    Normalized { eps: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    pub mu: f64,
    pub variant: Variant,
    /// Leakage γ ≥ 0: the weights shrink by `2μγ` per sample (0 for plain LMS).
    pub leakage: f64,
    /// Passes over the record; the weights carry from one pass to the next.
    pub passes: usize,
    /// Also score the frozen weights after every pass (one more filtering per pass).
    pub score_passes: bool,
}

/// The identified bank and how well each pass fitted.
#[derive(Debug, Clone)]
pub struct Fit {
    /// `(N, M, Q)` taps, row-major.
    pub taps: Vec<f64>,
    /// `(passes, N)`: NEE (eq 2.51) of the a-priori model output during each pass.
    pub nee: Vec<f64>,
    /// `(passes, N)`: NEE of the model frozen at the end of each pass, run over the whole
    /// record from rest; empty unless `score_passes`.
    pub model_nee: Vec<f64>,
}

/// The eq 2.28 bound on μ for a plain LMS over these inputs: `1 / (Q Σ_m power_m)`,
/// with power the mean square of each input column of `x` `(K, M)`.
pub fn step_bound(x: &[f64], m: usize, q: usize) -> Result<f64> {
    if m == 0 || q == 0 || x.is_empty() || x.len() % m != 0 {
        return Err(Error::Shape(
            "step_bound needs a non-empty (K, M) input and Q > 0".into(),
        ));
    }
    let k = x.len() / m;
    let power: f64 = x.iter().map(|v| v * v).sum::<f64>() / k as f64;
    if power == 0.0 {
        return Err(Error::Parameter(
            "the drive is all zeros: it excites nothing to identify".into(),
        ));
    }
    Ok(1.0 / (q as f64 * power))
}

/// Identify an `(N, M, Q)` FIR bank from drive `x` `(K, M)` and response `d` `(K, N)`.
pub fn identify(
    x: &[f64],
    d: &[f64],
    m: usize,
    n: usize,
    q: usize,
    opts: &Options,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Fit> {
    identify_from(x, d, m, n, q, opts, None, interrupt)
}

/// [`identify`] with the weights starting at `initial` `(N, M, Q)` instead of zero: passes
/// run one call at a time give the same taps as one call with all of them.
#[allow(clippy::too_many_arguments)]
pub fn identify_from(
    x: &[f64],
    d: &[f64],
    m: usize,
    n: usize,
    q: usize,
    opts: &Options,
    initial: Option<&[f64]>,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Fit> {
    validate(x, d, m, n, q, opts)?;
    if let Some(init) = initial {
        if init.len() != n * m * q {
            return Err(Error::Shape(format!(
                "initial taps hold {} values, not N·M·Q = {}",
                init.len(),
                n * m * q
            )));
        }
    }
    let k = x.len() / m;
    // Allocated first: it refuses a size whose width would overflow.
    let ext = extended_columns(x, k, m, q, None)?;
    let width = k + q - 1;
    let mut taps = zeros(&[n, m, q], "the LMS taps")?;
    let mut nee = zeros(&[opts.passes, n], "the NEE history of every pass")?;
    let scored = if opts.score_passes { opts.passes } else { 0 };
    let mut model_nee = zeros(&[scored, n], "the frozen models' NEE history")?;
    let (normalized, eps) = match opts.variant {
        Variant::Plain => (false, 0.0),
        Variant::Normalized { eps } => (true, eps),
    };
    let step = Step {
        mu: opts.mu,
        leakage: opts.leakage,
        normalized,
        eps,
    };
    for o in 0..n {
        // Weights for output o, one row per input, reversed so they line up with `window(i, t)`.
        let w = &mut AlignedRows::zeros(m, q);
        if let Some(init) = initial {
            for i in 0..m {
                let row = w.row_mut(i);
                row.copy_from_slice(&init[(o * m + i) * q..(o * m + i + 1) * q]);
                row.reverse();
            }
        }
        let block = Block {
            ext: &ext,
            width,
            q,
            m,
            d,
            n,
            o,
        };
        let target: f64 = (0..k).map(|t| d[t * n + o] * d[t * n + o]).sum();
        let too_much = DIVERGED_NEE * target.max(f64::MIN_POSITIVE);
        for pass in 0..opts.passes {
            let mut run = Running {
                yhat: (0..m).map(|i| dot(w.row(i), block.window(i, 0))).sum(),
                energy: 0.0,
                norm2: 0.0,
            };
            for t0 in (0..k).step_by(POLL_EVERY) {
                if interrupt() {
                    return Err(Error::Interrupted);
                }
                if run.energy > too_much {
                    return Err(diverged(o, pass, t0, opts.mu));
                }
                // Recomputed at every block so the running sum cannot drift.
                run.norm2 = (0..m)
                    .map(|i| dot(block.window(i, t0), block.window(i, t0)))
                    .sum();
                let t1 = (t0 + POLL_EVERY).min(k);
                let bad = block.adapt(w, t0, t1, &mut run, step);
                if let Some(t) = bad {
                    return Err(diverged(o, pass, t, opts.mu));
                }
            }
            if !run.energy.is_finite() || run.energy > too_much {
                return Err(diverged(o, pass, k, opts.mu));
            }
            nee[pass * n + o] = ratio(run.energy, target);
            if opts.score_passes {
                let mut frozen = 0.0;
                for t0 in (0..k).step_by(POLL_EVERY) {
                    if interrupt() {
                        return Err(Error::Interrupted);
                    }
                    let t1 = (t0 + POLL_EVERY).min(k);
                    frozen += block.frozen_energy(w, t0, t1);
                }
                model_nee[pass * n + o] = ratio(frozen, target);
            }
        }
        for i in 0..m {
            let path = &mut taps[(o * m + i) * q..(o * m + i + 1) * q];
            path.copy_from_slice(w.row(i));
            path.reverse();
        }
    }
    if taps.iter().any(|v| !v.is_finite()) {
        return Err(Error::Diverged(
            "LMS weights left the finite range; reduce mu".into(),
        ));
    }
    Ok(Fit {
        taps,
        nee,
        model_nee,
    })
}

/// The step rule of one identification, fixed for all samples.
#[derive(Clone, Copy)]
struct Step {
    mu: f64,
    leakage: f64,
    normalized: bool,
    eps: f64,
}

/// What one pass carries from sample to sample.
struct Running {
    /// The a-priori output for the next sample.
    yhat: f64,
    /// `Σ e²` so far in this pass.
    energy: f64,
    /// `‖x[t]‖²` over every input's window (normalized LMS).
    norm2: f64,
}

/// The data one output's adaptation reads: the windowed drive and that output's target.
#[derive(Clone, Copy)]
struct Block<'a> {
    ext: &'a [f64],
    width: usize,
    q: usize,
    m: usize,
    d: &'a [f64],
    n: usize,
    o: usize,
}

impl Block<'_> {
    fn window(&self, i: usize, t: usize) -> &[f64] {
        &self.ext[i * self.width + t..i * self.width + t + self.q]
    }

    /// Adapt `w` over samples `t0..t1`; the sample where the error left the finite range.
    fn adapt(
        &self,
        w: &mut AlignedRows,
        t0: usize,
        t1: usize,
        run: &mut Running,
        step: Step,
    ) -> Option<usize> {
        let (q, k) = (self.q, self.d.len() / self.n);
        for t in t0..t1 {
            if step.normalized && t > t0 {
                for i in 0..self.m {
                    let old = self.ext[i * self.width + t - 1];
                    let new = self.ext[i * self.width + t + q - 1];
                    run.norm2 += new * new - old * old;
                }
            }
            let e = self.d[t * self.n + self.o] - run.yhat;
            if !e.is_finite() {
                return Some(t);
            }
            run.energy += e * e;
            let gain = if step.normalized {
                2.0 * step.mu / step.eps.max(run.norm2)
            } else {
                2.0 * step.mu
            };
            let scale = 1.0 - gain * step.leakage;
            let alpha = gain * e;
            run.yhat = 0.0;
            for i in 0..self.m {
                let wi = w.row_mut(i);
                // Fused: this sample's update and the next sample's output in one sweep.
                let next = if t + 1 < k { t + 1 } else { t };
                let y = update_then_dot(scale, alpha, self.window(i, t), wi, self.window(i, next));
                run.yhat += y;
            }
        }
        None
    }

    /// `Σ e²` of the frozen weights `w` over samples `t0..t1`.
    fn frozen_energy(&self, w: &AlignedRows, t0: usize, t1: usize) -> f64 {
        let mut energy = 0.0;
        for t in t0..t1 {
            let y: f64 = (0..self.m).map(|i| dot(w.row(i), self.window(i, t))).sum();
            let e = self.d[t * self.n + self.o] - y;
            energy += e * e;
        }
        energy
    }
}

/// `e·e / d·d`, with a zero target giving 0 for a zero error and infinity otherwise.
pub fn ratio(error_energy: f64, target_energy: f64) -> f64 {
    if target_energy > 0.0 {
        error_energy / target_energy
    } else if error_energy == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

fn diverged(output: usize, pass: usize, sample: usize, mu: f64) -> Error {
    Error::Diverged(format!(
        "LMS diverged on output {output} in pass {pass} near sample {sample} with mu = {mu:e}; \
         reduce mu (the eq 2.28 bound is 1 / (Q * total input power))"
    ))
}

fn validate(x: &[f64], d: &[f64], m: usize, n: usize, q: usize, opts: &Options) -> Result<()> {
    if m == 0 || n == 0 || q == 0 {
        return Err(Error::Parameter(format!(
            "LMS needs at least one input, output and tap, got M = {m}, N = {n}, Q = {q}"
        )));
    }
    if x.is_empty() || x.len() % m != 0 {
        return Err(Error::Shape(format!(
            "drive has {} values, not a non-empty whole number of rows of {m} inputs",
            x.len()
        )));
    }
    check_len("response", d.len(), x.len() / m * n)?;
    check_finite("drive", x)?;
    check_finite("response", d)?;
    if !(opts.mu > 0.0 && opts.mu.is_finite()) {
        return Err(Error::Parameter(format!(
            "mu must be positive and finite, got {}",
            opts.mu
        )));
    }
    if !(opts.leakage >= 0.0 && opts.leakage.is_finite()) {
        return Err(Error::Parameter(format!(
            "leakage must be ≥ 0, got {}",
            opts.leakage
        )));
    }
    if let Variant::Normalized { eps } = opts.variant {
        if !(eps >= 0.0 && eps.is_finite()) {
            return Err(Error::Parameter(format!("eps must be ≥ 0, got {eps}")));
        }
    }
    if opts.passes == 0 {
        return Err(Error::Parameter("passes must be at least 1".into()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fir::FirBank;

    /// White noise of unit variance.
    fn noise(len: usize, seed: u64) -> Vec<f64> {
        crate::test_signals::uniform(len, seed)
            .into_iter()
            .map(|v| v * 3.464)
            .collect()
    }

    /// The literal per-sample loop of eq 2.25, no fusion, no reversal: the spec.
    fn literal(x: &[f64], d: &[f64], m: usize, n: usize, q: usize, opts: &Options) -> Vec<f64> {
        let k = x.len() / m;
        let mut w = vec![0.0; n * m * q];
        let past = |i: usize, t: usize, j: usize| if t >= j { x[(t - j) * m + i] } else { 0.0 };
        for o in 0..n {
            for _ in 0..opts.passes {
                for t in 0..k {
                    let mut y = 0.0;
                    let mut norm2 = 0.0;
                    for i in 0..m {
                        for j in 0..q {
                            y += w[(o * m + i) * q + j] * past(i, t, j);
                            norm2 += past(i, t, j) * past(i, t, j);
                        }
                    }
                    let e = d[t * n + o] - y;
                    let step = match opts.variant {
                        Variant::Plain => 2.0 * opts.mu,
                        Variant::Normalized { eps } => 2.0 * opts.mu / eps.max(norm2),
                    };
                    for i in 0..m {
                        for j in 0..q {
                            let v = &mut w[(o * m + i) * q + j];
                            *v = (1.0 - step * opts.leakage) * *v + step * e * past(i, t, j);
                        }
                    }
                }
            }
        }
        w
    }

    fn plant_response(taps: &[f64], x: &[f64], n: usize, m: usize, q: usize) -> Vec<f64> {
        FirBank::new(taps, n, m, q)
            .unwrap()
            .apply(x, None, &mut || false)
            .unwrap()
            .0
    }

    #[test]
    fn fast_loop_equals_the_literal_update() {
        let (m, n, q, k) = (2, 3, 21, 700);
        let truth = noise(n * m * q, 7);
        let x = noise(k * m, 11);
        let d = plant_response(&truth, &x, n, m, q);
        let floors = [1e-3, 40.0]; // below every window's energy (about 42), and within its spread
        let normalized = floors.map(|eps| Variant::Normalized { eps });
        for variant in std::iter::once(Variant::Plain).chain(normalized) {
            let opts = Options {
                mu: 0.004,
                variant,
                leakage: 1e-3,
                passes: 2,
                score_passes: false,
            };
            let fit = identify(&x, &d, m, n, q, &opts, &mut || false).unwrap();
            let want = literal(&x, &d, m, n, q, &opts);
            let scale = want.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            for (a, b) in fit.taps.iter().zip(&want) {
                assert!((a - b).abs() <= 1e-11 * scale, "{variant:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn recovers_a_known_fir_from_white_noise() {
        let (m, n, q, k) = (1, 1, 32, 20_000);
        let truth = noise(q, 3);
        let x = noise(k, 5);
        let d = plant_response(&truth, &x, n, m, q);
        let mu = 0.5 * step_bound(&x, m, q).unwrap();
        let opts = Options {
            mu,
            variant: Variant::Plain,
            leakage: 0.0,
            passes: 3,
            score_passes: true,
        };
        let fit = identify(&x, &d, m, n, q, &opts, &mut || false).unwrap();
        let err: f64 = fit
            .taps
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        let norm: f64 = truth.iter().map(|v| v * v).sum();
        assert!(
            (err / norm).sqrt() < 1e-8,
            "relative error {}",
            (err / norm).sqrt()
        );
        assert!(fit.nee[2] < fit.nee[0]);
        // The frozen model of the last pass is as good as the fit itself.
        assert!(fit.model_nee[2] < 1e-15, "{}", fit.model_nee[2]);
    }

    #[test]
    fn a_step_too_large_raises_diverged() {
        let x = noise(5_000, 9);
        let d = plant_response(&noise(16, 1), &x, 1, 1, 16);
        let mu = 20.0 * step_bound(&x, 1, 16).unwrap();
        let opts = Options {
            mu,
            variant: Variant::Plain,
            leakage: 0.0,
            passes: 1,
            score_passes: false,
        };
        let err = identify(&x, &d, 1, 1, 16, &opts, &mut || false).unwrap_err();
        assert!(matches!(err, Error::Diverged(_)), "{err:?}");
    }

    #[test]
    fn rejects_bad_arguments() {
        let x = noise(100, 9);
        let d = noise(100, 8);
        let ok = Options {
            mu: 1e-3,
            variant: Variant::Plain,
            leakage: 0.0,
            passes: 1,
            score_passes: false,
        };
        let bad_mu = Options { mu: 0.0, ..ok };
        assert!(matches!(
            identify(&x, &d, 1, 1, 4, &bad_mu, &mut || false),
            Err(Error::Parameter(_))
        ));
        assert!(matches!(
            identify(&x, &d[..50], 1, 1, 4, &ok, &mut || false),
            Err(Error::Shape(_))
        ));
        let mut nan = x.clone();
        nan[3] = f64::NAN;
        assert!(matches!(
            identify(&nan, &d, 1, 1, 4, &ok, &mut || false),
            Err(Error::NonFinite(_))
        ));
        assert!(matches!(
            step_bound(&[0.0; 10], 1, 4),
            Err(Error::Parameter(_))
        ));
    }
}
