//! Shock response spectra: the peak absolute acceleration of single-degree-of-freedom
//! oscillators driven at their base, by Smallwood's ramp-invariant recursive filter.
//!
//! D. O. Smallwood, "An improved recursive formula for calculating shock response
//! spectra", Shock and Vibration Bulletin 51 (1981), and ISO 18431-4: for natural frequency
//! `f_n`, damping `ζ = 1 / (2Q)` and sample interval `T`, with `ω_n = 2π f_n`,
//! `ω_d = ω_n √(1 - ζ²)`, `E = exp(-ζ ω_n T)`, `K = ω_d T`, `C = E cos K`, `S = E sin K`,
//! `S' = S / K`:
//!
//! `y[n] = (1 - S') x[n] + 2 (S' - C) x[n-1] + (E² - S') x[n-2] + 2C y[n-1] - E² y[n-2]`,
//!
//! exact for an input that is linear between samples.

use crate::error::{check_finite, Error, Result};

/// The recursion's coefficients `(b0, b1, b2, a1, a2)` for `y[n] = b·x - a1 y[n-1] - a2 y[n-2]`.
pub fn coefficients(f_n: f64, q: f64, dt: f64) -> (f64, f64, f64, f64, f64) {
    let zeta = 0.5 / q;
    let wn = 2.0 * std::f64::consts::PI * f_n;
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let e = (-zeta * wn * dt).exp();
    let k = wd * dt;
    let (c, s) = (e * k.cos(), e * k.sin());
    let sp = s / k;
    (1.0 - sp, 2.0 * (sp - c), e * e - sp, -2.0 * c, e * e)
}

/// Peaks of each oscillator's absolute acceleration, `(n_freqs,)` each.
#[derive(Debug, Clone, PartialEq)]
pub struct Peaks {
    /// Largest positive and most negative response while the input lasts.
    pub primary_positive: Vec<f64>,
    pub primary_negative: Vec<f64>,
    /// The same over the free vibration after it (the input continued by zeros for one
    /// period of the oscillator's damped frequency, where the residual peak lies).
    pub residual_positive: Vec<f64>,
    pub residual_negative: Vec<f64>,
}

/// The SRS peaks of one channel `x (K,)` sampled at `fs` Hz, for oscillators at `freqs`
/// (Hz, each in (0, fs/2)) with quality factor `q` (> 0.5). Every oscillator is stepped in
/// the same pass over `x`, so the cost is `K · n_freqs` multiply-adds, memory `O(n_freqs)`.
pub fn peaks(x: &[f64], fs: f64, freqs: &[f64], q: f64) -> Result<Peaks> {
    check_finite("signal", x)?;
    check_finite("freqs", freqs)?;
    if !(fs.is_finite() && fs > 0.0) {
        return Err(Error::Parameter(format!("fs must be > 0, got {fs}")));
    }
    if !(q.is_finite() && q > 0.5) {
        return Err(Error::Parameter(format!(
            "q must be > 0.5 (an underdamped oscillator), got {q}"
        )));
    }
    if let Some(f) = freqs.iter().find(|f| !(**f > 0.0 && **f < 0.5 * fs)) {
        return Err(Error::Parameter(format!(
            "SRS frequencies must be in (0, fs/2 = {}) Hz, got {f}",
            0.5 * fs
        )));
    }
    let dt = 1.0 / fs;
    let n = freqs.len();
    let zeta = 0.5 / q;
    // Free vibration: each oscillator's peaks over its first damped period after the input
    // (the input continued by zeros).
    let periods: Vec<usize> = freqs
        .iter()
        .map(|f| (fs / (f * (1.0 - zeta * zeta).sqrt())).ceil() as usize + 2)
        .collect();
    let mut out = Peaks {
        primary_positive: vec![0.0; n],
        primary_negative: vec![0.0; n],
        residual_positive: vec![0.0; n],
        residual_negative: vec![0.0; n],
    };
    for first in (0..n).step_by(LANES) {
        let lanes = LANES.min(n - first);
        let mut bank = Lanes::default();
        for (j, f) in freqs[first..first + lanes].iter().enumerate() {
            bank.set(j, coefficients(*f, q, dt));
        }
        bank.run(x);
        for j in 0..lanes {
            out.primary_positive[first + j] = bank.hi[j];
            out.primary_negative[first + j] = bank.lo[j];
        }
        let longest = periods[first..first + lanes]
            .iter()
            .copied()
            .max()
            .unwrap_or(0);
        let (hi, lo) = bank.residual(&periods[first..first + lanes], longest);
        out.residual_positive[first..first + lanes].copy_from_slice(&hi[..lanes]);
        out.residual_negative[first..first + lanes].copy_from_slice(&lo[..lanes]);
    }
    Ok(out)
}

/// Oscillators stepped side by side: independent recursions in fixed-width arrays, which
/// the compiler keeps in vector registers (one pass over the record per `LANES`
/// oscillators instead of a latency-bound chain each).
const LANES: usize = 8;

#[derive(Default)]
struct Lanes {
    b0: [f64; LANES],
    b1: [f64; LANES],
    b2: [f64; LANES],
    a1: [f64; LANES],
    a2: [f64; LANES],
    y1: [f64; LANES],
    y2: [f64; LANES],
    x1: f64,
    x2: f64,
    hi: [f64; LANES],
    lo: [f64; LANES],
}

impl Lanes {
    fn set(&mut self, j: usize, (b0, b1, b2, a1, a2): (f64, f64, f64, f64, f64)) {
        (self.b0[j], self.b1[j], self.b2[j], self.a1[j], self.a2[j]) = (b0, b1, b2, a1, a2);
    }

    /// One sample of every lane: `y[n] = b·x - a1 y[n-1] - a2 y[n-2]`.
    #[inline]
    fn step(&mut self, x0: f64) -> [f64; LANES] {
        let mut y = [0.0; LANES];
        for j in 0..LANES {
            y[j] = self.b0[j] * x0 + self.b1[j] * self.x1 + self.b2[j] * self.x2
                - self.a1[j] * self.y1[j]
                - self.a2[j] * self.y2[j];
        }
        self.y2 = self.y1;
        self.y1 = y;
        (self.x2, self.x1) = (self.x1, x0);
        y
    }

    /// The primary peaks over `x`, into `hi` and `lo`.
    fn run(&mut self, x: &[f64]) {
        for &x0 in x {
            let y = self.step(x0);
            for j in 0..LANES {
                self.hi[j] = if y[j] > self.hi[j] { y[j] } else { self.hi[j] };
                self.lo[j] = if y[j] < self.lo[j] { y[j] } else { self.lo[j] };
            }
        }
    }

    /// The residual peaks: lane `j` over its first `periods[j]` samples of zero input.
    fn residual(&mut self, periods: &[usize], longest: usize) -> ([f64; LANES], [f64; LANES]) {
        let (mut hi, mut lo) = ([0.0f64; LANES], [0.0f64; LANES]);
        for k in 0..longest {
            let y = self.step(0.0);
            for (j, p) in periods.iter().enumerate() {
                if k < *p {
                    hi[j] = hi[j].max(y[j]);
                    lo[j] = lo[j].min(y[j]);
                }
            }
        }
        (hi, lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_oscillator_follows_a_slow_input() {
        // Far above the input's frequency, the oscillator moves with its base: the peak
        // absolute acceleration is the input's peak.
        let fs = 10_000.0;
        let x: Vec<f64> = (0..20_000)
            .map(|k| (2.0 * std::f64::consts::PI * 5.0 * f64::from(k) / fs).sin())
            .collect();
        let p = peaks(&x, fs, &[2000.0], 10.0).unwrap();
        assert!((p.primary_positive[0] - 1.0).abs() < 1e-3, "{p:?}");
        assert!((p.primary_negative[0] + 1.0).abs() < 1e-3, "{p:?}");
    }

    #[test]
    fn resonance_amplifies_by_q() {
        let (fs, f) = (20_000.0, 100.0);
        let x: Vec<f64> = (0..200_000)
            .map(|k| (2.0 * std::f64::consts::PI * f * f64::from(k) / fs).sin())
            .collect();
        let p = peaks(&x, fs, &[f], 10.0).unwrap();
        // Absolute acceleration at resonance: √(1 + (2ζ)⁻²)·... = √(1 + Q²).
        let want = (1.0f64 + 100.0).sqrt();
        assert!((p.primary_positive[0] / want - 1.0).abs() < 2e-3, "{p:?}");
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(peaks(&[0.0; 10], 1000.0, &[600.0], 10.0).is_err());
        assert!(peaks(&[0.0; 10], 1000.0, &[100.0], 0.4).is_err());
        assert!(peaks(&[f64::NAN; 10], 1000.0, &[100.0], 10.0).is_err());
    }
}
