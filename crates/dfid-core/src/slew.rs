//! Rate (slew) limiting of a drive: each sample moves at most a step from the one before.

use crate::error::{check_finite, check_len, Error, Result};

/// Limit `u` `(K, C)` in place so that `|u[k, c] - u[k - 1, c]| ≤ step[c]`: each sample is
/// clipped into the band around its (already limited) predecessor.
pub fn limit_rate(u: &mut [f64], steps: &[f64]) -> Result<()> {
    let c = steps.len();
    if c == 0 || u.len() % c != 0 {
        return Err(Error::Shape(format!(
            "drive has {} values, not whole rows of {c} channels",
            u.len()
        )));
    }
    check_len("steps", steps.len(), c)?;
    if let Some(s) = steps.iter().find(|s| s.is_nan() || **s < 0.0) {
        return Err(Error::Parameter(format!("rate steps must be ≥ 0, got {s}")));
    }
    // A NaN sample would make its successor's band NaN (and f64::clamp panics on one).
    check_finite("drive", u)?;
    for k in 1..u.len() / c {
        let (before, now) = u.split_at_mut(k * c);
        let prev = &before[(k - 1) * c..];
        for ((v, p), s) in now[..c].iter_mut().zip(prev).zip(steps) {
            *v = v.clamp(p - s, p + s);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_becomes_a_ramp() {
        let mut u = vec![0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        limit_rate(&mut u, &[0.4, 1.0]).unwrap();
        assert_eq!(u, vec![0.0, 0.0, 0.4, 0.0, 0.8, 0.0, 1.0, 0.0]);
    }
}
