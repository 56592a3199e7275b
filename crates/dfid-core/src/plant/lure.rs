//! Lur'e plants (thesis 3.5, eqs 3.11-3.14): linear dynamics with static nonlinear feedback.
//!
//! `ż = A z + B u + Σ_c s_c φ_c(v_c)` and `y = C z + D u + Σ_c o_c φ_c(v_c)` with the channel
//! signal `v_c = a_c · z + b_c · u`. Each φ is evaluated inside every Runge-Kutta stage, so
//! the integration is of the nonlinear ODE itself, not of a one-sample-delayed feedback.

use super::state_space::{linear_derivative, ContinuousStateSpace};
use super::{Nonlinearity, Plant};
use crate::error::{check_finite, check_len, Result};
use crate::kernels::dot;

/// One static feedback path: a linear combination in, a nonlinearity, injections out.
#[derive(Debug, Clone)]
pub struct FeedbackChannel {
    /// `a_c`, `(n_states,)`.
    pub state_weights: Vec<f64>,
    /// `b_c`, `(n_inputs,)`.
    pub input_weights: Vec<f64>,
    pub nonlinearity: Nonlinearity,
    /// `s_c`, `(n_states,)`: where φ enters the state derivative.
    pub state_injection: Vec<f64>,
    /// `o_c`, `(n_outputs,)`: where φ enters the output (zeros for none).
    pub output_injection: Vec<f64>,
}

/// A [`ContinuousStateSpace`] closed through static nonlinear feedback channels.
#[derive(Debug, Clone)]
pub struct LurePlant {
    linear: ContinuousStateSpace,
    channels: Vec<FeedbackChannel>,
    /// `b_c · u` for the sample being integrated, one per channel.
    vu: Vec<f64>,
    /// Scratch: the state at the start of a substep and each channel's piece before and after.
    start: Vec<f64>,
    before: Vec<usize>,
    after: Vec<usize>,
}

/// A substep that crosses a kink of some φ is redone in this many pieces.
const KINK_REFINEMENT: usize = 32;

impl LurePlant {
    pub fn new(linear: ContinuousStateSpace, channels: Vec<FeedbackChannel>) -> Result<Self> {
        for (i, ch) in channels.iter().enumerate() {
            let name = |what: &str| format!("channel {i} {what}");
            check_len(
                &name("state_weights"),
                ch.state_weights.len(),
                linear.n_states,
            )?;
            check_len(
                &name("input_weights"),
                ch.input_weights.len(),
                linear.n_inputs,
            )?;
            check_len(
                &name("state_injection"),
                ch.state_injection.len(),
                linear.n_states,
            )?;
            check_len(
                &name("output_injection"),
                ch.output_injection.len(),
                linear.n_outputs,
            )?;
            check_finite(&name("state_weights"), &ch.state_weights)?;
            check_finite(&name("input_weights"), &ch.input_weights)?;
            check_finite(&name("state_injection"), &ch.state_injection)?;
            check_finite(&name("output_injection"), &ch.output_injection)?;
            ch.nonlinearity.validate()?;
        }
        let c = channels.len();
        Ok(Self {
            start: vec![0.0; linear.n_states],
            linear,
            channels,
            vu: vec![0.0; c],
            before: vec![0; c],
            after: vec![0; c],
        })
    }
}

/// `dz = A z + bu + Σ_c s_c φ_c(a_c · z + vu_c)`.
#[inline]
fn lure_derivative(
    a: &[f64],
    bu: &[f64],
    channels: &[FeedbackChannel],
    vu: &[f64],
    z: &[f64],
    dz: &mut [f64],
) {
    linear_derivative(a, bu, z, dz);
    for (ch, vu_c) in channels.iter().zip(vu) {
        let phi = ch.nonlinearity.eval(dot(&ch.state_weights, z) + vu_c);
        for (d, s) in dz.iter_mut().zip(&ch.state_injection) {
            *d += s * phi;
        }
    }
}

impl Plant for LurePlant {
    fn n_inputs(&self) -> usize {
        self.linear.n_inputs
    }
    fn n_outputs(&self) -> usize {
        self.linear.n_outputs
    }
    fn n_states(&self) -> usize {
        self.linear.n_states
    }
    fn state(&self) -> &[f64] {
        &self.linear.x
    }
    fn set_state(&mut self, x: &[f64]) -> Result<()> {
        self.linear.set_state(x)
    }
    fn reset(&mut self) {
        self.linear.reset();
    }
    fn step_unchecked(&mut self, u: &[f64], y: &mut [f64]) {
        for (ch, vu_c) in self.channels.iter().zip(self.vu.iter_mut()) {
            *vu_c = dot(&ch.input_weights, u);
        }
        self.linear.output(u, y);
        for (ch, vu_c) in self.channels.iter().zip(&self.vu) {
            let phi = ch
                .nonlinearity
                .eval(dot(&ch.state_weights, &self.linear.x) + vu_c);
            for (yo, o) in y.iter_mut().zip(&ch.output_injection) {
                *yo += o * phi;
            }
        }
        self.linear.hold(u);
        let lin = &mut self.linear;
        let (a, bu, channels, vu) = (&lin.a, &lin.bu, &self.channels, &self.vu);
        let pieces = |z: &[f64], out: &mut [usize]| {
            for ((ch, vu_c), p) in channels.iter().zip(vu).zip(out.iter_mut()) {
                *p = ch.nonlinearity.piece(dot(&ch.state_weights, z) + vu_c);
            }
        };
        for _ in 0..lin.substeps {
            self.start.copy_from_slice(&lin.x);
            pieces(&lin.x, &mut self.before);
            lin.rk.step(&mut lin.x, lin.h, |z, dz| {
                lure_derivative(a, bu, channels, vu, z, dz);
            });
            pieces(&lin.x, &mut self.after);
            if self.before != self.after {
                lin.x.copy_from_slice(&self.start);
                let h = lin.h / KINK_REFINEMENT as f64;
                for _ in 0..KINK_REFINEMENT {
                    lin.rk.step(&mut lin.x, h, |z, dz| {
                        lure_derivative(a, bu, channels, vu, z, dz);
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::simulate;

    fn linear_bench() -> ContinuousStateSpace {
        let (m, k, b) = (200.0, 6.5e4, 3e3);
        ContinuousStateSpace::new(
            &[0.0, 1.0, -k / m, -b / m],
            &[0.0, 1.0 / m],
            &[1.0, 0.0],
            &[0.0],
            2,
            1,
            1,
            1e-3,
            4,
        )
        .unwrap()
    }

    fn drive(len: usize) -> Vec<f64> {
        (0..len)
            .map(|i| 3000.0 * ((i as f64) * 0.013).sin() - 800.0 * ((i as f64) * 0.071).cos())
            .collect()
    }

    #[test]
    fn a_zero_nonlinearity_is_the_linear_plant_bit_for_bit() {
        let u = drive(3_000);
        let want = simulate(&mut linear_bench(), &u, &mut || false).unwrap();
        let zero = FeedbackChannel {
            state_weights: vec![1.0, 0.0],
            input_weights: vec![0.0],
            nonlinearity: Nonlinearity::Polynomial(vec![0.0, 0.0, 0.0, 0.0]),
            state_injection: vec![0.0, -1.0 / 200.0],
            output_injection: vec![0.0],
        };
        let mut lure = LurePlant::new(linear_bench(), vec![zero]).unwrap();
        let got = simulate(&mut lure, &u, &mut || false).unwrap();
        assert_eq!(got, want);
    }

    #[test]
    fn a_linear_feedback_channel_equals_the_stiffer_linear_plant() {
        // φ(v) = 3e4 v fed back as -φ/m: the same as raising k to 9.5e4.
        let u = drive(2_000);
        let (m, k, b) = (200.0, 9.5e4, 3e3);
        let mut stiff = ContinuousStateSpace::new(
            &[0.0, 1.0, -k / m, -b / m],
            &[0.0, 1.0 / m],
            &[1.0, 0.0],
            &[0.0],
            2,
            1,
            1,
            1e-3,
            4,
        )
        .unwrap();
        let want = simulate(&mut stiff, &u, &mut || false).unwrap();
        let spring = FeedbackChannel {
            state_weights: vec![1.0, 0.0],
            input_weights: vec![0.0],
            nonlinearity: Nonlinearity::Polynomial(vec![0.0, 3e4]),
            state_injection: vec![0.0, -1.0 / m],
            output_injection: vec![0.0],
        };
        let got = simulate(
            &mut LurePlant::new(linear_bench(), vec![spring]).unwrap(),
            &u,
            &mut || false,
        )
        .unwrap();
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
    }

    #[test]
    fn output_injection_adds_phi_to_y() {
        let ch = FeedbackChannel {
            state_weights: vec![0.0, 0.0],
            input_weights: vec![1.0],
            nonlinearity: Nonlinearity::Saturation {
                lower: -1.0,
                upper: 1.0,
            },
            state_injection: vec![0.0, 0.0],
            output_injection: vec![2.0],
        };
        let mut p = LurePlant::new(linear_bench(), vec![ch]).unwrap();
        let u = [5.0, -0.5, 0.3];
        let y = simulate(&mut p, &u, &mut || false).unwrap();
        let lin = simulate(&mut linear_bench(), &u, &mut || false).unwrap();
        // The state injection is zero, so the state is the linear plant's.
        assert_eq!(y[0], lin[0] + 2.0);
        assert_eq!(y[1], lin[1] - 1.0);
        assert_eq!(y[2], lin[2] + 0.6);
    }

    #[test]
    fn channel_dimensions_are_checked() {
        let ch = FeedbackChannel {
            state_weights: vec![1.0],
            input_weights: vec![0.0],
            nonlinearity: Nonlinearity::Polynomial(vec![0.0]),
            state_injection: vec![0.0, 0.0],
            output_injection: vec![0.0],
        };
        assert!(LurePlant::new(linear_bench(), vec![ch]).is_err());
    }
}
