//! Deterministic signals for the unit tests.

/// `len` xorshift samples, uniform on [-0.5, 0.5).
pub(crate) fn uniform(len: usize, mut s: u64) -> Vec<f64> {
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}
