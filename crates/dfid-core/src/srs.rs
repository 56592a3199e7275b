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
    let coef: Vec<_> = freqs.iter().map(|&f| coefficients(f, q, dt)).collect();
    let (mut y1, mut y2) = (vec![0.0; n], vec![0.0; n]);
    let mut out = Peaks {
        primary_positive: vec![0.0; n],
        primary_negative: vec![0.0; n],
        residual_positive: vec![0.0; n],
        residual_negative: vec![0.0; n],
    };
    let (mut x1, mut x2) = (0.0, 0.0);
    for &x0 in x {
        advance(&coef, [x0, x1, x2], &mut y1, &mut y2, |i, y| {
            out.primary_positive[i] = out.primary_positive[i].max(y);
            out.primary_negative[i] = out.primary_negative[i].min(y);
        });
        (x2, x1) = (x1, x0);
    }
    // Free vibration: each oscillator's peaks over its first damped period after the input
    // (the input continued by zeros), all stepped together for the longest period.
    let zeta = 0.5 / q;
    let periods: Vec<usize> = freqs
        .iter()
        .map(|f| (fs / (f * (1.0 - zeta * zeta).sqrt())).ceil() as usize + 2)
        .collect();
    let longest = periods.iter().copied().max().unwrap_or(0);
    let (mut hi, mut lo) = (vec![0.0f64; n], vec![0.0f64; n]);
    for k in 0..longest {
        advance(&coef, [0.0, x1, x2], &mut y1, &mut y2, |i, y| {
            if k < periods[i] {
                hi[i] = hi[i].max(y);
                lo[i] = lo[i].min(y);
            }
        });
        (x2, x1) = (x1, 0.0);
    }
    out.residual_positive = hi;
    out.residual_negative = lo;
    Ok(out)
}

/// One sample of every oscillator: inputs `[x[n], x[n-1], x[n-2]]`, `visit(i, y_i[n])`.
#[inline]
fn advance(
    coef: &[(f64, f64, f64, f64, f64)],
    [x0, x1, x2]: [f64; 3],
    y1: &mut [f64],
    y2: &mut [f64],
    mut visit: impl FnMut(usize, f64),
) {
    for (i, ((&(b0, b1, b2, a1, a2), p1), p2)) in coef.iter().zip(y1).zip(y2).enumerate() {
        let y = b0 * x0 + b1 * x1 + b2 * x2 - a1 * *p1 - a2 * *p2;
        *p2 = *p1;
        *p1 = y;
        visit(i, y);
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
