//! criterion benchmarks of the dfid-core hot loops (not tests: nothing here asserts a time).
//!
//! `cargo bench -p dfid-benches`; per-element figures are in the throughput column.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dfid_core::fir::FirBank;
use dfid_core::lms::{self, Options, Variant};
use dfid_core::plant::{self, ContinuousStateSpace, FeedbackChannel, LurePlant, Nonlinearity};
use dfid_core::slew;

const K: usize = 25_000;
const Q: usize = 1_000;

fn noise(len: usize, mut s: u64) -> Vec<f64> {
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn decaying(len: usize, seed: u64) -> Vec<f64> {
    noise(len, seed)
        .into_iter()
        .enumerate()
        .map(|(i, v)| v * (-(i as f64) / (len as f64 / 5.0)).exp())
        .collect()
}

fn lms_pass(c: &mut Criterion) {
    let x = noise(K, 1);
    let bank = FirBank::new(&decaying(Q, 2), 1, 1, Q).unwrap();
    let d = bank.apply(&x, None, &mut || false).unwrap().0;
    let opts = Options {
        mu: 0.5 * lms::step_bound(&x, 1, Q).unwrap(),
        variant: Variant::Plain,
        leakage: 0.0,
        passes: 1,
        score_passes: false,
    };
    let mut g = c.benchmark_group("lms_identify");
    g.throughput(Throughput::Elements((K * Q) as u64)); // sample·taps
    g.sample_size(20);
    g.bench_function("one pass K=25000 Q=1000", |b| {
        b.iter(|| lms::identify(black_box(&x), &d, 1, 1, Q, &opts, &mut || false).unwrap());
    });
    g.finish();
}

fn fir_apply(c: &mut Criterion) {
    let (n, m) = (3, 2);
    let x = noise(K * m, 3);
    let bank = FirBank::new(&decaying(n * m * Q, 4), n, m, Q).unwrap();
    let mut g = c.benchmark_group("fir_apply");
    g.throughput(Throughput::Elements((K * n * m * Q) as u64)); // sample·path·taps
    g.sample_size(20);
    g.bench_function("3x2 bank K=25000 Q=1000", |b| {
        b.iter(|| bank.apply(black_box(&x), None, &mut || false).unwrap());
    });
    g.finish();
}

fn harsh_cubic(substeps: usize) -> LurePlant {
    let (m, k, b) = (200.0, 6.5e4, 3e3);
    let linear = ContinuousStateSpace::new(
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
    .unwrap();
    let spring = FeedbackChannel {
        state_weights: vec![1.0, 0.0],
        input_weights: vec![0.0],
        nonlinearity: Nonlinearity::Polynomial(vec![0.0, 0.0, 3e5, 2.5e7]),
        state_injection: vec![0.0, -1.0 / m],
        output_injection: vec![0.0],
    };
    LurePlant::new(linear, vec![spring]).unwrap()
}

fn plant_stepping(c: &mut Criterion) {
    let u: Vec<f64> = noise(K, 5)
        .into_iter()
        .map(|v| 6000.0 * v - 5000.0)
        .collect();
    let mut g = c.benchmark_group("plant_simulate");
    g.throughput(Throughput::Elements(K as u64)); // samples
    for substeps in [4, 8] {
        let mut p = harsh_cubic(substeps);
        g.bench_function(format!("harsh cubic, {substeps} RK4 substeps"), |b| {
            b.iter(|| {
                plant::Plant::reset(&mut p);
                plant::simulate(&mut p, black_box(&u), &mut || false).unwrap()
            });
        });
    }
    g.finish();
}

/// The nearest drive within the limits: a random walk over the stroke and the rate in a few
/// percent of its samples (the clip's usual case), and white noise over both everywhere.
fn nearest_within(c: &mut Criterion) {
    let k = 1_200_000;
    let walk: Vec<f64> = noise(k, 5)
        .into_iter()
        .scan(0.0, |s, v| {
            *s = 0.999 * *s + 0.01 * v;
            Some(*s)
        })
        .collect();
    let mut g = c.benchmark_group("nearest_within");
    g.throughput(Throughput::Elements(k as u64)); // samples
    g.sample_size(10);
    for (name, x, hi, step) in [
        ("walk K=1.2M, sparse violations", walk, 0.15, 0.0048),
        (
            "noise K=1.2M, violations everywhere",
            noise(k, 6),
            0.2,
            1e-4,
        ),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut u = x.clone();
                slew::nearest_within(black_box(&mut u), &[-hi], &[hi], &[step], &mut || false)
                    .unwrap();
                u
            });
        });
    }
    g.finish();
}

criterion_group!(benches, lms_pass, fir_apply, plant_stepping, nearest_within);
criterion_main!(benches);
