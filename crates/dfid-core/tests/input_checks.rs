//! Property tests of the core's input checks: whatever sizes, lengths and values a caller
//! passes, an entry point returns a result or an `Error`; it never panics, aborts or loops.

use dfid_core::error::Error;
use dfid_core::{fir, fxlms, lms, rainflow, slew, srs};
use proptest::prelude::*;

fn never(_: ()) -> bool {
    false
}

/// A length near `n`: exact, one short, one long, or empty.
fn near(n: usize) -> impl Strategy<Value = usize> {
    prop_oneof![Just(n), Just(n.saturating_sub(1)), Just(n + 1), Just(0)]
}

fn values(len: usize, poison: Option<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = (0..len)
        .map(|i| ((i * 7919) % 97) as f64 / 48.0 - 1.0)
        .collect();
    if let (Some(p), Some(first)) = (poison, v.first_mut()) {
        *first = p;
    }
    v
}

fn poison() -> impl Strategy<Value = Option<f64>> {
    prop_oneof![Just(None), Just(Some(f64::NAN)), Just(Some(f64::INFINITY))]
}

/// Sizes a caller might pass by mistake: small ones, and ones no machine can hold.
fn size() -> impl Strategy<Value = usize> {
    prop_oneof![
        0usize..6,
        Just(1usize << 40),
        Just(usize::MAX / 2),
        Just(usize::MAX)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 400,
        failure_persistence: None, // a failure prints its minimal input; nothing is written
        ..ProptestConfig::default()
    })]

    #[test]
    fn lms_refuses_or_fits(
        m in 0usize..4, n in 0usize..4, q in size(), passes in size(),
        k in 1usize..40, dx in near(0), dd in near(0), bad in poison(),
    ) {
        let x = values(k * m + dx, bad);
        let d = values(k * n + dd, None);
        let opts = lms::Options {
            mu: 0.01,
            variant: lms::Variant::Normalized { eps: 1e-12 },
            leakage: 0.0,
            passes,
            score_passes: true,
        };
        // Only sizes a test can run to the end are allowed to succeed.
        let small = q < 64 && passes < 64;
        match lms::identify(&x, &d, m, n, q, &opts, &mut || never(())) {
            Ok(fit) => {
                prop_assert!(small && bad.is_none());
                prop_assert_eq!(fit.taps.len(), n * m * q);
            }
            Err(Error::Interrupted) => prop_assert!(false, "nothing interrupted"),
            Err(_) => {}
        }
    }

    #[test]
    fn fir_filters_or_refuses(
        m in 1usize..4, n in 1usize..4, q in 1usize..8, k in 0usize..30, extra in near(0),
        bad in poison(), zi_len in near(0),
    ) {
        let taps = values(n * m * q, bad);
        match fir::FirBank::new(&taps, n, m, q) {
            Err(e) => prop_assert!(bad.is_some(), "{e}"),
            Ok(bank) => {
                let x = values(k * m + extra, None);
                let zi = values((q - 1) * m + zi_len, None);
                let out = bank.apply(&x, Some(&zi), &mut || never(()));
                prop_assert_eq!(out.is_ok(), x.len() % m == 0 && zi_len == 0);
            }
        }
    }

    #[test]
    fn fxlms_inverse_refuses_or_adapts(
        l in size(), passes in size(), delay in 0usize..50, k in 1usize..40, bad in poison(),
    ) {
        let bank = fir::FirBank::new(&[0.0, 1.0, 0.5], 1, 1, 3).unwrap();
        let r = values(k, bad);
        let small = l < 64 && passes < 64;
        if let Ok(inv) = fxlms::inverse(&bank, &r, l, delay, 0.01, passes, &mut || never(())) {
            prop_assert!(small && bad.is_none() && delay < k && inv.nee.len() == passes);
        }
    }

    #[test]
    fn srs_rainflow_and_rate_limits_refuse_bad_values(
        len in 0usize..60, bad in poison(), f in prop_oneof![Just(0.0), Just(-5.0), Just(10.0),
            Just(f64::NAN), Just(1e9)], fs in prop_oneof![Just(0.0), Just(1000.0), Just(f64::INFINITY)],
        step in prop_oneof![Just(0.1), Just(-1.0), Just(f64::NAN)], channels in 1usize..3,
    ) {
        let x = values(len, bad);
        let _ = srs::peaks(&x, fs, &[f], 10.0);
        let _ = rainflow::count(&x);
        let _ = rainflow::pseudo_damage(&x, 5.0);
        let mut u = values(len * channels, bad);
        let steps = vec![step; channels];
        let bounds = (vec![-1.0; channels], vec![1.0; channels]);
        let limited = slew::nearest_within(&mut u, &bounds.0, &bounds.1, &steps, &mut || false);
        if bad.is_none() && len > 0 && step > 0.0 {
            prop_assert!(limited.is_ok());
        }
    }
}

/// The cases proptest found: a tap count of `usize::MAX` overflowed the window width
/// `k + q - 1` before the allocation could refuse it.
#[test]
fn the_largest_tap_count_is_refused_not_overflowed() {
    let opts = lms::Options {
        mu: 0.01,
        variant: lms::Variant::Plain,
        leakage: 0.0,
        passes: 1,
        score_passes: false,
    };
    let fit = lms::identify(&[0.5], &[0.5], 1, 1, usize::MAX, &opts, &mut || never(()));
    assert!(matches!(fit, Err(Error::Parameter(_))));
    let bank = fir::FirBank::new(&[0.0, 1.0, 0.5], 1, 1, 3).unwrap();
    let inv = fxlms::inverse(&bank, &[0.5], usize::MAX, 0, 0.01, 1, &mut || never(()));
    assert!(matches!(inv, Err(Error::Parameter(_))));
}
