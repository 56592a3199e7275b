//! Linear state-space plants: continuous time under RK4 with a held input, and discrete time.

use super::{check_abcd, cx_plus_du, mat_vec, mat_vec_add, overwrite_state, Plant};
use crate::error::{Error, Result};

/// `ẋ = A x + B u`, `y = C x + D u`, sampled every `dt` seconds with `u` held over the sample
/// and integrated by `substeps` classic Runge-Kutta steps per sample.
#[derive(Debug, Clone)]
pub struct ContinuousStateSpace {
    pub(crate) a: Vec<f64>,
    pub(crate) b: Vec<f64>,
    pub(crate) c: Vec<f64>,
    pub(crate) d: Vec<f64>,
    pub(crate) n_states: usize,
    pub(crate) n_inputs: usize,
    pub(crate) n_outputs: usize,
    pub(crate) h: f64,
    pub(crate) substeps: usize,
    pub(crate) x: Vec<f64>,
    pub(crate) rk: Rk4,
    /// `B u` for the sample being integrated.
    pub(crate) bu: Vec<f64>,
}

impl ContinuousStateSpace {
    pub fn new(
        a: &[f64],
        b: &[f64],
        c: &[f64],
        d: &[f64],
        n_states: usize,
        n_inputs: usize,
        n_outputs: usize,
        dt: f64,
        substeps: usize,
    ) -> Result<Self> {
        if n_states == 0 {
            return Err(Error::Shape(
                "a continuous plant needs at least one state".into(),
            ));
        }
        check_abcd(a, b, c, d, n_states, n_inputs, n_outputs)?;
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::Parameter(format!(
                "dt must be positive and finite, got {dt}"
            )));
        }
        if substeps == 0 {
            return Err(Error::Parameter("substeps must be at least 1".into()));
        }
        Ok(Self {
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            d: d.to_vec(),
            n_states,
            n_inputs,
            n_outputs,
            h: dt / substeps as f64,
            substeps,
            x: vec![0.0; n_states],
            rk: Rk4::new(n_states),
            bu: vec![0.0; n_states],
        })
    }

    /// `y = C x + D u` into `y`.
    #[inline]
    pub(crate) fn output(&self, u: &[f64], y: &mut [f64]) {
        cx_plus_du(&self.c, &self.x, &self.d, u, y);
    }

    /// Hold `u` for the coming sample: `bu = B u`.
    #[inline]
    pub(crate) fn hold(&mut self, u: &[f64]) {
        mat_vec(&self.b, u, &mut self.bu);
    }
}

/// `dz = A z + bu`.
#[inline]
pub(crate) fn linear_derivative(a: &[f64], bu: &[f64], z: &[f64], dz: &mut [f64]) {
    mat_vec_add(a, z, bu, dz);
}

impl Plant for ContinuousStateSpace {
    fn n_inputs(&self) -> usize {
        self.n_inputs
    }
    fn n_outputs(&self) -> usize {
        self.n_outputs
    }
    fn n_states(&self) -> usize {
        self.n_states
    }
    fn state(&self) -> &[f64] {
        &self.x
    }
    fn set_state(&mut self, x: &[f64]) -> Result<()> {
        overwrite_state(&mut self.x, x)
    }
    fn reset(&mut self) {
        self.x.fill(0.0);
    }
    fn step_unchecked(&mut self, u: &[f64], y: &mut [f64]) {
        self.output(u, y);
        self.hold(u);
        let (a, bu) = (&self.a, &self.bu);
        for _ in 0..self.substeps {
            self.rk
                .step(&mut self.x, self.h, |z, dz| linear_derivative(a, bu, z, dz));
        }
    }
}

/// Scratch for one classic fourth-order Runge-Kutta step, so stepping never allocates.
#[derive(Debug, Clone)]
pub(crate) struct Rk4 {
    /// The first stage: the derivative at the step's start.
    pub(crate) k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

impl Rk4 {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            k1: vec![0.0; n],
            k2: vec![0.0; n],
            k3: vec![0.0; n],
            k4: vec![0.0; n],
            tmp: vec![0.0; n],
        }
    }

    /// Advance `z` by `h` under `ż = f(z)`.
    #[inline]
    pub(crate) fn step(&mut self, z: &mut [f64], h: f64, mut f: impl FnMut(&[f64], &mut [f64])) {
        f(z, &mut self.k1);
        self.step_from_slope(z, h, f);
    }

    /// `f(z)` into the first stage, for [`step_from_slope`](Self::step_from_slope).
    #[inline]
    pub(crate) fn slope(&mut self, z: &[f64], mut f: impl FnMut(&[f64], &mut [f64])) {
        f(z, &mut self.k1);
    }

    /// [`step`](Self::step) with the first stage already holding `f(z)`: steps of several
    /// lengths from one state share it.
    #[inline]
    pub(crate) fn step_from_slope(
        &mut self,
        z: &mut [f64],
        h: f64,
        mut f: impl FnMut(&[f64], &mut [f64]),
    ) {
        let half = 0.5 * h;
        for i in 0..z.len() {
            self.tmp[i] = z[i] + half * self.k1[i];
        }
        f(&self.tmp, &mut self.k2);
        for i in 0..z.len() {
            self.tmp[i] = z[i] + half * self.k2[i];
        }
        f(&self.tmp, &mut self.k3);
        for i in 0..z.len() {
            self.tmp[i] = z[i] + h * self.k3[i];
        }
        f(&self.tmp, &mut self.k4);
        let sixth = h / 6.0;
        for i in 0..z.len() {
            z[i] += sixth * (self.k1[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
        }
    }
}

/// `x[k+1] = A x[k] + B u[k]`, `y[k] = C x[k] + D u[k]`.
#[derive(Debug, Clone)]
pub struct DiscreteStateSpace {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    n_states: usize,
    n_inputs: usize,
    n_outputs: usize,
    x: Vec<f64>,
    next: Vec<f64>,
    bu: Vec<f64>,
}

impl DiscreteStateSpace {
    pub fn new(
        a: &[f64],
        b: &[f64],
        c: &[f64],
        d: &[f64],
        n_states: usize,
        n_inputs: usize,
        n_outputs: usize,
    ) -> Result<Self> {
        check_abcd(a, b, c, d, n_states, n_inputs, n_outputs)?;
        Ok(Self {
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            d: d.to_vec(),
            n_states,
            n_inputs,
            n_outputs,
            x: vec![0.0; n_states],
            next: vec![0.0; n_states],
            bu: vec![0.0; n_states],
        })
    }
}

impl Plant for DiscreteStateSpace {
    fn n_inputs(&self) -> usize {
        self.n_inputs
    }
    fn n_outputs(&self) -> usize {
        self.n_outputs
    }
    fn n_states(&self) -> usize {
        self.n_states
    }
    fn state(&self) -> &[f64] {
        &self.x
    }
    fn set_state(&mut self, x: &[f64]) -> Result<()> {
        overwrite_state(&mut self.x, x)
    }
    fn reset(&mut self) {
        self.x.fill(0.0);
    }
    fn step_unchecked(&mut self, u: &[f64], y: &mut [f64]) {
        cx_plus_du(&self.c, &self.x, &self.d, u, y);
        mat_vec(&self.b, u, &mut self.bu);
        mat_vec_add(&self.a, &self.x, &self.bu, &mut self.next);
        std::mem::swap(&mut self.x, &mut self.next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::simulate;

    /// The linear bench: m = 200 kg, k = 6.5e4 N/m, b = 3e3 Ns/m (thesis Table 3.1).
    fn bench(substeps: usize) -> ContinuousStateSpace {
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
            substeps,
        )
        .unwrap()
    }

    #[test]
    fn constant_force_settles_at_the_static_deflection() {
        let mut p = bench(4);
        let y = simulate(&mut p, &vec![650.0; 5_000], &mut || false).unwrap();
        assert!((y[4_999] - 0.01).abs() < 1e-9, "{}", y[4_999]);
        // Strictly proper: the first sample sees nothing of u[0].
        assert_eq!(y[0], 0.0);
        assert!(y[1] > 0.0);
    }

    #[test]
    fn discrete_state_space_follows_its_recursion() {
        let mut p = DiscreteStateSpace::new(&[0.5], &[1.0], &[2.0], &[1.0], 1, 1, 1).unwrap();
        let y = simulate(&mut p, &[1.0, 0.0, 0.0], &mut || false).unwrap();
        assert_eq!(y, vec![1.0, 2.0, 1.0]);
        p.reset();
        assert_eq!(p.state(), &[0.0]);
    }

    #[test]
    fn rejects_bad_dimensions_and_steps() {
        assert!(matches!(
            ContinuousStateSpace::new(&[0.0; 3], &[0.0; 2], &[0.0; 2], &[0.0], 2, 1, 1, 1e-3, 1),
            Err(Error::Shape(_))
        ));
        assert!(matches!(
            ContinuousStateSpace::new(&[0.0; 4], &[0.0; 2], &[0.0; 2], &[0.0], 2, 1, 1, 0.0, 1),
            Err(Error::Parameter(_))
        ));
    }
}
