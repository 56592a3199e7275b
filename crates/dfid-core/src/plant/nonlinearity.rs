//! Static (memoryless) nonlinearities for the feedback channels of a Lur'e plant.

use crate::error::{check_finite, Error, Result};

/// A scalar function `φ(v)` of one channel's signal.
#[derive(Debug, Clone, PartialEq)]
pub enum Nonlinearity {
    /// `Σ_i c[i] v^i`, coefficients in ascending powers.
    Polynomial(Vec<f64>),
    /// Continuous and piecewise linear: `slopes[0]` left of `breakpoints[0]`, `slopes[i]`
    /// between `breakpoints[i - 1]` and `breakpoints[i]`, and `φ(breakpoints[0]) = value_at_first`.
    PiecewiseLinear {
        breakpoints: Vec<f64>,
        slopes: Vec<f64>,
        value_at_first: f64,
    },
    /// `clamp(v, lower, upper)`.
    Saturation { lower: f64, upper: f64 },
    /// Zero on `[lower, upper]`, `v - upper` above, `v - lower` below.
    DeadZone { lower: f64, upper: f64 },
}

impl Nonlinearity {
    /// Check the parameters once, so that [`eval`](Self::eval) needs no checks.
    pub fn validate(&self) -> Result<()> {
        match self {
            Nonlinearity::Polynomial(c) => {
                if c.is_empty() {
                    return Err(Error::Parameter(
                        "a polynomial needs at least one coefficient".into(),
                    ));
                }
                check_finite("polynomial coefficients", c)
            }
            Nonlinearity::PiecewiseLinear {
                breakpoints,
                slopes,
                value_at_first,
            } => {
                check_finite("breakpoints", breakpoints)?;
                check_finite("slopes", slopes)?;
                check_finite("value_at_first", &[*value_at_first])?;
                if breakpoints.is_empty() {
                    return Err(Error::Parameter(
                        "a piecewise-linear function needs at least one breakpoint".into(),
                    ));
                }
                if slopes.len() != breakpoints.len() + 1 {
                    return Err(Error::Shape(format!(
                        "{} breakpoints need {} slopes, got {}",
                        breakpoints.len(),
                        breakpoints.len() + 1,
                        slopes.len()
                    )));
                }
                if breakpoints.windows(2).any(|w| w[0] >= w[1]) {
                    return Err(Error::Parameter(
                        "breakpoints must be strictly increasing".into(),
                    ));
                }
                Ok(())
            }
            Nonlinearity::Saturation { lower, upper } | Nonlinearity::DeadZone { lower, upper } => {
                check_finite("lower/upper", &[*lower, *upper])?;
                if lower > upper {
                    return Err(Error::Parameter(format!(
                        "lower ({lower}) must not exceed upper ({upper})"
                    )));
                }
                Ok(())
            }
        }
    }

    /// Which smooth piece of `φ` holds `v`: a substep in which this changes straddles a kink,
    /// where Runge-Kutta loses its order, and is redone finer.
    #[allow(clippy::inline_always)] // called per channel in every Runge-Kutta stage
    #[inline(always)]
    pub fn piece(&self, v: f64) -> usize {
        match self {
            Nonlinearity::Polynomial(_) => 0,
            Nonlinearity::PiecewiseLinear { breakpoints, .. } => {
                breakpoints.iter().map(|b| usize::from(v > *b)).sum()
            }
            Nonlinearity::Saturation { lower, upper } | Nonlinearity::DeadZone { lower, upper } => {
                usize::from(v > *lower) + usize::from(v > *upper)
            }
        }
    }

    /// The kink first met going from piece `from` toward piece `to` (they differ).
    #[inline]
    pub fn kink(&self, from: usize, to: usize) -> f64 {
        let index = if to > from { from } else { from - 1 };
        match self {
            Nonlinearity::Polynomial(_) => f64::NAN,
            Nonlinearity::PiecewiseLinear { breakpoints, .. } => breakpoints[index],
            Nonlinearity::Saturation { lower, upper } | Nonlinearity::DeadZone { lower, upper } => {
                if index == 0 {
                    *lower
                } else {
                    *upper
                }
            }
        }
    }

    /// `φ(v)`.
    #[allow(clippy::inline_always)] // the stepping's hottest call: 3 % faster inlined
    #[inline(always)]
    pub fn eval(&self, v: f64) -> f64 {
        match self {
            Nonlinearity::Polynomial(c) => c.iter().rev().fold(0.0, |acc, ci| acc * v + ci),
            Nonlinearity::PiecewiseLinear {
                breakpoints,
                slopes,
                value_at_first,
            } => {
                // Branch-free (a damper's signal changes piece every few samples): each piece
                // adds its slope times the length of the path from `b0` to `v` inside it.
                let (first, last) = (breakpoints[0], breakpoints[breakpoints.len() - 1]);
                let mut value = value_at_first
                    + slopes[0] * (v - first).min(0.0)
                    + slopes[slopes.len() - 1] * (v - last).max(0.0);
                for (w, s) in breakpoints.windows(2).zip(&slopes[1..]) {
                    value += s * (v - w[0]).max(0.0).min(w[1] - w[0]);
                }
                value
            }
            Nonlinearity::Saturation { lower, upper } => v.clamp(*lower, *upper),
            Nonlinearity::DeadZone { lower, upper } => {
                if v > *upper {
                    v - upper
                } else if v < *lower {
                    v - lower
                } else {
                    0.0
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_is_horner_in_ascending_powers() {
        let p = Nonlinearity::Polynomial(vec![1.0, -2.0, 0.0, 3.0]);
        assert_eq!(p.eval(2.0), 1.0 - 4.0 + 24.0);
    }

    #[test]
    fn piecewise_linear_is_continuous_with_the_given_slopes() {
        // The piecewise bench's binding spring: k_B (v + y_B) below -y_B, zero above.
        let f = Nonlinearity::PiecewiseLinear {
            breakpoints: vec![-0.05],
            slopes: vec![3e4, 0.0],
            value_at_first: 0.0,
        };
        assert_eq!(f.eval(0.02), 0.0);
        assert!((f.eval(-0.07) - 3e4 * -0.02).abs() < 1e-9);
        let g = Nonlinearity::PiecewiseLinear {
            breakpoints: vec![-1.0, 1.0, 2.0],
            slopes: vec![1.0, 2.0, 0.5, -1.0],
            value_at_first: 5.0,
        };
        assert_eq!(g.eval(-2.0), 4.0);
        assert_eq!(g.eval(0.0), 7.0);
        assert_eq!(g.eval(1.5), 9.25);
        assert_eq!(g.eval(3.0), 8.5);
        for v in [-1.0, 1.0, 2.0] {
            assert!((g.eval(v - 1e-9) - g.eval(v + 1e-9)).abs() < 1e-8);
        }
    }

    #[test]
    fn saturation_and_dead_zone() {
        let s = Nonlinearity::Saturation {
            lower: -1.0,
            upper: 2.0,
        };
        assert_eq!((s.eval(-3.0), s.eval(0.5), s.eval(5.0)), (-1.0, 0.5, 2.0));
        let z = Nonlinearity::DeadZone {
            lower: -1.0,
            upper: 2.0,
        };
        assert_eq!((z.eval(-3.0), z.eval(0.5), z.eval(5.0)), (-2.0, 0.0, 3.0));
    }

    #[test]
    fn validation_names_the_problem() {
        let bad = Nonlinearity::PiecewiseLinear {
            breakpoints: vec![1.0, 0.0],
            slopes: vec![1.0, 1.0, 1.0],
            value_at_first: 0.0,
        };
        assert!(matches!(bad.validate(), Err(Error::Parameter(_))));
        let short = Nonlinearity::PiecewiseLinear {
            breakpoints: vec![0.0],
            slopes: vec![1.0],
            value_at_first: 0.0,
        };
        assert!(matches!(short.validate(), Err(Error::Shape(_))));
        let s = Nonlinearity::Saturation {
            lower: 1.0,
            upper: 0.0,
        };
        assert!(s.validate().is_err());
        assert!(Nonlinearity::Polynomial(vec![]).validate().is_err());
    }
}
