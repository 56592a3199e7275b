//! The eigensystem realization algorithm (thesis Appendix C.2, Juang and Pappa).
//!
//! From Markov parameters `Y_0 = D`, `Y_k = C A^{k-1} B` build the block Hankel matrices
//! `H(0)` and `H(1)` (eq C.6), take the SVD `H(0) = R Σ Sᵀ` (eq C.11), keep P singular values,
//! and read off `A = Σ^{-1/2} Rᵀ H(1) S Σ^{-1/2}` (C.16), `B = Σ^{1/2} Sᵀ E_M` (C.20),
//! `C = E_Nᵀ R Σ^{1/2}` (C.21).

use faer::Mat;

use crate::error::{check_finite, check_len, Error, Result};

/// A discrete state-space realization, matrices row-major.
#[derive(Debug, Clone)]
pub struct Realization {
    pub order: usize,
    /// `(P, P)`.
    pub a: Vec<f64>,
    /// `(P, M)`.
    pub b: Vec<f64>,
    /// `(N, P)`.
    pub c: Vec<f64>,
    /// `(N, M)`.
    pub d: Vec<f64>,
    /// Every singular value of `H(0)`, largest first.
    pub singular_values: Vec<f64>,
}

/// How many states to keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Order {
    /// Exactly this many.
    Fixed(usize),
    /// Those with `σ_i > tol · σ_1`.
    Tolerance(f64),
}

/// Realize `(N, M, L)` Markov parameters (`markov[(n * M + m) * L + l]` is `Y_l[n, m]`) with
/// `rows` block rows and `cols` block columns in the Hankel matrix (`rows + cols ≤ L - 1`).
pub fn realize(
    markov: &[f64],
    n: usize,
    m: usize,
    l: usize,
    rows: usize,
    cols: usize,
    order: Order,
) -> Result<Realization> {
    if n == 0 || m == 0 || l == 0 {
        return Err(Error::Shape(format!(
            "Markov parameters must be (N, M, L) with every size ≥ 1, got ({n}, {m}, {l})"
        )));
    }
    check_len("markov", markov.len(), n * m * l)?;
    check_finite("markov", markov)?;
    if rows == 0 || cols == 0 || rows + cols > l.saturating_sub(1) {
        return Err(Error::Parameter(format!(
            "the Hankel matrix needs rows, cols ≥ 1 and rows + cols ≤ L - 1 = {}, \
             got rows = {rows}, cols = {cols}",
            l.saturating_sub(1)
        )));
    }
    let y = |k: usize, r: usize, c: usize| markov[(r * m + c) * l + k];
    let hankel = |shift: usize| {
        Mat::<f64>::from_fn(rows * n, cols * m, |i, j| {
            y(1 + shift + i / n + j / m, i % n, j % m)
        })
    };
    let h0 = hankel(0);
    let h1 = hankel(1);
    let svd = h0
        .thin_svd()
        .map_err(|_| Error::Singular("the SVD of the Hankel matrix did not converge".into()))?;
    let s: Vec<f64> = (0..(rows * n).min(cols * m)).map(|i| svd.S()[i]).collect();
    let p = match order {
        Order::Fixed(p) => {
            if p == 0 || p > s.len() {
                return Err(Error::Parameter(format!(
                    "order must be between 1 and {} for this Hankel matrix, got {p}",
                    s.len()
                )));
            }
            p
        }
        Order::Tolerance(tol) => {
            if !(tol > 0.0 && tol < 1.0) {
                return Err(Error::Parameter(format!(
                    "tol must be in (0, 1), got {tol}"
                )));
            }
            s.iter().take_while(|v| **v > tol * s[0]).count()
        }
    };
    if p == 0 || s[p - 1] <= 0.0 {
        return Err(Error::Singular(
            "the Markov parameters are all zero: there is nothing to realize".into(),
        ));
    }
    let (u, v) = (svd.U(), svd.V());
    let root: Vec<f64> = s[..p].iter().map(|v| v.sqrt()).collect();
    // A = Σ^{-1/2} Uᵀ H1 V Σ^{-1/2}
    let up = u.subcols(0, p);
    let vp = v.subcols(0, p);
    let core = up.transpose() * &h1 * vp;
    let mut a = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..p {
            a[i * p + j] = core[(i, j)] / (root[i] * root[j]);
        }
    }
    // B = Σ^{1/2} Vᵀ E_M: the first M columns of Σ^{1/2} Vᵀ.
    let mut b = vec![0.0; p * m];
    for i in 0..p {
        for j in 0..m {
            b[i * m + j] = root[i] * vp[(j, i)];
        }
    }
    // C = E_Nᵀ U Σ^{1/2}: the first N rows of U Σ^{1/2}.
    let mut c = vec![0.0; n * p];
    for i in 0..n {
        for j in 0..p {
            c[i * p + j] = up[(i, j)] * root[j];
        }
    }
    let d = (0..n * m).map(|i| y(0, i / m, i % m)).collect();
    Ok(Realization {
        order: p,
        a,
        b,
        c,
        d,
        singular_values: s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Markov parameters of a known 2-state, 2-input, 1-output system.
    fn markov(l: usize) -> (Vec<f64>, [f64; 4]) {
        let a = [0.9, 0.2, -0.2, 0.7];
        let b = [1.0, 0.0, 0.5, 1.0];
        let c = [1.0, -0.5];
        let (n, m) = (1, 2);
        let mut out = vec![0.0; n * m * l];
        // x_k = A^{k-1} B column by column.
        let mut ak_b = b; // (2, 2) row-major: A^{k-1} B
        for k in 1..l {
            for j in 0..m {
                out[j * l + k] = c[0] * ak_b[j] + c[1] * ak_b[m + j];
            }
            let next = [
                a[0] * ak_b[0] + a[1] * ak_b[2],
                a[0] * ak_b[1] + a[1] * ak_b[3],
                a[2] * ak_b[0] + a[3] * ak_b[2],
                a[2] * ak_b[1] + a[3] * ak_b[3],
            ];
            ak_b = next;
        }
        out[0] = 0.25; // D[0, 0]
        (out, a)
    }

    #[test]
    fn realizes_the_system_that_made_the_markov_parameters() {
        let l = 60;
        let (y, a) = markov(l);
        let r = realize(&y, 1, 2, l, 20, 20, Order::Tolerance(1e-9)).unwrap();
        assert_eq!(r.order, 2);
        // Same trace and determinant: same eigenvalues.
        let tr = r.a[0] + r.a[3];
        let det = r.a[0] * r.a[3] - r.a[1] * r.a[2];
        assert!((tr - (a[0] + a[3])).abs() < 1e-9);
        assert!((det - (a[0] * a[3] - a[1] * a[2])).abs() < 1e-9);
        assert_eq!(r.d, vec![0.25, 0.0]);
        // And it reproduces the Markov parameters.
        let mut x = r.b.clone();
        for k in 1..l {
            for j in 0..2 {
                let yk = r.c[0] * x[j] + r.c[1] * x[2 + j];
                assert!((yk - y[j * l + k]).abs() < 1e-9);
            }
            x = vec![
                r.a[0] * x[0] + r.a[1] * x[2],
                r.a[0] * x[1] + r.a[1] * x[3],
                r.a[2] * x[0] + r.a[3] * x[2],
                r.a[2] * x[1] + r.a[3] * x[3],
            ];
        }
    }

    #[test]
    fn checks_its_arguments() {
        let (y, _) = markov(10);
        assert!(realize(&y, 1, 2, 10, 5, 5, Order::Fixed(2)).is_err());
        assert!(realize(&y, 1, 2, 10, 4, 4, Order::Fixed(0)).is_err());
        assert!(realize(&y, 1, 2, 10, 4, 4, Order::Tolerance(2.0)).is_err());
        assert!(realize(&[0.0; 20], 1, 2, 10, 4, 4, Order::Tolerance(1e-6)).is_err());
    }
}
