//! The dot / axpy kernels every per-sample loop is built from.
//!
//! Neither rustc nor LLVM reorders a floating-point sum, so each kernel keeps `LANES`
//! independent accumulators: that is what lets the loop vectorise. `a * b + c` is written
//! out (not `mul_add`), which compiles to a call per element on a generic x86-64 target.

const LANES: usize = 16;

/// `Σ a[i] b[i]` over two slices of equal length.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let n = a.len() - a.len() % LANES;
    let mut acc = [0.0; LANES];
    for (ca, cb) in a[..n].chunks_exact(LANES).zip(b[..n].chunks_exact(LANES)) {
        for l in 0..LANES {
            acc[l] += ca[l] * cb[l];
        }
    }
    let mut tail = 0.0;
    for i in n..a.len() {
        tail += a[i] * b[i];
    }
    reduce(&acc) + tail
}

/// `y[i] += alpha * x[i]`.
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    debug_assert_eq!(x.len(), y.len());
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * *xi;
    }
}

/// `w[i] = scale * w[i] + alpha * x[i]`, then return `Σ w[i] next[i]` with the updated `w`.
///
/// One sweep over memory for the LMS update at sample k and the filter output at k + 1.
#[inline]
pub fn update_then_dot(scale: f64, alpha: f64, x: &[f64], w: &mut [f64], next: &[f64]) -> f64 {
    debug_assert_eq!(x.len(), w.len());
    debug_assert_eq!(next.len(), w.len());
    let n = w.len() - w.len() % LANES;
    let mut acc = [0.0; LANES];
    for ((cw, cx), cn) in w[..n]
        .chunks_exact_mut(LANES)
        .zip(x[..n].chunks_exact(LANES))
        .zip(next[..n].chunks_exact(LANES))
    {
        for l in 0..LANES {
            let v = scale * cw[l] + alpha * cx[l];
            cw[l] = v;
            acc[l] += v * cn[l];
        }
    }
    let mut tail = 0.0;
    for i in n..w.len() {
        let v = scale * w[i] + alpha * x[i];
        w[i] = v;
        tail += v * next[i];
    }
    reduce(&acc) + tail
}

#[inline]
fn reduce(acc: &[f64; LANES]) -> f64 {
    // Pairwise, so the rounding does not depend on LANES in a lopsided way.
    let mut v = *acc;
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            v[l] += v[l + width];
        }
    }
    v[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(n: usize, f: f64) -> Vec<f64> {
        (0..n).map(|i| ((i as f64) * f).sin()).collect()
    }

    #[test]
    fn dot_matches_naive_for_every_tail_length() {
        for n in 0..70 {
            let a = ramp(n, 0.3);
            let b = ramp(n, 0.7);
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn update_then_dot_equals_update_followed_by_dot() {
        for n in [1, 15, 16, 17, 100] {
            let x = ramp(n, 0.2);
            let next = ramp(n, 0.9);
            let mut w1 = ramp(n, 1.3);
            let mut w2 = w1.clone();
            let fused = update_then_dot(0.99, 0.5, &x, &mut w1, &next);
            for i in 0..n {
                w2[i] = 0.99 * w2[i] + 0.5 * x[i];
            }
            assert_eq!(w1, w2);
            assert!((fused - dot(&w2, &next)).abs() < 1e-12);
        }
    }

    #[test]
    fn axpy_adds_scaled() {
        let mut y = vec![1.0, 2.0, 3.0];
        axpy(2.0, &[1.0, 0.0, -1.0], &mut y);
        assert_eq!(y, vec![3.0, 2.0, 1.0]);
    }
}
