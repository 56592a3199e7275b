//! Least-squares FIR fits: the non-adaptive reference identification.
//!
//! For output n the taps minimise `Σ_k (d[k, n] - Σ_m Σ_q h[n, m, q] x[k - q, m])²` with the
//! inputs zero before k = 0 (the "pre-windowed" covariance method). The normal equations
//! `R h = p` are exact: `R[(i, a), (j, b)] = Σ_{t ≥ max(a, b)} x_i[t - a] x_j[t - b]` is the
//! lag-`(b - a)` correlation of the whole record less the products that fall past its end,
//! and `p[(i, a), n] = Σ_t d_n[t] x_i[t - a]` is a lagged correlation. [`fit`] sums the
//! correlations directly (the literal path); [`fit_correlated`] takes them from the caller
//! (block FFTs in the Python layer), and both assemble `R` the same way and factor it once,
//! in place, for every output. `ridge > 0` adds, on each input's block, `ridge` times that
//! block's mean diagonal (the input's energy), so inputs in different units are regularised
//! alike, for drives that do not excite every direction.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{self, LltParams, LltRegularization};
use faer::linalg::cholesky::llt::solve;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, Par, Spec};

use crate::error::{check_finite, check_len, Error, Result};

fn check_sizes(m: usize, n: usize, q: usize, ridge: f64) -> Result<()> {
    if m == 0 || n == 0 || q == 0 {
        return Err(Error::Parameter(format!(
            "a least-squares fit needs M, N, Q ≥ 1, got M = {m}, N = {n}, Q = {q}"
        )));
    }
    if !(ridge >= 0.0 && ridge.is_finite()) {
        return Err(Error::Parameter(format!("ridge must be ≥ 0, got {ridge}")));
    }
    let size = m
        .checked_mul(q)
        .filter(|s| s.checked_mul(*s).is_some_and(|e| e <= 1 << 31));
    if size.is_none() {
        return Err(Error::Parameter(format!(
            "{m} inputs × {q} taps make a normal matrix of ({m}·{q})² entries, more than \
             2³¹ (16 GiB); fit fewer taps or inputs at a time"
        )));
    }
    Ok(())
}

/// Fit `(N, M, Q)` taps to drive `x` `(K, M)` and response `d` `(K, N)`, summing every
/// correlation directly: `O(M (M + N) Q K)`. The factorization runs on `workers` threads.
pub fn fit(
    x: &[f64],
    d: &[f64],
    m: usize,
    n: usize,
    q: usize,
    ridge: f64,
    workers: usize,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Vec<f64>> {
    check_sizes(m, n, q, ridge)?;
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
    if q > k {
        return Err(Error::Shape(format!(
            "{q} taps cannot be fitted from {k} samples; record more data or use fewer taps"
        )));
    }
    // cxx[(s, i, j)] = Σ_t x_i[t] x_j[t - s], cdx[(s, o, i)] = Σ_t d_o[t] x_i[t - s].
    let mut cxx = vec![0.0; q * m * m];
    let mut cdx = vec![0.0; q * n * m];
    for s in 0..q {
        if interrupt() {
            return Err(Error::Interrupted);
        }
        for i in 0..m {
            for j in 0..m {
                cxx[(s * m + i) * m + j] = (s..k).map(|t| x[t * m + i] * x[(t - s) * m + j]).sum();
            }
            for o in 0..n {
                cdx[(s * n + o) * m + i] = (s..k).map(|t| d[t * n + o] * x[(t - s) * m + i]).sum();
            }
        }
    }
    let tail = &x[(k - (q - 1)) * m..];
    fit_correlated(&cxx, &cdx, tail, m, n, q, ridge, workers, interrupt)
}

/// Parts the factorization is split into, whatever the machine's cores or the `workers`
/// that run them: the same fit gives the same taps bit for bit however many threads it ran
/// on (a campaign's session replays its runs), and twice the speed on two.
const SOLVE_THREADS: usize = 2;

/// Fit `(N, M, Q)` taps from the lagged correlations of a record: `cxx` `(Q, M, M)` with
/// `cxx[s, i, j] = Σ_t x_i[t] x_j[t - s]`, `cdx` `(Q, N, M)` with `cdx[s, o, i] = Σ_t d_o[t]
/// x_i[t - s]`, and the record's last `Q - 1` drive rows `tail` `(Q - 1, M)`. The
/// factorization runs on `workers` threads (the taps do not depend on how many).
pub fn fit_correlated(
    cxx: &[f64],
    cdx: &[f64],
    tail: &[f64],
    m: usize,
    n: usize,
    q: usize,
    ridge: f64,
    workers: usize,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<Vec<f64>> {
    check_sizes(m, n, q, ridge)?;
    check_len("drive correlations", cxx.len(), q * m * m)?;
    check_len("response correlations", cdx.len(), q * n * m)?;
    check_len("drive tail", tail.len(), (q - 1) * m)?;
    check_finite("drive correlations", cxx)?;
    check_finite("response correlations", cdx)?;
    check_finite("drive tail", tail)?;
    let size = m * q;
    let mut store: Vec<f64> = Vec::new();
    store.try_reserve_exact(size * size).map_err(|_| {
        Error::Parameter(format!(
            "cannot allocate the {size} × {size} normal matrix ({} MiB)",
            size * size / (1 << 17)
        ))
    })?;
    store.resize(size * size, 0.0);
    let mut r = MatMut::from_column_major_slice_mut(&mut store, size, size);
    // tail row T - r is x[K - r]; `at(i, r)` = x_i[K - r] for r = 1..Q-1.
    let at = |i: usize, back: usize| tail[(q - 1 - back) * m + i];
    for i in 0..m {
        for j in 0..m {
            if interrupt() {
                return Err(Error::Interrupted);
            }
            // R[(i, a), (j, a + s)] = c_ij[s] - Σ_{r=1}^{a} x_i[K - r] x_j[K - r - s]:
            // along a diagonal each step down drops one more product past the record's end.
            for s in 0..q {
                let mut acc = cxx[(s * m + i) * m + j];
                for a in 0..q - s {
                    if a > 0 {
                        acc -= at(i, a) * at(j, a + s);
                    }
                    let v = acc;
                    r[(i * q + a, j * q + a + s)] = v;
                    r[(j * q + a + s, i * q + a)] = v;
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
                p[(i * q + a, o)] = cdx[(a * n + o) * m + i];
            }
        }
    }
    if interrupt() {
        return Err(Error::Interrupted);
    }
    let singular = || {
        Error::Singular(
            "the drive does not excite every tap (the normal equations are singular); \
             give ridge > 0, fewer taps, or a richer drive"
                .into(),
        )
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers.max(1))
        .build()
        .map_err(|e| Error::Parameter(format!("cannot start the solver's threads: {e}")))?;
    let par = Par::rayon(SOLVE_THREADS);
    blocked_cholesky(r.rb_mut(), &pool, par, interrupt)?
        .then_some(())
        .ok_or_else(singular)?;
    pool.install(|| solve::solve_in_place(r.rb(), p.as_mut(), par, MemStack::new(&mut [])));
    let mut taps = vec![0.0; n * m * q];
    for o in 0..n {
        for i in 0..m {
            for a in 0..q {
                taps[(o * m + i) * q + a] = p[(i * q + a, o)];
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

/// Columns of the normal matrix factored as one panel.
const PANEL: usize = 256;

/// Columns of the trailing matrix one update covers between two polls of the interrupt
/// callback (about 2·size·512·256 flops: tens of ms at the largest sizes).
const UPDATE_COLUMNS: usize = 512;

/// The Cholesky factor `L` of the symmetric positive definite `r` in place (its lower
/// triangle; the upper is left as it was), panel by panel, right-looking: factor the
/// diagonal block, solve the panel below it, update the trailing lower triangle a few
/// columns at a time, polling `interrupt` between them, so that a large factorization
/// stops within tens of milliseconds. Returns
/// `Ok(false)` when `r` is not positive definite.
fn blocked_cholesky(
    r: MatMut<'_, f64>,
    pool: &rayon::ThreadPool,
    par: Par,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<bool> {
    let size = r.nrows();
    let params = Spec::<LltParams, f64>::default();
    let mut buf = MemBuffer::new(factor::cholesky_in_place_scratch::<f64>(
        PANEL.min(size),
        par,
        params,
    ));
    let mut r = r;
    let mut j = 0;
    while j < size {
        let b = PANEL.min(size - j);
        let (_, _, _, trailing) = r.rb_mut().split_at_mut(j, j);
        let (mut a11, _, mut a21, mut a22) = trailing.split_at_mut(b, b);
        let factored = pool.install(|| {
            factor::cholesky_in_place(
                a11.rb_mut(),
                LltRegularization::default(),
                par,
                MemStack::new(&mut buf),
                params,
            )
            .is_ok()
        });
        if !factored {
            return Ok(false);
        }
        let below = size - j - b;
        if below > 0 {
            // A21 ← A21 L11⁻ᵀ.
            pool.install(|| {
                triangular_solve::solve_lower_triangular_in_place(
                    a11.rb(),
                    a21.rb_mut().transpose_mut(),
                    par,
                );
            });
            // A22 ← A22 - A21 A21ᵀ on its lower triangle, a few columns at a time.
            let mut c = 0;
            while c < below {
                if interrupt() {
                    return Err(Error::Interrupted);
                }
                let w = UPDATE_COLUMNS.min(below - c);
                let (_, _, _, lower) = a22.rb_mut().split_at_mut(c, c);
                let (diagonal, _, under, _) = lower.split_at_mut(w, w);
                let (rows, block) = (a21.rb().subrows(c, below - c), a21.rb().subrows(c, w));
                let (top, bottom) = rows.split_at_row(w);
                pool.install(|| {
                    triangular::matmul(
                        diagonal,
                        BlockStructure::TriangularLower,
                        Accum::Add,
                        top,
                        BlockStructure::Rectangular,
                        block.transpose(),
                        BlockStructure::Rectangular,
                        -1.0,
                        par,
                    );
                    faer::linalg::matmul::matmul(
                        under,
                        Accum::Add,
                        bottom,
                        block.transpose(),
                        -1.0,
                        par,
                    );
                });
                c += w;
            }
        }
        if interrupt() {
            return Err(Error::Interrupted);
        }
        j += b;
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fir::FirBank;
    use faer::MatRef;

    use crate::test_signals::uniform as noise;

    /// A symmetric positive definite `size × size` matrix: `G Gᵀ / size + I`.
    fn spd(size: usize) -> Mat<f64> {
        let g = noise(size * size, 11);
        let g = MatRef::from_column_major_slice(&g, size, size);
        let mut a = g * g.transpose() * (1.0 / size as f64);
        for i in 0..size {
            a[(i, i)] += 1.0;
        }
        a
    }

    fn one_pool() -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
    }

    #[test]
    fn the_blocked_factor_is_faers_over_many_panels_and_updates() {
        let size = 1_300; // panels of 256; trailing updates of 512, 512 and 20 columns
        let a = spd(size);
        let mut ours = a.clone();
        assert!(blocked_cholesky(ours.as_mut(), &one_pool(), Par::Seq, &mut || false).unwrap());
        let theirs = a.llt(faer::Side::Lower).unwrap();
        let l = theirs.L();
        let mut worst: f64 = 0.0;
        for j in 0..size {
            for i in j..size {
                worst = worst.max((ours[(i, j)] - l[(i, j)]).abs());
            }
        }
        assert!(worst < 1e-10, "{worst}");
    }

    #[test]
    fn the_blocked_factor_stops_when_asked_and_refuses_an_indefinite_matrix() {
        let mut a = spd(900);
        let mut polls = 0;
        let stopped = blocked_cholesky(a.as_mut(), &one_pool(), Par::Seq, &mut || {
            polls += 1;
            polls == 3
        });
        assert_eq!(stopped.unwrap_err(), Error::Interrupted);
        let mut b = spd(600);
        b[(400, 400)] = -1e3;
        assert!(!blocked_cholesky(b.as_mut(), &one_pool(), Par::Seq, &mut || false).unwrap());
    }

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
        let taps = fit(&x, &d, m, n, q, 0.0, 1, &mut || false).unwrap();
        for (a, b) in taps.iter().zip(&truth) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
    }

    #[test]
    fn a_drive_that_excites_nothing_is_refused() {
        let x = vec![0.0; 100];
        let d = noise(100, 1);
        assert!(fit(&x, &d, 1, 1, 5, 0.0, 1, &mut || false).is_err());
        // Two identical inputs cannot be told apart without a ridge.
        let one = noise(300, 2);
        let x2: Vec<f64> = one.iter().flat_map(|v| [*v, *v]).collect();
        let d2 = noise(300, 5);
        assert!(matches!(
            fit(&x2, &d2, 2, 1, 4, 0.0, 1, &mut || false),
            Err(Error::Singular(_))
        ));
        assert!(fit(&x2, &d2, 2, 1, 4, 1e-6, 1, &mut || false).is_ok());
    }

    #[test]
    fn the_ridge_is_relative_to_each_input() {
        // Scaling one input by 1e4 (another unit) scales its taps by 1e-4 and nothing else.
        let (m, n, q, k) = (2, 1, 10, 3_000);
        let x = noise(k * m, 6);
        let d = noise(k * n, 7);
        let scaled: Vec<f64> = x.chunks(m).flat_map(|row| [row[0] * 1e4, row[1]]).collect();
        let a = fit(&x, &d, m, n, q, 1e-3, 1, &mut || false).unwrap();
        let b = fit(&scaled, &d, m, n, q, 1e-3, 1, &mut || false).unwrap();
        for t in 0..q {
            assert!((a[t] - b[t] * 1e4).abs() < 1e-9 * a[t].abs().max(1e-12));
            assert!((a[q + t] - b[q + t]).abs() < 1e-9 * a[q + t].abs().max(1e-12));
        }
    }
}
