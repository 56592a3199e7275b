//! The dot / axpy kernels every per-sample loop is built from.
//!
//! Neither rustc nor LLVM reorders a floating-point sum, so each kernel keeps `LANES`
//! independent accumulators: that is what lets the loop vectorise. `a * b + c` is written
//! out (not `mul_add`), which compiles to a call per element on a generic x86-64 target.
//! Each public kernel picks, at run time, a build of itself for the widest vectors the CPU
//! has (AVX-512, AVX2 + FMA, or the portable baseline).

// The portable bodies must be inlined into each target-feature build to be compiled for it.
#![allow(clippy::inline_always)]

const LANES: usize = 32;

/// `Σ a[i] b[i]` over two slices of equal length.
#[allow(unsafe_code)] // calls the build of itself the CPU can run
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { x86::dot_v4(a, b) };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            return unsafe { x86::dot_v3(a, b) };
        }
    }
    dot_generic::<false>(a, b)
}

/// `w[i] = scale * w[i] + alpha * x[i]`, then return `Σ w[i] next[i]` with the updated `w`.
///
/// One sweep over memory for the LMS update at sample k and the filter output at k + 1.
#[allow(unsafe_code)] // calls the build of itself the CPU can run
pub fn update_then_dot(scale: f64, alpha: f64, x: &[f64], w: &mut [f64], next: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { x86::update_then_dot_v4(scale, alpha, x, w, next) };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            return unsafe { x86::update_then_dot_v3(scale, alpha, x, w, next) };
        }
    }
    update_then_dot_generic::<false>(scale, alpha, x, w, next)
}

/// `y[i] += alpha * x[i]`.
#[allow(unsafe_code)] // calls the build of itself the CPU can run
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { x86::axpy_v4(alpha, x, y) };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            return unsafe { x86::axpy_v3(alpha, x, y) };
        }
    }
    axpy_generic::<false>(alpha, x, y);
}

/// One cache line of f64.
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// A zeroed f64 buffer that starts on a cache line, with rows of `stride` values (a multiple
/// of 8), so that every row starts on a cache line too: aligned stores of the weights are
/// worth 10-30 % in the update loops.
pub struct AlignedRows {
    lines: Vec<Line>,
    stride: usize,
    width: usize,
}

impl AlignedRows {
    pub fn zeros(rows: usize, width: usize) -> Self {
        let stride = width.next_multiple_of(8);
        Self {
            lines: vec![Line([0.0; 8]); rows * stride / 8],
            stride,
            width,
        }
    }

    pub fn row(&self, r: usize) -> &[f64] {
        &bytemuck::cast_slice::<Line, f64>(&self.lines)
            [r * self.stride..r * self.stride + self.width]
    }

    pub fn row_mut(&mut self, r: usize) -> &mut [f64] {
        let (s, w) = (self.stride, self.width);
        &mut bytemuck::cast_slice_mut::<Line, f64>(&mut self.lines)[r * s..r * s + w]
    }
}

/// The kernels compiled for wider vectors, chosen at run time so one build serves every
/// x86-64 CPU. Each is a whole function over slice arguments: inlined into a caller's loop,
/// LLVM loses the slices' no-alias facts and the loop runs 2-3x slower.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    #[target_feature(enable = "avx512f")]
    pub(super) fn dot_v4(a: &[f64], b: &[f64]) -> f64 {
        super::dot_generic::<true>(a, b)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn dot_v3(a: &[f64], b: &[f64]) -> f64 {
        super::dot_generic::<true>(a, b)
    }

    #[target_feature(enable = "avx512f")]
    pub(super) fn axpy_v4(alpha: f64, x: &[f64], y: &mut [f64]) {
        super::axpy_generic::<true>(alpha, x, y);
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn axpy_v3(alpha: f64, x: &[f64], y: &mut [f64]) {
        super::axpy_generic::<true>(alpha, x, y);
    }

    #[target_feature(enable = "avx512f")]
    pub(super) fn update_then_dot_v4(
        scale: f64,
        alpha: f64,
        x: &[f64],
        w: &mut [f64],
        next: &[f64],
    ) -> f64 {
        super::update_then_dot_generic::<true>(scale, alpha, x, w, next)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn update_then_dot_v3(
        scale: f64,
        alpha: f64,
        x: &[f64],
        w: &mut [f64],
        next: &[f64],
    ) -> f64 {
        super::update_then_dot_generic::<true>(scale, alpha, x, w, next)
    }
}

/// `a * b + c`, fused where the build has FMA (a library call per element otherwise).
#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

#[inline(always)]
fn dot_generic<const FMA: bool>(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let n = a.len() - a.len() % LANES;
    let mut acc = [0.0; LANES];
    for (ca, cb) in a[..n].chunks_exact(LANES).zip(b[..n].chunks_exact(LANES)) {
        for l in 0..LANES {
            acc[l] = madd::<FMA>(ca[l], cb[l], acc[l]);
        }
    }
    let mut tail = 0.0;
    for i in n..a.len() {
        tail += a[i] * b[i];
    }
    reduce(&acc) + tail
}

#[inline(always)]
fn axpy_generic<const FMA: bool>(alpha: f64, x: &[f64], y: &mut [f64]) {
    assert_eq!(x.len(), y.len());
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = madd::<FMA>(alpha, *xi, *yi);
    }
}

#[inline(always)]
fn update_then_dot_generic<const FMA: bool>(
    scale: f64,
    alpha: f64,
    x: &[f64],
    w: &mut [f64],
    next: &[f64],
) -> f64 {
    assert_eq!(x.len(), w.len());
    assert_eq!(next.len(), w.len());
    let n = w.len() - w.len() % LANES;
    let mut acc = [0.0; LANES];
    for ((cw, cx), cn) in w[..n]
        .chunks_exact_mut(LANES)
        .zip(x[..n].chunks_exact(LANES))
        .zip(next[..n].chunks_exact(LANES))
    {
        for l in 0..LANES {
            let v = madd::<FMA>(scale, cw[l], alpha * cx[l]);
            cw[l] = v;
            acc[l] = madd::<FMA>(v, cn[l], acc[l]);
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

#[inline(always)]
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
        for n in 0..140 {
            let a = ramp(n, 0.3);
            let b = ramp(n, 0.7);
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn update_then_dot_equals_update_followed_by_dot() {
        for n in [1, 15, 16, 17, 31, 32, 33, 100, 1000] {
            let x = ramp(n, 0.2);
            let next = ramp(n, 0.9);
            let mut w1 = ramp(n, 1.3);
            let mut w2 = w1.clone();
            let fused = update_then_dot(0.99, 0.5, &x, &mut w1, &next);
            for i in 0..n {
                w2[i] = 0.99 * w2[i] + 0.5 * x[i];
            }
            for (a, b) in w1.iter().zip(&w2) {
                assert!((a - b).abs() < 1e-15, "{a} vs {b}");
            }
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

#[cfg(all(test, target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod dispatch_tests {
    use super::*;

    #[test]
    fn every_build_of_a_kernel_agrees_with_the_portable_one() {
        // Builds with FMA round once per multiply-add instead of twice: equal to ~1e-15.
        let a: Vec<f64> = (0..1003).map(|i| (f64::from(i) * 0.37).sin()).collect();
        let b: Vec<f64> = (0..1003).map(|i| (f64::from(i) * 0.11).cos()).collect();
        let want = dot_generic::<false>(&a, &b);
        let mut w0 = b.clone();
        let fused = update_then_dot_generic::<false>(0.9, 0.3, &a, &mut w0, &b);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: features checked just above.
            assert!(close(unsafe { x86::dot_v3(&a, &b) }, want));
            let mut w = b.clone();
            assert!(close(
                unsafe { x86::update_then_dot_v3(0.9, 0.3, &a, &mut w, &b) },
                fused
            ));
            assert!(w.iter().zip(&w0).all(|(p, q)| close(*p, *q)));
        }
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: feature checked just above.
            let mut y = b.clone();
            unsafe { x86::axpy_v4(0.7, &a, &mut y) };
            let mut y0 = b.clone();
            axpy_generic::<false>(0.7, &a, &mut y0);
            assert!(y.iter().zip(&y0).all(|(p, q)| close(*p, *q)));
            assert!(close(unsafe { x86::dot_v4(&a, &b) }, want));
            let mut w = b.clone();
            assert!(close(
                unsafe { x86::update_then_dot_v4(0.9, 0.3, &a, &mut w, &b) },
                fused
            ));
            assert!(w.iter().zip(&w0).all(|(p, q)| close(*p, *q)));
        }
    }
}
