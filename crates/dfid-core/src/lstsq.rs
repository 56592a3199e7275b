//! Least-squares FIR fits: the non-adaptive reference identification.
//!
//! For output n the taps minimise `Σ_k (d[k, n] - Σ_m Σ_q h[n, m, q] x[k - q, m])²` with the
//! inputs zero before k = 0 (the "pre-windowed" covariance method). The normal equations
//! `R h = p` are built exactly: the `(MQ × MQ)` matrix from lagged correlations and an O(1)
//! update per entry, then solved by Cholesky (faer). `ridge > 0` adds, on each input's
//! block, `ridge` times that block's mean diagonal (the input's energy), so inputs in
//! different units are regularised alike, for drives that do not excite every direction.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

use crate::error::{check_finite, check_len, Error, Result, POLL_EVERY};

/// Fit `(N, M, Q)` taps to drive `x` `(K, M)` and response `d` `(K, N)`.
pub fn fit(
    x: &[f64],
    d: &[f64],
    m: usize,
    n: usize,
    q: usize,
    ridge: f64,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Vec<f64>> {
    if m == 0 || n == 0 || q == 0 {
        return Err(Error::Parameter(format!(
            "a least-squares fit needs M, N, Q ≥ 1, got M = {m}, N = {n}, Q = {q}"
        )));
    }
    if x.is_empty() || x.len() % m != 0 {
        return Err(Error::Shape(format!(
            "drive has {} values, not a non-empty whole number of rows of {m} inputs",
            x.len()
        )));
    }
    let k = x.len() / m;
    check_len("response", d.len(), k * n)?;
    check_finite("drive", x)?;
    check_finite("response", d)?;
    if !(ridge >= 0.0 && ridge.is_finite()) {
        return Err(Error::Parameter(format!("ridge must be ≥ 0, got {ridge}")));
    }
    if q > k {
        return Err(Error::Shape(format!(
            "{q} taps cannot be fitted from {k} samples; record more data or use fewer taps"
        )));
    }
    let col = |i: usize, t: usize| x[t * m + i];
    let size = m * q;
    let mut r = Mat::<f64>::zeros(size, size);
    for i in 0..m {
        for j in 0..m {
            // R[(i, a), (j, b)] = Σ_{t ≥ max(a, b)} x_i[t - a] x_j[t - b].
            // Along a diagonal b - a = s fixed, moving (a, b) → (a + 1, b + 1) drops one term.
            for s in 0..q {
                if interrupt() {
                    return Err(Error::Interrupted);
                }
                // Entries with b = a + s (s ≥ 0): start at a = 0, b = s.
                let mut acc: f64 = (s..k).map(|t| col(i, t) * col(j, t - s)).sum();
                for a in 0..q - s {
                    r[(i * q + a, j * q + a + s)] = acc;
                    let t_last = k - 1 - a - s; // index into x_j of the dropped term
                    acc -= col(i, t_last + s) * col(j, t_last);
                }
            }
        }
    }
    // The loops above fill each (i, j) block's upper triangle; its lower one is the
    // transpose of block (j, i)'s upper triangle.
    for i in 0..m {
        for j in 0..m {
            for a in 0..q {
                for b in 0..a {
                    r[(i * q + a, j * q + b)] = r[(j * q + b, i * q + a)];
                }
            }
        }
    }
    if (0..size).all(|i| r[(i, i)] == 0.0) {
        return Err(Error::Parameter(
            "the drive is all zeros: it excites nothing to identify".into(),
        ));
    }
    for i in 0..m {
        let block_mean = (0..q).map(|a| r[(i * q + a, i * q + a)]).sum::<f64>() / q as f64;
        for a in 0..q {
            r[(i * q + a, i * q + a)] += ridge * block_mean;
        }
    }
    let mut p = Mat::<f64>::zeros(size, n);
    for o in 0..n {
        for i in 0..m {
            for a in 0..q {
                if a % POLL_EVERY == 0 && interrupt() {
                    return Err(Error::Interrupted);
                }
                p[(i * q + a, o)] = (a..k).map(|t| d[t * n + o] * col(i, t - a)).sum();
            }
        }
    }
    let llt = r.llt(Side::Lower).map_err(|_| {
        Error::Singular(
            "the drive does not excite every tap (the normal equations are singular); \
             give ridge > 0, fewer taps, or a richer drive"
                .into(),
        )
    })?;
    let h = llt.solve(&p);
    let mut taps = vec![0.0; n * m * q];
    for o in 0..n {
        for i in 0..m {
            for a in 0..q {
                taps[(o * m + i) * q + a] = h[(i * q + a, o)];
            }
        }
    }
    if taps.iter().any(|v: &f64| !v.is_finite()) {
        return Err(Error::Singular(
            "the least-squares solution is not finite; give ridge > 0".into(),
        ));
    }
    Ok(taps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fir::FirBank;

    use crate::test_signals::uniform as noise;

    #[test]
    fn recovers_a_mimo_fir_exactly() {
        let (m, n, q, k) = (2, 3, 25, 2_000);
        let truth = noise(n * m * q, 3);
        let x = noise(k * m, 4);
        let d = FirBank::new(&truth, n, m, q)
            .unwrap()
            .apply(&x, None, &mut || false)
            .unwrap()
            .0;
        let taps = fit(&x, &d, m, n, q, 0.0, &mut || false).unwrap();
        for (a, b) in taps.iter().zip(&truth) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
    }

    #[test]
    fn a_drive_that_excites_nothing_is_refused() {
        let x = vec![0.0; 100];
        let d = noise(100, 1);
        assert!(fit(&x, &d, 1, 1, 5, 0.0, &mut || false).is_err());
        // Two identical inputs cannot be told apart without a ridge.
        let one = noise(300, 2);
        let x2: Vec<f64> = one.iter().flat_map(|v| [*v, *v]).collect();
        let d2 = noise(300, 5);
        assert!(matches!(
            fit(&x2, &d2, 2, 1, 4, 0.0, &mut || false),
            Err(Error::Singular(_))
        ));
        assert!(fit(&x2, &d2, 2, 1, 4, 1e-6, &mut || false).is_ok());
    }

    #[test]
    fn the_ridge_is_relative_to_each_input() {
        // Scaling one input by 1e4 (another unit) scales its taps by 1e-4 and nothing else.
        let (m, n, q, k) = (2, 1, 10, 3_000);
        let x = noise(k * m, 6);
        let d = noise(k * n, 7);
        let scaled: Vec<f64> = x.chunks(m).flat_map(|row| [row[0] * 1e4, row[1]]).collect();
        let a = fit(&x, &d, m, n, q, 1e-3, &mut || false).unwrap();
        let b = fit(&scaled, &d, m, n, q, 1e-3, &mut || false).unwrap();
        for t in 0..q {
            assert!((a[t] - b[t] * 1e4).abs() < 1e-9 * a[t].abs().max(1e-12));
            assert!((a[q + t] - b[q + t]).abs() < 1e-9 * a[q + t].abs().max(1e-12));
        }
    }
}
