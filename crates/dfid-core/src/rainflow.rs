//! Rainflow cycle counting (ASTM E1049-85, section 5.4.4) and the pseudo-damage it feeds.

use crate::error::{check_finite, Error, Result};

/// The indices of the peaks and valleys of `x`, its ends included; a plateau counts once
/// (at its first sample).
fn reversals(x: &[f64]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    let mut slope = 0.0_f64; // sign of the last non-zero step
    for (i, &v) in x.iter().enumerate() {
        match out.last().map(|&j| x[j]) {
            None => out.push(i),
            Some(last) if v == last => {}
            Some(last) => {
                let s = (v - last).signum();
                if out.len() >= 2 && s == slope {
                    // Still rising (or falling): the newest point replaces the last.
                    *out.last_mut().expect("non-empty") = i;
                } else {
                    out.push(i);
                }
                slope = s;
            }
        }
    }
    out
}

/// Walk the rainflow stack over `x`, calling `cycle(range, count, from, to)` for every
/// full (1.0) and half (0.5) cycle, the residue counted as halves; `from` and `to` are the
/// samples of its two reversals.
fn walk(x: &[f64], mut cycle: impl FnMut(f64, f64, usize, usize)) {
    let mut stack: Vec<usize> = Vec::new();
    let mut bottom = 0; // stack[bottom..] is live; the starting point leaves from below
    for point in reversals(x) {
        stack.push(point);
        while stack.len() - bottom >= 3 {
            let n = stack.len();
            let newest = (x[stack[n - 1]] - x[stack[n - 2]]).abs();
            let previous = (x[stack[n - 2]] - x[stack[n - 3]]).abs();
            if newest < previous {
                break;
            }
            if n - bottom == 3 {
                // The range holds the starting point: a half cycle.
                cycle(previous, 0.5, stack[n - 3], stack[n - 2]);
                bottom += 1;
            } else {
                cycle(previous, 1.0, stack[n - 3], stack[n - 2]);
                stack.drain(n - 3..n - 1);
            }
        }
    }
    for pair in stack[bottom..].windows(2) {
        cycle((x[pair[1]] - x[pair[0]]).abs(), 0.5, pair[0], pair[1]);
    }
}

/// Cycle ranges and counts of one channel.
pub fn count(x: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
    check_finite("signal", x)?;
    let (mut ranges, mut counts) = (Vec::new(), Vec::new());
    walk(x, |r, n, _, _| {
        ranges.push(r);
        counts.push(n);
    });
    Ok((ranges, counts))
}

/// `Σ n_i S_i^m` over the rainflow cycles of one channel (Basquin exponent `m`).
pub fn pseudo_damage(x: &[f64], exponent: f64) -> Result<f64> {
    check_finite("signal", x)?;
    let mut total = 0.0;
    // A whole exponent (3, 5, 8: the usual Basquin slopes) by repeated products: 10x a powf.
    if exponent.fract() == 0.0 && exponent.abs() <= 64.0 {
        let m = exponent as i32;
        walk(x, |r, n, _, _| total += n * r.powi(m));
    } else {
        walk(x, |r, n, _, _| total += n * r.powf(exponent));
    }
    Ok(total)
}

/// `S^m`, by repeated products for a whole exponent (10x a `powf`).
fn power(r: f64, m: f64) -> f64 {
    if m.fract() == 0.0 && m.abs() <= 64.0 {
        r.powi(m as i32)
    } else {
        r.powf(m)
    }
}

/// The pseudo-damage `Σ n_i S_i^m` of one channel as it falls in time: for each window of
/// `window` samples (the last one shorter) and each exponent, the damage of the cycles that
/// reverse in it, each cycle's split in halves between the windows of its two reversals.
/// Row-major `(windows, exponents)`; every exponent's column sums to its
/// [`pseudo_damage`].
pub fn window_damage(x: &[f64], exponents: &[f64], window: usize) -> Result<Vec<f64>> {
    check_finite("signal", x)?;
    if window == 0 {
        return Err(Error::Parameter(
            "window must be at least one sample".into(),
        ));
    }
    if exponents.is_empty() {
        return Err(Error::Parameter(
            "at least one Basquin exponent is needed".into(),
        ));
    }
    if let Some(m) = exponents.iter().find(|m| !(m.is_finite() && **m > 0.0)) {
        return Err(Error::Parameter(format!(
            "every Basquin exponent must be finite and > 0, got {m}"
        )));
    }
    let (e, windows) = (exponents.len(), x.len().div_ceil(window));
    let mut out = vec![0.0; windows * e];
    walk(x, |r, n, from, to| {
        let (a, b) = (from / window * e, to / window * e);
        for (k, &m) in exponents.iter().enumerate() {
            let half = 0.5 * n * power(r, m);
            out[a + k] += half;
            out[b + k] += half;
        }
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_astm_worked_example() {
        // ASTM E1049-85 Fig 6: -2, 1, -3, 5, -1, 3, -4, 4, -2.
        let x = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let (r, n) = count(&x).unwrap();
        let mut got: Vec<(f64, f64)> = r.into_iter().zip(n).collect();
        got.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let want = [
            (3.0, 0.5),
            (4.0, 0.5),
            (4.0, 1.0),
            (6.0, 0.5),
            (8.0, 0.5),
            (8.0, 0.5),
            (9.0, 0.5),
        ];
        assert_eq!(got, want);
    }

    #[test]
    fn plateaus_and_monotone_runs_are_one_reversal() {
        assert_eq!(
            reversals(&[0.0, 1.0, 1.0, 2.0, 2.0, 0.0, 0.0]),
            vec![0, 3, 5]
        );
        assert_eq!(reversals(&[3.0, 3.0]), vec![0]);
        assert_eq!(pseudo_damage(&[0.0, 2.0, 0.0], 3.0).unwrap(), 8.0);
    }

    #[test]
    fn window_damage_splits_each_cycle_between_its_reversals_windows() {
        // Reversals at 0 (0), 3 (2), 5 (0): two half cycles of range 2, [0, 3] and [3, 5].
        let x = [0.0, 1.0, 1.5, 2.0, 1.0, 0.0];
        let got = window_damage(&x, &[3.0, 1.0], 2).unwrap();
        // Halves of 0.5 * 8 = 4 (m = 3) and 0.5 * 2 = 1 (m = 1) to each reversal's window.
        assert_eq!(got, vec![2.0, 0.5, 4.0, 1.0, 2.0, 0.5]);
        for (k, m) in [3.0, 1.0].iter().enumerate() {
            let total: f64 = got.iter().skip(k).step_by(2).sum();
            assert_eq!(total, pseudo_damage(&x, *m).unwrap());
        }
        assert!(window_damage(&x, &[3.0], 0).is_err());
        assert!(window_damage(&x, &[0.0], 2).is_err());
        assert!(window_damage(&x, &[], 2).is_err());
    }
}
