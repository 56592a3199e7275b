//! Pulse-train Fx-LMS (thesis 4.3, eq 4.10; MIMO 6.2, eq 6.1).
//!
//! With a unit pulse train as the reference, the adaptive filter's K weights *are* the drive,
//! and the filtered reference at sample k is the model's impulse response placed at k. The
//! update at sample k of output n's error e is, for every input m and tap j,
//! `w_m[k - j] += μ_nm e[k] ĝ_nm[j]`: it only writes drive samples that have already been
//! played, so a pass equals one gradient step `w += μ Ĝᵀ e` (see `dfid.operator` for that
//! fast form). Samples `k - j < 0` are dropped, or with `wrap` land at `K + k - j` (the thesis's
//! `q = k mod K`, treating the record as one period).

use crate::error::{check_finite, check_len, Error, Result, POLL_EVERY};
use crate::fir::FirBank;
use crate::kernels::axpy;
use crate::plant::Plant;

/// The model, steps and wrap rule of a pulse-train pass.
pub struct PulseTrainFxLms<'a> {
    model: &'a FirBank,
    /// `(N, M)` step per path, row-major.
    mu: &'a [f64],
    wrap: bool,
}

impl<'a> PulseTrainFxLms<'a> {
    pub fn new(model: &'a FirBank, mu: &'a [f64], wrap: bool) -> Result<Self> {
        check_len("mu", mu.len(), model.n_outputs() * model.n_inputs())?;
        check_finite("mu", mu)?;
        if mu.iter().any(|v| *v < 0.0) {
            return Err(Error::Parameter("every step in mu must be ≥ 0".into()));
        }
        Ok(Self { model, mu, wrap })
    }

    /// The eq 4.10 update at sample `k` for errors `e` `(N,)`, on column-major drive `cols`
    /// (`M` columns of `len` samples).
    #[inline]
    fn update_at(&self, k: usize, e: &[f64], cols: &mut [f64], len: usize) {
        let (n_out, n_in, q) = (
            self.model.n_outputs(),
            self.model.n_inputs(),
            self.model.n_taps(),
        );
        for (o, &eo) in e.iter().enumerate().take(n_out) {
            for i in 0..n_in {
                let c = self.mu[o * n_in + i] * eo;
                if c == 0.0 {
                    continue;
                }
                let g = self.model.reversed_path(o, i);
                let col = &mut cols[i * len..(i + 1) * len];
                if k + 1 >= q {
                    axpy(c, g, &mut col[k + 1 - q..=k]);
                } else {
                    // Taps j > k reach before the record: dropped, or wrapped to its end.
                    let reach = q - 1 - k;
                    axpy(c, &g[reach..], &mut col[..=k]);
                    if self.wrap {
                        let head = reach.min(len);
                        axpy(c, &g[reach - head..reach], &mut col[len - head..]);
                    }
                }
            }
        }
    }

    /// One literal pass over a played record: `drive` `(K, M)` is updated in place from the
    /// errors `error` `(K, N)` that it produced.
    pub fn batch_pass(
        &self,
        drive: &mut [f64],
        error: &[f64],
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<()> {
        let (n, m) = (self.model.n_outputs(), self.model.n_inputs());
        if drive.len() % m != 0 || drive.is_empty() {
            return Err(Error::Shape(format!(
                "drive has {} values, not a non-empty whole number of rows of {m} inputs",
                drive.len()
            )));
        }
        let k = drive.len() / m;
        check_len("error", error.len(), k * n)?;
        check_finite("error", error)?;
        let mut cols = to_columns(drive, k, m);
        for (t, e) in error.chunks_exact(n).enumerate() {
            if t % POLL_EVERY == 0 && interrupt() {
                return Err(Error::Interrupted);
            }
            self.update_at(t, e, &mut cols, k);
        }
        from_columns(&cols, drive, k, m);
        Ok(())
    }

    /// One online pass (the thesis's simulation set-up): step `plant` from its current state
    /// through the record, playing `drive[k]` `(M,)` and updating the drive from each
    /// sample's error against `target` `(K, N)` as it goes. Returns the response `(K, N)`.
    pub fn online_pass(
        &self,
        plant: &mut dyn Plant,
        drive: &mut [f64],
        target: &[f64],
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<Vec<f64>> {
        let (n, m) = (self.model.n_outputs(), self.model.n_inputs());
        if plant.n_inputs() != m || plant.n_outputs() != n {
            return Err(Error::Shape(format!(
                "the plant is {}x{} but the model is {n}x{m}",
                plant.n_outputs(),
                plant.n_inputs()
            )));
        }
        if drive.len() % m != 0 || drive.is_empty() {
            return Err(Error::Shape(format!(
                "drive has {} values, not a non-empty whole number of rows of {m} inputs",
                drive.len()
            )));
        }
        let k = drive.len() / m;
        check_len("target", target.len(), k * n)?;
        check_finite("target", target)?;
        let mut cols = to_columns(drive, k, m);
        let mut u = vec![0.0; m];
        let mut y = vec![0.0; k * n];
        let mut e = vec![0.0; n];
        for t in 0..k {
            if t % POLL_EVERY == 0 && interrupt() {
                return Err(Error::Interrupted);
            }
            for i in 0..m {
                u[i] = cols[i * k + t];
            }
            let yt = &mut y[t * n..(t + 1) * n];
            plant.step_unchecked(&u, yt);
            if !yt.iter().all(|v| v.is_finite()) {
                return Err(Error::Diverged(format!(
                    "the plant's response left the finite range at sample {t}; reduce mu"
                )));
            }
            for o in 0..n {
                e[o] = target[t * n + o] - yt[o];
            }
            self.update_at(t, &e, &mut cols, k);
        }
        from_columns(&cols, drive, k, m);
        Ok(y)
    }
}

fn to_columns(x: &[f64], k: usize, m: usize) -> Vec<f64> {
    let mut cols = vec![0.0; k * m];
    for (t, row) in x.chunks_exact(m).enumerate() {
        for (i, v) in row.iter().enumerate() {
            cols[i * k + t] = *v;
        }
    }
    cols
}

fn from_columns(cols: &[f64], x: &mut [f64], k: usize, m: usize) {
    for (t, row) in x.chunks_exact_mut(m).enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            *v = cols[i * k + t];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::DiscreteStateSpace;

    fn signal(len: usize, f: f64) -> Vec<f64> {
        (0..len)
            .map(|i| ((i as f64) * f).sin() + 0.5 * ((i as f64) * f * 3.1).cos())
            .collect()
    }

    /// Eq 4.10 as written: every weight index, every tap, no slicing.
    fn literal(
        taps: &[f64],
        n: usize,
        m: usize,
        q: usize,
        mu: &[f64],
        drive: &mut [f64],
        error: &[f64],
        wrap: bool,
    ) {
        let k = drive.len() / m;
        for t in 0..k {
            for o in 0..n {
                for i in 0..m {
                    for j in 0..q {
                        let idx = t as isize - j as isize;
                        let idx = if idx >= 0 {
                            idx as usize
                        } else if wrap {
                            (idx + k as isize) as usize
                        } else {
                            continue;
                        };
                        drive[idx * m + i] +=
                            mu[o * m + i] * error[t * n + o] * taps[(o * m + i) * q + j];
                    }
                }
            }
        }
    }

    #[test]
    fn batch_pass_is_eq_4_10() {
        let (n, m, q, k) = (3, 2, 17, 120);
        let taps = signal(n * m * q, 0.31);
        let bank = FirBank::new(&taps, n, m, q).unwrap();
        let mu: Vec<f64> = (0..n * m).map(|i| 0.01 * (i + 1) as f64).collect();
        let error = signal(k * n, 0.07);
        for wrap in [false, true] {
            let mut fast = signal(k * m, 0.5);
            let mut want = fast.clone();
            PulseTrainFxLms::new(&bank, &mu, wrap)
                .unwrap()
                .batch_pass(&mut fast, &error, &mut || false)
                .unwrap();
            literal(&taps, n, m, q, &mu, &mut want, &error, wrap);
            for (a, b) in fast.iter().zip(&want) {
                assert!((a - b).abs() < 1e-12, "wrap = {wrap}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn online_pass_equals_play_then_batch_pass() {
        // A strictly proper plant: y[k] depends on u[..k], never on the update at k.
        let a = [0.5, 0.1, -0.2, 0.3];
        let b = [1.0, 0.0, 0.2, 1.0];
        let c = [1.0, 0.5, 0.0, 1.0];
        let d = [0.0; 4];
        let mut plant = DiscreteStateSpace::new(&a, &b, &c, &d, 2, 2, 2).unwrap();
        let (q, k) = (12, 200);
        let taps = signal(4 * q, 0.2);
        let bank = FirBank::new(&taps, 2, 2, q).unwrap();
        let mu = [0.02, 0.01, 0.015, 0.03];
        let pt = PulseTrainFxLms::new(&bank, &mu, false).unwrap();
        let target = signal(k * 2, 0.05);
        let start = signal(k * 2, 0.11);

        let mut online = start.clone();
        let y = pt
            .online_pass(&mut plant, &mut online, &target, &mut || false)
            .unwrap();

        plant.reset();
        let played = crate::plant::simulate(&mut plant, &start, &mut || false).unwrap();
        assert_eq!(y, played);
        let error: Vec<f64> = target.iter().zip(&played).map(|(d, y)| d - y).collect();
        let mut batch = start.clone();
        pt.batch_pass(&mut batch, &error, &mut || false).unwrap();
        for (a, b) in online.iter().zip(&batch) {
            assert!((a - b).abs() <= 1e-14 * b.abs().max(1.0));
        }
    }

    #[test]
    fn checks_its_arguments() {
        let bank = FirBank::new(&[1.0; 8], 2, 1, 4).unwrap();
        assert!(PulseTrainFxLms::new(&bank, &[0.1], false).is_err());
        assert!(PulseTrainFxLms::new(&bank, &[0.1, -0.1], false).is_err());
        let pt = PulseTrainFxLms::new(&bank, &[0.1, 0.1], false).unwrap();
        let mut drive = vec![0.0; 10];
        assert!(pt
            .batch_pass(&mut drive, &[0.0; 10], &mut || false)
            .is_err());
        assert!(pt
            .batch_pass(&mut drive, &[f64::NAN; 20], &mut || false)
            .is_err());
    }
}
