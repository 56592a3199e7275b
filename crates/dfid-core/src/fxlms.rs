//! Filtered-x LMS delayed inverse (thesis 2.3.2.2, eqs 2.34-2.36; MIMO 6.3).
//!
//! An `(M, N, L)` FIR bank W is adapted so that the model followed by it delays a reference
//! by Δ samples: with the filtered references `f_omn = ĝ_om * r_n`, the cascade output is
//! `y_o[k] = Σ_mn (W_mn * f_omn)[k]`, the error `ε_o[k] = r_o[k - Δ] - y_o[k]`, and every
//! weight moves by `W_mn[l] += μ Σ_o ε_o[k] f_omn[k - l]`.

use crate::error::{check_finite, check_len, with_capacity, zeros, Error, Result, POLL_EVERY};
use crate::fir::{extended_columns, FirBank};
use crate::kernels::{axpy, dot};

/// The adapted inverse and how it went.
#[derive(Debug, Clone)]
pub struct Inverse {
    /// `(M, N, L)` taps, row-major.
    pub taps: Vec<f64>,
    /// `(passes, N)`: NEE of the cascade output against the delayed reference, per pass.
    pub nee: Vec<f64>,
}

/// Adapt a delayed inverse of `model` `(N, M, Q)` on reference `r` `(K, N)`.
pub fn inverse(
    model: &FirBank,
    r: &[f64],
    l: usize,
    delay: usize,
    mu: f64,
    passes: usize,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Inverse> {
    let (n, m) = (model.n_outputs(), model.n_inputs());
    if l == 0 || passes == 0 {
        return Err(Error::Parameter(
            "the inverse needs at least one tap and one pass".into(),
        ));
    }
    if !(mu > 0.0 && mu.is_finite()) {
        return Err(Error::Parameter(format!(
            "mu must be positive and finite, got {mu}"
        )));
    }
    if r.is_empty() || r.len() % n != 0 {
        return Err(Error::Shape(format!(
            "reference has {} values, not a non-empty whole number of rows of {n} outputs",
            r.len()
        )));
    }
    check_finite("reference", r)?;
    let k = r.len() / n;
    if delay >= k {
        return Err(Error::Parameter(format!(
            "delay {delay} is not shorter than the {k}-sample reference"
        )));
    }
    // Filtered references: f[(o, m, n)] = ĝ_om * r_n, each K long, as windows of L taps.
    let mut filtered = with_capacity(&[n, m, n, k], "the filtered references")?;
    for o in 0..n {
        for i in 0..m {
            let path = single_path(model, o, i)?;
            for j in 0..n {
                let rj: Vec<f64> = (0..k).map(|t| r[t * n + j]).collect();
                let (y, _) = path.apply(&rj, None, interrupt)?;
                filtered.extend(y);
            }
        }
    }
    // Allocated first: it refuses a size whose width would overflow.
    let ext = extended_columns(&transpose(&filtered, n * m * n, k), k, n * m * n, l, None)?;
    let width = k + l - 1;
    let window = |o: usize, i: usize, j: usize, t: usize| {
        let c = (o * m + i) * n + j;
        &ext[c * width + t..c * width + t + l]
    };
    // Reversed weights per (m, n), aligned with the windows.
    let mut w = zeros(&[m, n, l], "the inverse's taps")?;
    let mut nee = zeros(&[passes, n], "the NEE history of every pass")?;
    let target: Vec<f64> = (0..n)
        .map(|o| (delay..k).map(|t| r[(t - delay) * n + o].powi(2)).sum())
        .collect();
    let mut eps = vec![0.0; n];
    for pass in 0..passes {
        let mut energy = vec![0.0; n];
        for t in 0..k {
            if t % POLL_EVERY == 0 && interrupt() {
                return Err(Error::Interrupted);
            }
            for o in 0..n {
                let mut acc = 0.0;
                for i in 0..m {
                    for j in 0..n {
                        acc += dot(&w[(i * n + j) * l..(i * n + j + 1) * l], window(o, i, j, t));
                    }
                }
                let want = if t >= delay {
                    r[(t - delay) * n + o]
                } else {
                    0.0
                };
                eps[o] = want - acc;
                if !eps[o].is_finite() {
                    return Err(Error::Diverged(format!(
                        "the Fx-LMS inverse diverged in pass {pass} at sample {t}; reduce mu"
                    )));
                }
                if t >= delay {
                    energy[o] += eps[o] * eps[o];
                }
            }
            for i in 0..m {
                for j in 0..n {
                    let wij = &mut w[(i * n + j) * l..(i * n + j + 1) * l];
                    for o in 0..n {
                        axpy(mu * eps[o], window(o, i, j, t), wij);
                    }
                }
            }
        }
        for o in 0..n {
            nee[pass * n + o] = crate::lms::ratio(energy[o], target[o]);
            if nee[pass * n + o] > 1e6 {
                return Err(Error::Diverged(format!(
                    "the Fx-LMS inverse diverged in pass {pass}; reduce mu"
                )));
            }
        }
    }
    let mut taps = vec![0.0; m * n * l];
    for (dst, src) in taps.chunks_exact_mut(l).zip(w.chunks_exact(l)) {
        dst.copy_from_slice(src);
        dst.reverse();
    }
    Ok(Inverse { taps, nee })
}

fn single_path(model: &FirBank, o: usize, i: usize) -> Result<FirBank> {
    let taps = model.taps();
    let q = model.n_taps();
    let start = (o * model.n_inputs() + i) * q;
    FirBank::new(&taps[start..start + q], 1, 1, q)
}

/// `(rows, cols)` row-major → `(cols, rows)` row-major.
fn transpose(x: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    check_len("x", x.len(), rows * cols).expect("caller sized it");
    let mut out = vec![0.0; x.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = x[r * cols + c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverts_a_minimum_phase_fir_with_a_delay() {
        // ĝ = [1, 0.5]: its inverse Σ (-0.5)^l z^-l is short and causal.
        let model = FirBank::new(&[1.0, 0.5], 1, 1, 2).unwrap();
        let r = crate::test_signals::uniform(4000, 7);
        let inv = inverse(&model, &r, 24, 3, 0.05, 20, &mut || false).unwrap();
        // Cascade = δ at 3: w[l] = (-0.5)^(l-3) for l ≥ 3.
        for l in 3..12 {
            let want = (-0.5f64).powi(l as i32 - 3);
            assert!(
                (inv.taps[l] - want).abs() < 1e-3,
                "tap {l}: {} vs {want}",
                inv.taps[l]
            );
        }
        assert!(inv.nee[19] < inv.nee[0]);
    }

    #[test]
    fn refuses_a_step_that_blows_up() {
        let model = FirBank::new(&[1.0, 0.5], 1, 1, 2).unwrap();
        let r: Vec<f64> = (0..2000).map(|i| (f64::from(i) * 0.37).sin()).collect();
        assert!(matches!(
            inverse(&model, &r, 16, 2, 10.0, 3, &mut || false),
            Err(Error::Diverged(_))
        ));
    }
}
