//! The cheapest cut of a record into kept and dropped windows, when every stretch dropped
//! costs a join and must be long enough to hold one.

use crate::error::{check_finite, check_len, Error, Result};

/// The windows to keep that minimise the summed `cost` of the kept windows plus `gap_cost`
/// for every gap (a run of dropped windows), every gap at least `min_gap` windows long and
/// every `must` window kept. The record is taken as kept just before its first window and
/// just after its last, so a gap at either end costs and must fit a join too. Ties keep.
///
/// An exact dynamic programme over the chain, `O(windows)` in time and memory: the value of
/// keeping window `i` is its cost plus the cheaper of keeping `i - 1` or closing a gap there;
/// a gap that has reached `min_gap` windows can only grow, and one that has not is the kept
/// value `min_gap` windows back, so the short gaps need no state of their own.
pub fn cheapest_cut(
    cost: &[f64],
    must: &[bool],
    min_gap: usize,
    gap_cost: f64,
) -> Result<Vec<bool>> {
    check_finite("cost", cost)?;
    check_len("must", must.len(), cost.len())?;
    if !(gap_cost.is_finite() && gap_cost >= 0.0) {
        return Err(Error::Parameter(format!(
            "the cost of a gap must be finite and ≥ 0, got {gap_cost}"
        )));
    }
    let (n, g) = (cost.len(), min_gap.max(1));
    // kept[t], gap[t]: the cheapest record up to window t - 1 that keeps it, or that ends in
    // a gap of g windows or more; t = 0 is the kept start before the first window.
    let mut kept = vec![0.0; n + 1];
    let mut gap = vec![f64::INFINITY; n + 1];
    let mut closes = vec![false; n + 1]; // kept[t] closes a gap at t - 1
    let mut grows = vec![false; n + 1]; // gap[t] extends gap[t - 1] (else it opens at t - g)
    let mut last_must: Option<usize> = None;
    for i in 0..n {
        let t = i + 1;
        let close = gap[t - 1] + gap_cost;
        closes[t] = close < kept[t - 1];
        kept[t] = cost[i] + if closes[t] { close } else { kept[t - 1] };
        if must[i] {
            last_must = Some(i);
            continue;
        }
        let opens = if t >= g && last_must.is_none_or(|m| m + g < t) {
            kept[t - g]
        } else {
            f64::INFINITY
        };
        grows[t] = gap[t - 1] <= opens;
        gap[t] = if grows[t] { gap[t - 1] } else { opens };
    }
    let mut keep = vec![false; n];
    let mut in_gap = gap[n] + gap_cost < kept[n];
    let mut t = n;
    while t > 0 {
        if !in_gap {
            keep[t - 1] = true;
            in_gap = closes[t];
            t -= 1;
        } else if grows[t] {
            t -= 1;
        } else {
            t -= g; // windows t - g .. t - 1 dropped, the one before them kept
            in_gap = false;
        }
    }
    Ok(keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_signals::uniform;

    /// The cost of `keep` and whether its gaps are all long enough, by definition.
    fn literal(cost: &[f64], must: &[bool], keep: &[bool], g: usize, gap_cost: f64) -> Option<f64> {
        let mut total = 0.0;
        let mut run = 0;
        for i in 0..=cost.len() {
            if i < cost.len() && !keep[i] {
                if must[i] {
                    return None;
                }
                run += 1;
                continue;
            }
            if run > 0 {
                if run < g.max(1) {
                    return None;
                }
                total += gap_cost;
                run = 0;
            }
            if i < cost.len() {
                total += cost[i];
            }
        }
        Some(total)
    }

    #[test]
    fn the_programme_finds_the_cheapest_of_every_cut() {
        for seed in 1..200u64 {
            let n = 1 + (seed as usize % 12);
            let cost: Vec<f64> = uniform(n, seed).iter().map(|v| 2.0 * v).collect();
            let must: Vec<bool> = uniform(n, seed + 1000).iter().map(|v| *v > 0.35).collect();
            let (g, gap_cost) = (seed as usize % 4, (seed % 5) as f64 * 0.3);
            let got = cheapest_cut(&cost, &must, g, gap_cost).unwrap();
            let mine = literal(&cost, &must, &got, g, gap_cost).expect("a valid cut");
            let best = (0..1u32 << n)
                .filter_map(|bits| {
                    let keep: Vec<bool> = (0..n).map(|i| bits >> i & 1 == 1).collect();
                    literal(&cost, &must, &keep, g, gap_cost)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                (mine - best).abs() < 1e-12,
                "seed {seed}: {mine} against {best}"
            );
        }
    }

    #[test]
    fn a_gap_too_short_for_its_join_is_kept_and_ties_keep() {
        // Dropping the middle three saves 3 for a join of 1, but a gap needs 4 windows.
        let cost = [0.0, 1.0, 1.0, 1.0, 0.0];
        let ends = [true, false, false, false, true];
        assert_eq!(cheapest_cut(&cost, &ends, 4, 1.0).unwrap(), [true; 5]);
        assert_eq!(cheapest_cut(&cost, &ends, 3, 1.0).unwrap(), ends);
        // Without the ends kept, the first four windows are a gap of their own.
        assert_eq!(
            cheapest_cut(&cost, &[false; 5], 4, 1.0).unwrap(),
            [false, false, false, false, true]
        );
        assert_eq!(
            cheapest_cut(&[1.0, 1.0], &[false; 2], 1, 2.0).unwrap(),
            [true; 2]
        );
        assert_eq!(cheapest_cut(&[], &[], 3, 1.0).unwrap(), Vec::<bool>::new());
    }

    #[test]
    fn bad_arguments_are_refused() {
        assert!(cheapest_cut(&[f64::NAN], &[false], 1, 0.0).is_err());
        assert!(cheapest_cut(&[1.0], &[false, true], 1, 0.0).is_err());
        assert!(cheapest_cut(&[1.0], &[false], 1, -1.0).is_err());
        assert!(cheapest_cut(&[1.0], &[false], 1, f64::INFINITY).is_err());
    }
}
