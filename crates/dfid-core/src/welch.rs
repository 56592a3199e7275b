//! Welch power spectra: the summed periodograms of a record's overlapping segments.

use realfft::RealFftPlanner;

use crate::error::{with_capacity, Error, Result};

/// `Σ_s |FFT(w · (x_s − mean(x_s)))|²` for the channels `first..last` of `x (K, channels)`
/// (row-major), over the segments `x_s` of `window.len()` samples that start every `step`
/// samples while they fit in the record: `(last - first, n / 2 + 1)` row-major, unscaled.
/// Every channel's segment is read from the same cached rows, so the cost is the FFTs.
pub fn segment_power(
    x: &[f64],
    channels: usize,
    window: &[f64],
    step: usize,
    first: usize,
    last: usize,
) -> Result<Vec<f64>> {
    let n = window.len();
    if channels == 0 || x.len() % channels != 0 {
        return Err(Error::Shape(format!(
            "a record of {} values cannot hold {channels} channels",
            x.len()
        )));
    }
    let k = x.len() / channels;
    if n == 0 || n > k {
        return Err(Error::Shape(format!(
            "the segment ({n} samples) must be 1 to the record's length ({k})"
        )));
    }
    if step == 0 {
        return Err(Error::Parameter(
            "the segment step must be at least 1".into(),
        ));
    }
    if first >= last || last > channels {
        return Err(Error::Shape(format!(
            "channels {first}..{last} are not within the record's {channels}"
        )));
    }
    let bins = n / 2 + 1;
    let mut out = with_capacity(&[last - first, bins], "the power spectra")?;
    out.resize((last - first) * bins, 0.0);
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let mut buf = fft.make_input_vec();
    let mut spec = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let mut start = 0;
    while start + n <= k {
        let rows = &x[start * channels..(start + n) * channels];
        for (c, acc) in (first..last).zip(out.chunks_exact_mut(bins)) {
            for (b, row) in buf.iter_mut().zip(rows.chunks_exact(channels)) {
                *b = row[c];
            }
            let mean = buf.iter().sum::<f64>() / n as f64;
            for (b, w) in buf.iter_mut().zip(window) {
                *b = (*b - mean) * w;
            }
            fft.process_with_scratch(&mut buf, &mut spec, &mut scratch)
                .map_err(|e| Error::Parameter(format!("FFT: {e}")))?;
            for (a, z) in acc.iter_mut().zip(&spec) {
                *a += z.re * z.re + z.im * z.im;
            }
        }
        start += step;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The literal sum: each periodogram by the DFT's definition.
    fn literal(x: &[f64], channels: usize, window: &[f64], step: usize) -> Vec<f64> {
        let (n, k) = (window.len(), x.len() / channels);
        let bins = n / 2 + 1;
        let mut out = vec![0.0; channels * bins];
        let mut start = 0;
        while start + n <= k {
            for c in 0..channels {
                let seg: Vec<f64> = (0..n).map(|i| x[(start + i) * channels + c]).collect();
                let mean = seg.iter().sum::<f64>() / n as f64;
                for f in 0..bins {
                    let (mut re, mut im) = (0.0, 0.0);
                    for (i, s) in seg.iter().enumerate() {
                        let phase = -2.0 * std::f64::consts::PI * (f * i) as f64 / n as f64;
                        re += (s - mean) * window[i] * phase.cos();
                        im += (s - mean) * window[i] * phase.sin();
                    }
                    out[c * bins + f] += re * re + im * im;
                }
            }
            start += step;
        }
        out
    }

    #[test]
    fn equals_the_literal_periodogram_sum() {
        let (k, channels, n) = (300, 3, 32);
        let x: Vec<f64> = (0..k * channels)
            .map(|i| ((i * 7919) % 1009) as f64 / 1009.0 - 0.3)
            .collect();
        let window: Vec<f64> = (0..n)
            .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
            .collect();
        let want = literal(&x, channels, &window, n / 2);
        let got = segment_power(&x, channels, &window, n / 2, 0, channels).unwrap();
        let top = want.iter().fold(0.0f64, |a, b| a.max(*b));
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-12 * top, "{g} vs {w}");
        }
        // A range of channels is those channels' rows.
        let part = segment_power(&x, channels, &window, n / 2, 1, 3).unwrap();
        assert_eq!(part, got[n / 2 + 1..]);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let w = [1.0; 8];
        assert!(segment_power(&[0.0; 10], 3, &w, 4, 0, 3).is_err());
        assert!(segment_power(&[0.0; 12], 2, &w, 4, 0, 2).is_err()); // 6 samples < 8
        assert!(segment_power(&[0.0; 32], 2, &w, 0, 0, 2).is_err());
        assert!(segment_power(&[0.0; 32], 2, &w, 4, 1, 1).is_err());
        assert!(segment_power(&[0.0; 32], 2, &w, 4, 0, 3).is_err());
        assert!(segment_power(&[0.0; 32], 2, &[], 4, 0, 2).is_err());
    }
}
