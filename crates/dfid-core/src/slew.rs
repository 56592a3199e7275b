//! The nearest drive within amplitude and rate (slew) limits: per channel, the least-squares
//! projection onto `lo ≤ u[k] ≤ hi`, `|u[k] - u[k - 1]| ≤ step`.

use std::collections::VecDeque;

use crate::error::{check_finite, check_len, Error, Result, POLL_EVERY};

/// Samples either side of a violation that the first solve around it takes in.
const MARGIN: usize = 16;

/// Replace `u` `(K, C)` in place by the drive nearest to it in least squares with
/// `lo[c] ≤ u[k, c] ≤ hi[c]` and `|u[k, c] - u[k - 1, c]| ≤ steps[c]`.
///
/// Bounds may be infinite (no limit). Samples away from any violation are kept as they are;
/// around each violation the projection is exact (`Projection::project`), solved on a stretch that
/// grows until the samples outside it need no change. [`Error::Interrupted`] when `interrupt`
/// asks to stop (polled every few thousand samples); `u` is then partly projected.
pub fn nearest_within(
    u: &mut [f64],
    lo: &[f64],
    hi: &[f64],
    steps: &[f64],
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<()> {
    let c = steps.len();
    if c == 0 || u.len() % c != 0 {
        return Err(Error::Shape(format!(
            "drive has {} values, not whole rows of {c} channels",
            u.len()
        )));
    }
    check_len("lo", lo.len(), c)?;
    check_len("hi", hi.len(), c)?;
    if let Some(s) = steps.iter().find(|s| s.is_nan() || **s < 0.0) {
        return Err(Error::Parameter(format!("rate steps must be ≥ 0, got {s}")));
    }
    if let Some(i) = (0..c).find(|&i| lo[i].is_nan() || hi[i].is_nan() || lo[i] > hi[i]) {
        return Err(Error::Parameter(format!(
            "channel {i}: bounds [{}, {}] are not an interval",
            lo[i], hi[i]
        )));
    }
    check_finite("drive", u)?;
    let k = u.len() / c;
    let mut column = vec![0.0; k];
    let mut out = vec![0.0; k];
    let mut dp = Projection::default();
    for ch in 0..c {
        for (x, row) in column.iter_mut().zip(u.chunks_exact(c)) {
            *x = row[ch];
        }
        out.copy_from_slice(&column);
        within_channel(
            &column, lo[ch], hi[ch], steps[ch], &mut out, &mut dp, interrupt,
        )?;
        for (row, x) in u.chunks_exact_mut(c).zip(&out) {
            row[ch] = *x;
        }
    }
    Ok(())
}

/// Project one channel `y` into `out` (which holds `y` on entry), stretch by stretch.
fn within_channel(
    y: &[f64],
    lo: f64,
    hi: f64,
    step: f64,
    out: &mut [f64],
    dp: &mut Projection,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<()> {
    let n = y.len();
    let bad = |k: usize| {
        y[k] < lo
            || y[k] > hi
            || (k > 0 && (y[k] - y[k - 1]).abs() > step)
            || (k + 1 < n && (y[k + 1] - y[k]).abs() > step)
    };
    // Finished stretches, in order; a later one that reaches back into one is merged with it.
    let mut done: Vec<(usize, usize)> = Vec::new();
    let mut k = 0;
    let mut next_poll = POLL_EVERY;
    while k < n {
        if k >= next_poll {
            if interrupt() {
                return Err(Error::Interrupted);
            }
            next_poll = k + POLL_EVERY;
        }
        if !bad(k) {
            k += 1;
            continue;
        }
        let (mut a, mut b) = (k.saturating_sub(MARGIN), (k + 1 + MARGIN).min(n));
        loop {
            // Take in every violation up to MARGIN past the end, so that y[b] needs no change.
            while let Some(i) = (b..(b + MARGIN).min(n)).find(|&i| bad(i)) {
                b = (i + 1 + MARGIN).min(n);
            }
            while let Some(&(pa, pb)) = done.last() {
                if pb < a {
                    break;
                }
                a = a.min(pa);
                done.pop();
            }
            dp.project(&y[a..b], lo, hi, step, &mut out[a..b], interrupt)?;
            // out[a - 1] and out[b] are the input there; the joins must be within the rate.
            let left = a == 0 || (out[a] - out[a - 1]).abs() <= step;
            let right = b == n || (out[b] - out[b - 1]).abs() <= step;
            if left && right {
                break;
            }
            let width = b - a;
            if !left {
                a = a.saturating_sub(width);
            }
            if !right {
                b = (b + width).min(n);
            }
        }
        done.push((a, b));
        k = b;
    }
    Ok(())
}

/// A knot of the derivative of the cost-to-come, held on one side of its minimiser: there the
/// derivative steps by `slope·(u - shift) + offset` (right of the knot minus left of it), at
/// `u = at + shift`, with `shift` the side's lazy offset.
#[derive(Clone, Copy, Debug)]
struct Knot {
    at: f64,
    slope: f64,
    offset: f64,
}

/// A linear function `a·u + b`.
#[derive(Clone, Copy, Debug)]
struct Line {
    a: f64,
    b: f64,
}

impl Line {
    fn at(self, u: f64) -> f64 {
        self.a * u + self.b
    }

    fn minus(self, o: Line) -> Line {
        Line {
            a: self.a - o.a,
            b: self.b - o.b,
        }
    }

    fn plus(self, o: Line) -> Line {
        Line {
            a: self.a + o.a,
            b: self.b + o.b,
        }
    }

    fn root(self, from: f64, to: f64) -> f64 {
        (-self.b / self.a).clamp(from, to)
    }
}

impl Knot {
    fn new(at: f64, step: Line, shift: f64) -> Knot {
        Knot {
            at: at - shift,
            slope: step.a,
            offset: step.b + step.a * shift,
        }
    }

    fn position(self, shift: f64) -> f64 {
        self.at + shift
    }

    fn step(self, shift: f64) -> Line {
        Line {
            a: self.slope,
            b: self.offset - self.slope * shift,
        }
    }
}

/// Work space of [`Projection::project`], kept across stretches and channels.
#[derive(Default)]
struct Projection {
    left: VecDeque<Knot>,
    right: VecDeque<Knot>,
    argmin: Vec<f64>,
}

impl Projection {
    /// The exact least-squares projection of `y` onto `lo ≤ u ≤ hi`, `|Δu| ≤ step`, by dynamic
    /// programming. The cost-to-come `f_k(u) = min Σ_{i≤k} (u_i - y_i)²/2` over feasible
    /// `u_1..u_{k-1}` with `u_k = u` is convex and piecewise quadratic. Going to `k + 1` takes
    /// its minimum over `[u - step, u + step]`, which moves the part of the derivative left
    /// of the minimiser `m_k` down by a step, the part right of it up, and puts a flat piece
    /// over `[m_k - step, m_k + step]`; then `u - y_{k+1}` is added. The derivative is held as
    /// knots on either side of the flat piece, each side moved by one lazy offset, so a step
    /// costs only the knots the minimiser passes. Going back, `u_k` is `m_k` clamped to
    /// within a step of `u_{k+1}`.
    fn project(
        &mut self,
        y: &[f64],
        lo: f64,
        hi: f64,
        step: f64,
        out: &mut [f64],
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<()> {
        // The projection lies between the clamped extremes of y: clamping a feasible drive
        // into them keeps it feasible and brings every sample nearer.
        let (ymin, ymax) = y
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (bottom, top) = (ymin.clamp(lo, hi), ymax.clamp(lo, hi));
        if top <= bottom || step == 0.0 {
            let mean = y.iter().sum::<f64>() / y.len() as f64;
            out.fill(if top <= bottom {
                bottom
            } else {
                mean.clamp(bottom, top)
            });
            return Ok(());
        }
        if step >= top - bottom {
            // No two samples in the range are more than a step apart: only the box binds.
            for (o, v) in out.iter_mut().zip(y) {
                *o = v.clamp(lo, hi);
            }
            return Ok(());
        }
        let (left, right) = (&mut self.left, &mut self.right);
        left.clear();
        right.clear();
        self.argmin.clear();
        let (mut down, mut up) = (0.0, 0.0);
        for (t, &target) in y.iter().enumerate() {
            if t % POLL_EVERY == POLL_EVERY - 1 && interrupt() {
                return Err(Error::Interrupted);
            }
            // The flat piece between the sides, with u - y added.
            let mut g = Line { a: 1.0, b: -target };
            let edge_left = |l: &VecDeque<Knot>, s| l.back().map_or(bottom, |k| k.position(s));
            let edge_right = |r: &VecDeque<Knot>, s| r.front().map_or(top, |k| k.position(s));
            let (mut from, mut to) = (edge_left(left, down), edge_right(right, up));
            let (m, below, above);
            if g.at(from) > 0.0 {
                loop {
                    let Some(knot) = left.pop_back() else {
                        (m, below, above) = (bottom, g, g);
                        break;
                    };
                    let jump = knot.step(down);
                    let before = g.minus(jump);
                    if before.at(from) <= 0.0 {
                        (m, below, above) = (from, before, g);
                        break;
                    }
                    right.push_front(Knot::new(from, jump, up));
                    (g, to, from) = (before, from, edge_left(left, down));
                    if g.at(from) <= 0.0 {
                        (m, below, above) = (g.root(from, to), g, g);
                        break;
                    }
                }
            } else if g.at(to) < 0.0 {
                loop {
                    let Some(knot) = right.pop_front() else {
                        (m, below, above) = (top, g, g);
                        break;
                    };
                    let jump = knot.step(up);
                    let after = g.plus(jump);
                    if after.at(to) >= 0.0 {
                        (m, below, above) = (to, g, after);
                        break;
                    }
                    left.push_back(Knot::new(to, jump, down));
                    (g, from, to) = (after, to, edge_right(right, up));
                    if g.at(to) >= 0.0 {
                        (m, below, above) = (g.root(from, to), g, g);
                        break;
                    }
                }
            } else {
                (m, below, above) = (g.root(from, to), g, g);
            }
            self.argmin.push(m);
            // The minimum over a step either side: left of m moves down, right of m up, and
            // the flat piece [m - step, m + step] comes between (knots leaving the domain go).
            down -= step;
            up += step;
            let below = Line {
                a: below.a,
                b: below.b + below.a * step,
            };
            let above = Line {
                a: above.a,
                b: above.b - above.a * step,
            };
            left.push_back(Knot::new(
                m - step,
                Line {
                    a: -below.a,
                    b: -below.b,
                },
                down,
            ));
            right.push_front(Knot::new(m + step, above, up));
            while left.front().is_some_and(|k| k.position(down) < bottom) {
                left.pop_front();
            }
            while right.back().is_some_and(|k| k.position(up) > top) {
                right.pop_back();
            }
        }
        let last = out.len() - 1;
        out[last] = self.argmin[last];
        for k in (0..last).rev() {
            out[k] = self.argmin[k].clamp(out[k + 1] - step, out[k + 1] + step);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_becomes_the_nearest_ramp() {
        // min u1² + (1 - u2)² with u2 - u1 ≤ 0.4: u1 = 0.3, u2 = 0.7; the ends need no change.
        let mut u = vec![0.0, 5.0, 0.0, 5.0, 1.0, 5.0, 1.0, 5.0];
        nearest_within(
            &mut u,
            &[-10.0, 0.0],
            &[10.0, 10.0],
            &[0.4, f64::INFINITY],
            &mut || false,
        )
        .unwrap();
        let expect = [0.0, 5.0, 0.3, 5.0, 0.7, 5.0, 1.0, 5.0];
        for (a, b) in u.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{u:?}");
        }
    }

    #[test]
    fn amplitudes_alone_are_clamped() {
        let mut u = vec![-3.0, 0.5, 2.0];
        nearest_within(&mut u, &[-1.0], &[1.0], &[f64::INFINITY], &mut || false).unwrap();
        assert_eq!(u, vec![-1.0, 0.5, 1.0]);
    }

    #[test]
    fn a_zero_rate_holds_the_clamped_mean() {
        let mut u = vec![1.0, 2.0, 6.0];
        nearest_within(&mut u, &[0.0], &[2.5], &[0.0], &mut || false).unwrap();
        assert_eq!(u, vec![2.5; 3]);
    }

    #[test]
    fn a_peak_over_the_stroke_within_the_rate_is_only_cut() {
        // A triangle 0, 1, ..., 6, ..., 0 with hi = 4 and steps ≤ 1: clamping alone is the
        // nearest, as the clamped triangle is within the rate.
        let mut u: Vec<f64> = (0..13).map(|k| 6.0 - (f64::from(k) - 6.0).abs()).collect();
        nearest_within(&mut u, &[-10.0], &[4.0], &[1.0], &mut || false).unwrap();
        let expect: Vec<f64> = (0..13)
            .map(|k| (6.0 - (f64::from(k) - 6.0).abs()).min(4.0))
            .collect();
        assert_eq!(u, expect);
    }

    #[test]
    fn bounds_that_are_no_interval_are_refused() {
        let mut u = vec![0.0; 4];
        assert!(nearest_within(&mut u, &[1.0], &[0.0], &[1.0], &mut || false).is_err());
        assert!(nearest_within(&mut u, &[f64::NAN], &[0.0], &[1.0], &mut || false).is_err());
        assert!(nearest_within(&mut u, &[0.0], &[1.0], &[-1.0], &mut || false).is_err());
    }
}
