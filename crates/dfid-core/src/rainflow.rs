//! Rainflow cycle counting (ASTM E1049-85, section 5.4.4) and the pseudo-damage it feeds.

use crate::error::{check_finite, Result};

/// The peaks and valleys of `x`, its ends included; a plateau counts once.
fn reversals(x: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    let mut slope = 0.0_f64; // sign of the last non-zero step
    for &v in x {
        match out.last().copied() {
            None => out.push(v),
            Some(last) if v == last => {}
            Some(last) => {
                let s = (v - last).signum();
                if out.len() >= 2 && s == slope {
                    // Still rising (or falling): the newest point replaces the last.
                    *out.last_mut().expect("non-empty") = v;
                } else {
                    out.push(v);
                }
                slope = s;
            }
        }
    }
    out
}

/// Walk the rainflow stack over `x`, calling `cycle(range, count)` for every full (1.0)
/// and half (0.5) cycle, the residue counted as halves.
fn walk(x: &[f64], mut cycle: impl FnMut(f64, f64)) {
    let mut stack: Vec<f64> = Vec::new();
    let mut bottom = 0; // stack[bottom..] is live; the starting point leaves from below
    for point in reversals(x) {
        stack.push(point);
        while stack.len() - bottom >= 3 {
            let n = stack.len();
            let newest = (stack[n - 1] - stack[n - 2]).abs();
            let previous = (stack[n - 2] - stack[n - 3]).abs();
            if newest < previous {
                break;
            }
            if n - bottom == 3 {
                // The range holds the starting point: a half cycle.
                cycle(previous, 0.5);
                bottom += 1;
            } else {
                cycle(previous, 1.0);
                stack.drain(n - 3..n - 1);
            }
        }
    }
    for pair in stack[bottom..].windows(2) {
        cycle((pair[1] - pair[0]).abs(), 0.5);
    }
}

/// Cycle ranges and counts of one channel.
pub fn count(x: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
    check_finite("signal", x)?;
    let (mut ranges, mut counts) = (Vec::new(), Vec::new());
    walk(x, |r, n| {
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
        walk(x, |r, n| total += n * r.powi(m));
    } else {
        walk(x, |r, n| total += n * r.powf(exponent));
    }
    Ok(total)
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
            vec![0.0, 2.0, 0.0]
        );
        assert_eq!(reversals(&[3.0, 3.0]), vec![3.0]);
        assert_eq!(pseudo_damage(&[0.0, 2.0, 0.0], 3.0).unwrap(), 8.0);
    }
}
