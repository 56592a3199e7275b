//! Lur'e plants (thesis 3.5, eqs 3.11-3.14): linear dynamics with static nonlinear feedback.
//!
//! `ż = A z + B u + Σ_c s_c φ_c(v_c)` and `y = C z + D u + Σ_c o_c φ_c(v_c)` with the channel
//! signal `v_c = a_c · z + b_c · u`. Each φ is evaluated inside every Runge-Kutta stage, so
//! the integration is of the nonlinear ODE itself, not of a one-sample-delayed feedback.

use super::state_space::{linear_derivative, ContinuousStateSpace};
use super::{Nonlinearity, Plant};
use crate::error::{check_finite, check_len, Result};
use std::mem::take;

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

/// The non-zero entries of a weight vector: a vehicle's channels touch a few states each.
#[derive(Debug, Clone)]
struct Sparse(Vec<(usize, f64)>);

impl Sparse {
    fn of(v: &[f64]) -> Self {
        Self(
            v.iter()
                .enumerate()
                .filter(|(_, w)| **w != 0.0)
                .map(|(i, w)| (i, *w))
                .collect(),
        )
    }

    #[inline]
    fn dot(&self, z: &[f64]) -> f64 {
        self.0.iter().map(|(i, w)| w * z[*i]).sum()
    }

    #[inline]
    fn add_scaled(&self, out: &mut [f64], s: f64) {
        for (i, w) in &self.0 {
            out[*i] += w * s;
        }
    }
}

/// A sparse matrix by rows (compressed sparse row).
#[derive(Debug, Clone)]
struct Csr {
    starts: Vec<usize>,
    columns: Vec<usize>,
    values: Vec<f64>,
}

impl Csr {
    /// `a` `(rows, cols)` row-major, when fewer than half its entries are non-zero.
    fn of(a: &[f64], cols: usize) -> Option<Self> {
        let mut m = Csr {
            starts: vec![0],
            columns: Vec::new(),
            values: Vec::new(),
        };
        for row in a.chunks(cols) {
            for (j, w) in row.iter().enumerate().filter(|(_, w)| **w != 0.0) {
                m.columns.push(j);
                m.values.push(*w);
            }
            m.starts.push(m.columns.len());
        }
        (2 * m.values.len() < a.len()).then_some(m)
    }

    /// The rows, each an iterator of `(column, value)`.
    #[inline]
    fn rows(&self) -> impl Iterator<Item = impl Iterator<Item = (&usize, &f64)>> {
        self.starts.windows(2).map(|b| {
            self.columns[b[0]..b[1]]
                .iter()
                .zip(&self.values[b[0]..b[1]])
        })
    }

    /// `out = M x`.
    #[inline]
    fn mul(&self, x: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(self.rows()) {
            *o = row.map(|(j, w)| w * x[*j]).sum();
        }
    }

    /// `out = M x + add`.
    #[inline]
    fn mul_add(&self, x: &[f64], add: &[f64], out: &mut [f64]) {
        for ((o, b), row) in out.iter_mut().zip(add).zip(self.rows()) {
            *o = row.map(|(j, w)| w * x[*j]).sum::<f64>() + b;
        }
    }

    /// `out += M x`.
    #[inline]
    fn add_mul(&self, x: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(self.rows()) {
            *o += row.map(|(j, w)| w * x[*j]).sum::<f64>();
        }
    }
}

/// B, C and D by sparse rows, used when each is mostly zero (a vehicle's outputs read a few
/// states each); otherwise the linear part's dense products are.
#[derive(Debug, Clone)]
struct SparseIo {
    b: Csr,
    c: Csr,
    d: Csr,
}

/// A channel as the stepping uses it. Consecutive channels that inject alike (a damper and
/// the bump stop beside it) add their φ first and inject the sum once: `injects_state` and
/// `injects_output` mark the last of such a run.
#[derive(Debug, Clone)]
struct Compiled {
    nonlinearity: Nonlinearity,
    input_weights: Sparse,
    state_weights: Sparse,
    state_injection: Sparse,
    output_injection: Sparse,
    injects_state: bool,
    injects_output: bool,
}

fn sparse_io(linear: &ContinuousStateSpace) -> Option<SparseIo> {
    Some(SparseIo {
        b: Csr::of(&linear.b, linear.n_inputs)?,
        c: Csr::of(&linear.c, linear.n_states)?,
        d: Csr::of(&linear.d, linear.n_inputs)?,
    })
}

/// A [`ContinuousStateSpace`] closed through static nonlinear feedback channels.
#[derive(Debug, Clone)]
pub struct LurePlant {
    linear: ContinuousStateSpace,
    compiled: Vec<Compiled>,
    /// A as a sparse matrix when most of it is zero (a mechanical model's is).
    sparse_a: Option<Csr>,
    sparse_io: Option<SparseIo>,
    /// The channels whose nonlinearity has kinks.
    kinked: Vec<usize>,
    /// `b_c · u` for the sample being integrated, one per channel.
    vu: Vec<f64>,
    /// Whether `v_before` holds the signals at the current state (for `vu`).
    signals_valid: bool,
    /// Scratch: the state at the start of a step, each channel's signal and piece there and
    /// at its end.
    start: Vec<f64>,
    v_before: Vec<f64>,
    v_after: Vec<f64>,
    before: Vec<usize>,
    after: Vec<usize>,
}

/// Kinks located within one substep before the rest of it is stepped in uniform pieces.
const MAX_EVENTS: usize = 8;
/// The uniform pieces of that fallback.
const KINK_REFINEMENT: usize = 32;
/// A kink this close to either end of a step, as a fraction of the substep, stays inside
/// it rather than cost a step of its own; it is also the shortest step toward a kink, so
/// every step makes progress. (On the 7-post car 1e-2 is as accurate as locating every
/// kink; 5e-2 doubles the error.)
const SLIVER: f64 = 1e-2;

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
        let kinked = (0..c)
            .filter(|&i| !matches!(channels[i].nonlinearity, Nonlinearity::Polynomial(_)))
            .collect();
        let last_of_run = |i: usize, same: &dyn Fn(&FeedbackChannel, &FeedbackChannel) -> bool| {
            i + 1 == c || !same(&channels[i], &channels[i + 1])
        };
        let injects: Vec<(bool, bool)> = (0..c)
            .map(|i| {
                (
                    last_of_run(i, &|a, b| a.state_injection == b.state_injection),
                    last_of_run(i, &|a, b| a.output_injection == b.output_injection),
                )
            })
            .collect();
        let compiled = channels
            .into_iter()
            .zip(injects)
            .map(|(ch, (injects_state, injects_output))| Compiled {
                input_weights: Sparse::of(&ch.input_weights),
                state_weights: Sparse::of(&ch.state_weights),
                state_injection: Sparse::of(&ch.state_injection),
                output_injection: Sparse::of(&ch.output_injection),
                nonlinearity: ch.nonlinearity,
                injects_state,
                injects_output,
            })
            .collect();
        Ok(Self {
            compiled,
            kinked,
            sparse_a: Csr::of(&linear.a, linear.n_states),
            sparse_io: sparse_io(&linear),
            start: vec![0.0; linear.n_states],
            linear,
            vu: vec![0.0; c],
            signals_valid: false,
            v_before: vec![0.0; c],
            v_after: vec![0.0; c],
            before: vec![0; c],
            after: vec![0; c],
        })
    }
}

/// `dz = A z + bu + Σ_c s_c φ_c(a_c · z + vu_c)`.
#[inline]
fn lure_derivative(
    a: &[f64],
    sparse_a: Option<&Csr>,
    bu: &[f64],
    channels: &[Compiled],
    vu: &[f64],
    z: &[f64],
    dz: &mut [f64],
) {
    match sparse_a {
        Some(m) => m.mul_add(z, bu, dz),
        None => linear_derivative(a, bu, z, dz),
    }
    let mut phi = 0.0;
    for (ch, vu_c) in channels.iter().zip(vu) {
        phi += ch.nonlinearity.eval(ch.state_weights.dot(z) + vu_c);
        if ch.injects_state {
            ch.state_injection.add_scaled(dz, phi);
            phi = 0.0;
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
        self.signals_valid = false;
        self.linear.set_state(x)
    }
    fn reset(&mut self) {
        self.signals_valid = false;
        self.linear.reset();
    }
    fn step_unchecked(&mut self, u: &[f64], y: &mut [f64]) {
        // The channels' signals at the sample's start serve the output and the first substep:
        // the last step left `a_c · z + b_c · u` of the previous input, so only `b_c · u`
        // changes (unless the state was set since).
        let (mut vb, mut pb) = (take(&mut self.v_before), take(&mut self.before));
        let fresh = take(&mut self.signals_valid);
        for (((ch, vu_c), v_c), p) in self
            .compiled
            .iter()
            .zip(self.vu.iter_mut())
            .zip(vb.iter_mut())
            .zip(pb.iter_mut())
        {
            let new = ch.input_weights.dot(u);
            if fresh {
                *v_c += new - *vu_c;
                *p = ch.nonlinearity.piece(*v_c);
            }
            *vu_c = new;
        }
        if !fresh {
            self.signals(&self.linear.x, &mut vb, &mut pb);
        }
        let lin = &mut self.linear;
        match &self.sparse_io {
            Some(io) => {
                io.c.mul(&lin.x, y);
                io.d.add_mul(u, y);
            }
            None => lin.output(u, y),
        }
        let mut phi = 0.0;
        for (ch, v_c) in self.compiled.iter().zip(&vb) {
            phi += ch.nonlinearity.eval(*v_c);
            if ch.injects_output {
                ch.output_injection.add_scaled(y, phi);
                phi = 0.0;
            }
        }
        (self.v_before, self.before) = (vb, pb);
        match &self.sparse_io {
            Some(io) => io.b.mul(u, &mut self.linear.bu),
            None => self.linear.hold(u),
        }
        for _ in 0..self.linear.substeps {
            self.substep(self.linear.h);
        }
        self.signals_valid = true;
    }
}

impl LurePlant {
    /// Each channel's signal and piece at state `z`.
    fn signals(&self, z: &[f64], v: &mut [f64], pieces: &mut [usize]) {
        for (((ch, vu_c), v_c), p) in self.compiled.iter().zip(&self.vu).zip(v).zip(pieces) {
            *v_c = ch.state_weights.dot(z) + vu_c;
            *p = ch.nonlinearity.piece(*v_c);
        }
    }

    /// The state derivative at the current state, into the Runge-Kutta first stage.
    fn slope(&mut self) {
        let lin = &mut self.linear;
        let (a, bu, channels, vu) = (&lin.a, &lin.bu, &self.compiled, &self.vu);
        let sparse_a = self.sparse_a.as_ref();
        lin.rk.slope(&lin.x, |z, dz| {
            lure_derivative(a, sparse_a, bu, channels, vu, z, dz);
        });
    }

    /// One Runge-Kutta step of `h` from the state whose [`slope`](Self::slope) was taken.
    fn rk_step(&mut self, h: f64) {
        let lin = &mut self.linear;
        let (a, bu, channels, vu) = (&lin.a, &lin.bu, &self.compiled, &self.vu);
        let sparse_a = self.sparse_a.as_ref();
        lin.rk.step_from_slope(&mut lin.x, h, |z, dz| {
            lure_derivative(a, sparse_a, bu, channels, vu, z, dz);
        });
    }

    /// How far to step, at most `left`: up to the first kink that the channels' signals,
    /// extrapolated along the slope, would cross (kinks within a sliver of the start stay
    /// in the step).
    fn predicted_step(&self, left: f64, sliver: f64) -> f64 {
        let slope = &self.linear.rk.k1;
        let mut tau: f64 = 1.0;
        for &i in &self.kinked {
            let ch = &self.compiled[i];
            let (v, piece) = (self.v_before[i], self.before[i]);
            let end = v + left * ch.state_weights.dot(slope);
            let to = ch.nonlinearity.piece(end);
            if to != piece {
                let t = (ch.nonlinearity.kink(piece, to) - v) / (end - v);
                if t * left > sliver {
                    tau = tau.min(t);
                }
            }
        }
        if (1.0 - tau) * left <= sliver {
            left
        } else {
            tau * left
        }
    }

    /// Advance by `h` from a state whose signals are in `v_before` / `before` (and leave the
    /// new state's there). Runge-Kutta loses its order over a kink, so each step ends at the
    /// first kink the signals are predicted to cross; a step that crosses one anyway (away
    /// from its ends) is redone up to it, located by linear interpolation of the signal.
    /// After `MAX_EVENTS` steps the rest is stepped in `KINK_REFINEMENT` pieces.
    fn substep(&mut self, h: f64) {
        let sliver = SLIVER * h;
        let mut left = h;
        for _ in 0..MAX_EVENTS {
            self.start.copy_from_slice(&self.linear.x);
            self.slope();
            let trial = self.predicted_step(left, sliver);
            self.rk_step(trial);
            let (vb, pb) = (take(&mut self.v_before), take(&mut self.before));
            let (mut va, mut pa) = (take(&mut self.v_after), take(&mut self.after));
            self.signals(&self.linear.x, &mut va, &mut pa);
            let mut tau: f64 = 1.0;
            for &i in &self.kinked {
                if pb[i] != pa[i] {
                    let kink = self.compiled[i].nonlinearity.kink(pb[i], pa[i]);
                    tau = tau.min(((kink - vb[i]) / (va[i] - vb[i])).clamp(0.0, 1.0));
                }
            }
            let to_kink = tau * trial;
            if to_kink <= sliver || trial - to_kink <= sliver {
                // Kept: the end's signals are the next start's.
                (self.v_before, self.before, self.v_after, self.after) = (va, pa, vb, pb);
                if trial >= left {
                    return;
                }
                left -= trial;
                continue;
            }
            (self.v_after, self.after) = (va, pa);
            self.linear.x.copy_from_slice(&self.start);
            self.rk_step(to_kink);
            left -= to_kink;
            let (mut vb, mut pb) = (vb, pb);
            self.signals(&self.linear.x, &mut vb, &mut pb);
            (self.v_before, self.before) = (vb, pb);
        }
        let piece = left / KINK_REFINEMENT as f64;
        for _ in 0..KINK_REFINEMENT {
            self.slope();
            self.rk_step(piece);
        }
        let (mut vb, mut pb) = (take(&mut self.v_before), take(&mut self.before));
        self.signals(&self.linear.x, &mut vb, &mut pb);
        (self.v_before, self.before) = (vb, pb);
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
        // The state injection is zero, so the state is the linear plant's. (A sample's
        // signal is the last one's updated by the change of input: exact to rounding.)
        for (got, want) in y.iter().zip([lin[0] + 2.0, lin[1] - 1.0, lin[2] + 0.6]) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
    }

    #[test]
    fn a_state_set_between_records_is_stepped_as_from_scratch() {
        // The signals carried from one sample to the next must not outlive a new state.
        let channel = || FeedbackChannel {
            state_weights: vec![1.0, 0.0],
            input_weights: vec![1e-6],
            nonlinearity: Nonlinearity::PiecewiseLinear {
                breakpoints: vec![-0.01, 0.0, 0.01],
                slopes: vec![5e4, 0.0, 1e4, 3e4],
                value_at_first: -100.0,
            },
            state_injection: vec![0.0, -1.0 / 200.0],
            output_injection: vec![0.0],
        };
        let x0 = [0.02, -0.3];
        let mut used = LurePlant::new(linear_bench(), vec![channel()]).unwrap();
        simulate(&mut used, &drive(500), &mut || false).unwrap();
        used.set_state(&x0).unwrap();
        let mut fresh = LurePlant::new(linear_bench(), vec![channel()]).unwrap();
        fresh.set_state(&x0).unwrap();
        let u = drive(700);
        assert_eq!(
            simulate(&mut used, &u, &mut || false).unwrap(),
            simulate(&mut fresh, &u, &mut || false).unwrap()
        );
    }

    #[test]
    fn sparse_input_and_output_matrices_give_the_dense_plant() {
        // Two masses on springs, mostly-zero B, C and D: stepped through the sparse rows.
        let a = [
            0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -300.0, 100.0, -2.0, 0.0, 100.0, -200.0, 0.0,
            -3.0,
        ];
        let b = [0.0, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.02];
        let c = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0];
        let d = [0.0, 0.0, 0.0, 0.0, 0.0, 0.5];
        let linear = || ContinuousStateSpace::new(&a, &b, &c, &d, 4, 2, 3, 1e-3, 2).unwrap();
        let zero = FeedbackChannel {
            state_weights: vec![1.0, -1.0, 0.0, 0.0],
            input_weights: vec![0.0, 0.0],
            nonlinearity: Nonlinearity::Polynomial(vec![0.0]),
            state_injection: vec![0.0; 4],
            output_injection: vec![0.0; 3],
        };
        let mut lure = LurePlant::new(linear(), vec![zero]).unwrap();
        assert!(lure.sparse_io.is_some());
        let u: Vec<f64> = drive(1_200).iter().map(|v| v * 1e-3).collect();
        let got = simulate(&mut lure, &u, &mut || false).unwrap();
        let want = simulate(&mut linear(), &u, &mut || false).unwrap();
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-12 * w.abs().max(1e-3), "{g} vs {w}");
        }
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
