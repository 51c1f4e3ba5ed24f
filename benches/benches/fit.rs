//! Fitting throughput: one fit (13 landmarks, 49 components) per method, and batches of
//! 10,000 fits, sequential and rayon-parallel (one workspace per worker).
//!
//! Uses the released model if `CAFM_MODEL_DIR` is set, else a random model of the same
//! size (printed at start). Before criterion runs, a short same-run calibration prints
//! µs per fit and the ratios to the baselines: Algorithm 1 (`Paper`) for `Exact`, and a
//! naive Algorithm 1 whose shape step solves the primal K × K normal equations
//! (`AᵀA + Λ`, 49 × 49) instead of the 2n × 2n dual.

use std::hint::black_box;
use std::time::{Duration, Instant};

use cafm::fit::{FitOptions, FitResult, FitWorkspace, Fitter, Landmarks, Method};
use cafm_benches::Setup;
use criterion::{BatchSize, Criterion, Throughput};
use rayon::prelude::*;

fn opts(method: Method) -> FitOptions {
    FitOptions {
        method,
        ..FitOptions::default()
    }
}

/// Mean µs per fit over `sets`, repeated for about `budget`.
fn time_per_fit(budget: Duration, sets: &[Landmarks], mut fit: impl FnMut(&Landmarks)) -> f64 {
    let start = Instant::now();
    let mut n = 0usize;
    while start.elapsed() < budget {
        for lm in sets {
            fit(lm);
        }
        n += sets.len();
    }
    start.elapsed().as_secs_f64() * 1e6 / n as f64
}

fn main() {
    let setup = Setup::from_env().expect("bench model");
    println!("bench model: {}", setup.describe());
    let fitter = Fitter::new(&setup.model, &setup.scheme, FitOptions::default()).expect("fitter");
    let one: Vec<Landmarks> = setup.sets(256, 1).into_iter().map(|s| s.0).collect();
    let batch: Vec<Landmarks> = setup.sets(10_000, 2).into_iter().map(|s| s.0).collect();

    // Same-run calibration with ratios.
    let budget = Duration::from_millis(1500);
    let mut ws = FitWorkspace::new();
    let mut out = FitResult::empty();
    let mut us = Vec::new();
    for method in [Method::Paper, Method::Exact] {
        let o = opts(method);
        us.push(time_per_fit(budget, &one, |lm| {
            fitter.fit_into(lm, &o, &mut ws, &mut out).expect("fit");
        }));
    }
    let naive = cafm_benches::naive::NaivePaper::new(&setup.model, &setup.scheme);
    // The baseline computes the same Algorithm 1 (up to rounding): check before timing it.
    let mut max_diff = 0.0f64;
    for lm in &one {
        let p = fitter.fit_with(lm, &opts(Method::Paper)).expect("fit");
        let a = naive.fit(lm);
        max_diff = p
            .alpha
            .iter()
            .zip(&a)
            .fold(max_diff, |m, (x, y)| m.max((x - y).abs()));
    }
    println!(
        "naive baseline vs Paper: max |Δα| = {max_diff:.1e} over {} sets",
        one.len()
    );
    let naive_us = time_per_fit(budget, &one, |lm| {
        black_box(naive.fit(lm));
    });
    println!(
        "calibration: Paper {:.2} µs/fit, Exact {:.2} µs/fit (Exact/Paper = {:.2}), \
         naive primal Algorithm 1 {:.2} µs/fit (naive/Paper = {:.2})",
        us[0],
        us[1],
        us[1] / us[0],
        naive_us,
        naive_us / us[0]
    );

    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();

    let mut g = c.benchmark_group("fit_one");
    g.throughput(Throughput::Elements(1));
    for method in [Method::Paper, Method::Exact] {
        let o = opts(method);
        let mut i = 0;
        let (mut ws, mut out) = (FitWorkspace::new(), FitResult::empty());
        g.bench_function(format!("{method:?}"), |b| {
            b.iter(|| {
                i = (i + 1) % one.len();
                fitter
                    .fit_into(black_box(&one[i]), &o, &mut ws, &mut out)
                    .expect("fit");
                out.objective
            })
        });
    }
    let mut i = 0;
    g.bench_function("naive_primal_paper", |b| {
        b.iter(|| {
            i = (i + 1) % one.len();
            naive.fit(black_box(&one[i]))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("fit_batch_10000");
    g.sample_size(10);
    g.throughput(Throughput::Elements(batch.len() as u64));
    for method in [Method::Paper, Method::Exact] {
        let o = opts(method);
        g.bench_function(format!("{method:?}/sequential"), |b| {
            let (mut ws, mut out) = (FitWorkspace::new(), FitResult::empty());
            b.iter(|| {
                let mut s = 0.0;
                for lm in &batch {
                    fitter.fit_into(lm, &o, &mut ws, &mut out).expect("fit");
                    s += out.objective;
                }
                s
            })
        });
        g.bench_function(format!("{method:?}/rayon"), |b| {
            b.iter_batched(
                || (),
                |()| {
                    batch
                        .par_iter()
                        .map_init(
                            || (FitWorkspace::new(), FitResult::empty()),
                            |(ws, out), lm| {
                                fitter.fit_into(lm, &o, ws, out).expect("fit");
                                out.objective
                            },
                        )
                        .sum::<f64>()
                },
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
    c.final_summary();
}
