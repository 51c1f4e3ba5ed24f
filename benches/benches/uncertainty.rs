//! The cost of the extras beside the plain `Exact` fit (13 landmarks, 49 components):
//! the Laplace posterior (`fit_with_uncertainty`, and the per-vertex RMS sd of all
//! vertices), the robust losses (on clean sets and on sets with one point moved 50 px),
//! and a 5-image group fit against the 5 single fits it starts from.
//!
//! Uses the released model if `CAFM_MODEL_DIR` is set, else a random model of the same
//! size. A same-run calibration prints µs per fit and the ratio to the plain `Exact` fit
//! before criterion runs: `cargo bench -p cafm-benches --bench uncertainty`.

use std::hint::black_box;
use std::time::Duration;

use cafm::fit::{FitOptions, Fitter, LandmarkNoise, Landmarks, Loss};
use cafm_benches::{Setup, time_per};
use criterion::{Criterion, Throughput};

fn with_loss(loss: Loss) -> FitOptions {
    FitOptions {
        loss,
        ..FitOptions::default()
    }
}

fn main() {
    let setup = Setup::from_env().expect("bench model");
    println!("bench model: {}", setup.describe());
    let fitter = Fitter::new(&setup.model, &setup.scheme, FitOptions::default()).expect("fitter");
    let sets: Vec<Landmarks> = setup.sets(250, 3).into_iter().map(|s| s.0).collect();
    // The same sets with landmark (i mod 13) moved 50 px.
    let moved: Vec<Landmarks> = sets
        .iter()
        .enumerate()
        .map(|(i, lm)| {
            let mut lm = lm.clone();
            if let Some(p) = lm.points[i % 13].as_mut() {
                p[0] += 50.0;
            }
            lm
        })
        .collect();
    // Groups of 5 consecutive sets as photos of one object (timing only: their shapes
    // differ, which makes the joint problem no easier).
    let groups: Vec<&[Landmarks]> = sets.chunks_exact(5).collect();
    let plain = FitOptions::default();
    let noise = LandmarkNoise::default();

    let budget = Duration::from_millis(1500);
    let n = sets.len();
    let base = time_per(budget, n, |i| {
        black_box(fitter.fit_with(&sets[i], &plain).expect("fit"));
    });
    let rows: Vec<(&str, f64)> = vec![
        (
            "fit_with_uncertainty",
            time_per(budget, n, |i| {
                black_box(
                    fitter
                        .fit_with_uncertainty(&sets[i], &plain, noise)
                        .expect("fit"),
                );
            }),
        ),
        (
            "fit_with_uncertainty + vertex_rms_sd (1256 vertices)",
            time_per(budget, n, |i| {
                let (_, p) = fitter
                    .fit_with_uncertainty(&sets[i], &plain, noise)
                    .expect("fit");
                black_box(p.vertex_rms_sd(&setup.model).expect("sd"));
            }),
        ),
        (
            "Huber (3 px), clean sets",
            time_per(budget, n, |i| {
                black_box(
                    fitter
                        .fit_with(&sets[i], &with_loss(Loss::HUBER))
                        .expect("fit"),
                );
            }),
        ),
        (
            "Cauchy (3 px), clean sets",
            time_per(budget, n, |i| {
                black_box(
                    fitter
                        .fit_with(&sets[i], &with_loss(Loss::CAUCHY))
                        .expect("fit"),
                );
            }),
        ),
        (
            "Cauchy (3 px), one point moved 50 px",
            time_per(budget, n, |i| {
                black_box(
                    fitter
                        .fit_with(&moved[i], &with_loss(Loss::CAUCHY))
                        .expect("fit"),
                );
            }),
        ),
        (
            "group of 5 (per image)",
            time_per(budget, groups.len(), |i| {
                black_box(fitter.fit_group(groups[i]).expect("fit"));
            }) / 5.0,
        ),
    ];
    println!("calibration: plain Exact {base:.2} µs/fit");
    for (name, us) in &rows {
        println!(
            "calibration: {name}: {us:.2} µs/fit ({:.2}× plain Exact)",
            us / base
        );
    }

    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    let mut g = c.benchmark_group("fit_one_extras");
    g.throughput(Throughput::Elements(1));
    let mut i = 0;
    g.bench_function("Exact", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            fitter.fit_with(black_box(&sets[i]), &plain).expect("fit")
        })
    });
    g.bench_function("Exact+uncertainty", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            fitter
                .fit_with_uncertainty(black_box(&sets[i]), &plain, noise)
                .expect("fit")
        })
    });
    for (name, loss, data) in [
        ("Huber", Loss::HUBER, &sets),
        ("Cauchy", Loss::CAUCHY, &sets),
        ("Cauchy/moved_point", Loss::CAUCHY, &moved),
    ] {
        let o = with_loss(loss);
        g.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % n;
                fitter.fit_with(black_box(&data[i]), &o).expect("fit")
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("fit_group_5");
    g.throughput(Throughput::Elements(5));
    let mut j = 0;
    g.bench_function("group", |b| {
        b.iter(|| {
            j = (j + 1) % groups.len();
            fitter.fit_group(black_box(groups[j])).expect("fit")
        })
    });
    g.bench_function("5_single_fits", |b| {
        b.iter(|| {
            j = (j + 1) % groups.len();
            groups[j]
                .iter()
                .map(|lm| fitter.fit_with(lm, &plain).expect("fit").objective)
                .sum::<f64>()
        })
    });
    g.finish();
    c.final_summary();
}
