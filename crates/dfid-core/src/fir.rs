//! A bank of FIR filters `(N, M, Q)` applied to `(K, M)` inputs, with streaming state.

use crate::error::{check_finite, check_len, zeros, Error, Result, POLL_EVERY};
use crate::kernels::dot;

/// An `(N outputs, M inputs, Q taps)` FIR bank: `y[k, n] = Σ_m Σ_q h[n, m, q] x[k - q, m]`.
///
/// The taps are stored reversed, so that each output sample is one contiguous dot product
/// over an input window. See `dfid.ident.FirModel` for the Python face.
#[derive(Debug, Clone)]
pub struct FirBank {
    n: usize,
    m: usize,
    q: usize,
    /// `rev[(n * M + m) * Q + j] = h[n, m, Q - 1 - j]`.
    rev: Vec<f64>,
}

impl FirBank {
    /// Build from taps laid out row-major as `(N, M, Q)`.
    pub fn new(taps: &[f64], n: usize, m: usize, q: usize) -> Result<Self> {
        if n == 0 || m == 0 || q == 0 {
            return Err(Error::Shape(format!(
                "an FIR bank needs at least one output, input and tap, got ({n}, {m}, {q})"
            )));
        }
        check_len("taps", taps.len(), n * m * q)?;
        check_finite("taps", taps)?;
        let mut rev = taps.to_vec();
        for path in rev.chunks_exact_mut(q) {
            path.reverse();
        }
        Ok(Self { n, m, q, rev })
    }

    pub fn n_outputs(&self) -> usize {
        self.n
    }
    pub fn n_inputs(&self) -> usize {
        self.m
    }
    pub fn n_taps(&self) -> usize {
        self.q
    }

    /// Path `(n, m)` with its taps reversed: `h[n, m, Q - 1 - j]` at `j`.
    pub(crate) fn reversed_path(&self, n: usize, m: usize) -> &[f64] {
        let i = n * self.m + m;
        &self.rev[i * self.q..(i + 1) * self.q]
    }

    /// The taps in their natural `(N, M, Q)` order.
    pub fn taps(&self) -> Vec<f64> {
        let mut taps = self.rev.clone();
        for path in taps.chunks_exact_mut(self.q) {
            path.reverse();
        }
        taps
    }

    /// Filter `x` `(K, M)`; return `(y (K, N), zf (Q - 1, M))`.
    ///
    /// `zi` `(Q - 1, M)` holds the `Q - 1` input samples that preceded `x`, oldest first
    /// (zeros for a start from rest); `zf` is the same for the samples that follow `x`, so
    /// filtering a record in blocks, passing `zf` on as the next `zi`, equals filtering it whole.
    pub fn apply(
        &self,
        x: &[f64],
        zi: Option<&[f64]>,
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let (m, q, n) = (self.m, self.q, self.n);
        if x.len() % m != 0 {
            return Err(Error::Shape(format!(
                "input has {} values, not a whole number of rows of {m} inputs",
                x.len()
            )));
        }
        let k = x.len() / m;
        if let Some(zi) = zi {
            check_len("zi", zi.len(), (q - 1) * m)?;
        }
        let ext = extended_columns(x, k, m, q, zi)?;
        let width = k + q - 1;
        let mut y = zeros(&[k, n], "the filtered output")?;
        for start in (0..k).step_by(POLL_EVERY) {
            if interrupt() {
                return Err(Error::Interrupted);
            }
            let stop = (start + POLL_EVERY).min(k);
            for (row, yk) in y.chunks_exact_mut(n).enumerate().take(stop).skip(start) {
                for (o, yo) in yk.iter_mut().enumerate() {
                    let mut acc = 0.0;
                    for i in 0..m {
                        let col = &ext[i * width..(i + 1) * width];
                        let h = &self.rev[(o * m + i) * q..(o * m + i + 1) * q];
                        acc += dot(h, &col[row..row + q]);
                    }
                    *yo = acc;
                }
            }
        }
        let mut zf = vec![0.0; (q - 1) * m];
        for i in 0..m {
            let col = &ext[i * width..(i + 1) * width];
            for (j, v) in col[width - (q - 1)..].iter().enumerate() {
                zf[j * m + i] = *v;
            }
        }
        Ok((y, zf))
    }
}

/// Column-major copy of `x` `(K, M)` with `Q - 1` samples of history in front of each column:
/// column `i` is `[zi[:, i], x[:, i]]`, so the window of taps for sample `k` is `[k, k + Q)`.
pub(crate) fn extended_columns(
    x: &[f64],
    k: usize,
    m: usize,
    q: usize,
    zi: Option<&[f64]>,
) -> Result<Vec<f64>> {
    let width = k.saturating_add(q - 1);
    let mut ext = zeros(&[width, m], "the tap windows of the input")?;
    for i in 0..m {
        let col = &mut ext[i * width..(i + 1) * width];
        if let Some(zi) = zi {
            for j in 0..q - 1 {
                col[j] = zi[j * m + i];
            }
        }
        for t in 0..k {
            col[q - 1 + t] = x[t * m + i];
        }
    }
    Ok(ext)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(len: usize, seed: f64) -> Vec<f64> {
        (0..len)
            .map(|i| ((i as f64) * seed).sin() + 0.3 * ((i as f64) * seed * 2.7).cos())
            .collect()
    }

    fn naive(taps: &[f64], x: &[f64], n: usize, m: usize, q: usize) -> Vec<f64> {
        let k = x.len() / m;
        let mut y = vec![0.0; k * n];
        for t in 0..k {
            for o in 0..n {
                for i in 0..m {
                    for j in 0..q.min(t + 1) {
                        y[t * n + o] += taps[(o * m + i) * q + j] * x[(t - j) * m + i];
                    }
                }
            }
        }
        y
    }

    #[test]
    fn matches_direct_convolution() {
        let (n, m, q, k) = (3, 2, 37, 500);
        let taps = signal(n * m * q, 0.37);
        let x = signal(k * m, 0.11);
        let bank = FirBank::new(&taps, n, m, q).unwrap();
        let (y, _) = bank.apply(&x, None, &mut || false).unwrap();
        let want = naive(&taps, &x, n, m, q);
        for (a, b) in y.iter().zip(&want) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn blocks_with_state_equal_the_whole_record() {
        let (n, m, q, k) = (2, 2, 50, 300);
        let taps = signal(n * m * q, 0.53);
        let x = signal(k * m, 0.07);
        let bank = FirBank::new(&taps, n, m, q).unwrap();
        let (whole, _) = bank.apply(&x, None, &mut || false).unwrap();
        let split = 113 * m;
        let (y1, zf) = bank.apply(&x[..split], None, &mut || false).unwrap();
        let (y2, _) = bank.apply(&x[split..], Some(&zf), &mut || false).unwrap();
        let joined: Vec<f64> = y1.into_iter().chain(y2).collect();
        assert_eq!(joined.len(), whole.len());
        for (a, b) in joined.iter().zip(&whole) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn block_shorter_than_the_filter_carries_state() {
        let (q, k) = (20, 60);
        let taps = signal(q, 0.9);
        let x = signal(k, 0.2);
        let bank = FirBank::new(&taps, 1, 1, q).unwrap();
        let (whole, _) = bank.apply(&x, None, &mut || false).unwrap();
        let mut zi = vec![0.0; q - 1];
        let mut joined = Vec::new();
        for block in x.chunks(7) {
            let (y, zf) = bank.apply(block, Some(&zi), &mut || false).unwrap();
            joined.extend(y);
            zi = zf;
        }
        for (a, b) in joined.iter().zip(&whole) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn rejects_bad_shapes() {
        assert!(matches!(
            FirBank::new(&[1.0; 5], 1, 1, 4),
            Err(Error::Shape(_))
        ));
        assert!(matches!(FirBank::new(&[], 0, 1, 4), Err(Error::Shape(_))));
        let bank = FirBank::new(&[1.0; 8], 1, 2, 4).unwrap();
        assert!(matches!(
            bank.apply(&[1.0; 3], None, &mut || false),
            Err(Error::Shape(_))
        ));
        assert!(matches!(
            bank.apply(&[1.0; 4], Some(&[0.0; 5]), &mut || false),
            Err(Error::Shape(_))
        ));
    }

    #[test]
    fn interrupt_stops_the_loop() {
        let bank = FirBank::new(&[1.0; 4], 1, 1, 4).unwrap();
        let r = bank.apply(&vec![1.0; 10_000], None, &mut || true);
        assert_eq!(r.unwrap_err(), Error::Interrupted);
    }
}
