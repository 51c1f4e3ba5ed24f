//! The cost of the guarded leave-one-out fits `evaluate` and `calibrate-scheme` run
//! (`Fitter::leave_one_out`: each fit also started from the whole fit's turned cameras
//! and the other fits' cameras) against the fresh fits alone (one `fit_into` per
//! left-out landmark), on the same rows in the same run: 200 sets of 13 landmarks, α from
//! the prior of λ = 3000, 1 px noise.
//!
//! Uses the released model if `CAFM_MODEL_DIR` is set, else a random model of the same
//! size. A same-run calibration prints µs per row and the ratio before criterion runs:
//! `cargo bench -p cafm-benches --bench leave_one_out`.

use std::hint::black_box;
use std::time::Duration;

use cafm::fit::{FitOptions, FitResult, FitWorkspace, Fitter, Landmarks};
use cafm_benches::robust::prior_sets;
use cafm_benches::{Setup, time_per};
use criterion::{Criterion, Throughput};

/// The fresh fits alone: what the leave-one-out pass ran before the guard.
fn fresh(
    fitter: &Fitter,
    lm: &Landmarks,
    o: &FitOptions,
    ws: &mut FitWorkspace,
    out: &mut FitResult,
) {
    let mut l = lm.clone();
    for j in 0..lm.points.len() {
        let u = l.points[j].take();
        black_box(fitter.fit_into(&l, o, ws, out).is_ok());
        l.points[j] = u;
    }
}

fn main() {
    let setup = Setup::from_env().expect("bench model");
    println!("bench model: {}", setup.describe());
    let budget = Duration::from_millis(1500);
    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let o = FitOptions {
        lambda: Some(3000.0),
        ..FitOptions::for_model(&setup.model)
    };
    let fitter = Fitter::new(&setup.model, &setup.scheme, o).expect("fitter");
    let sets: Vec<Landmarks> = prior_sets(&setup, 200, 41, 3000.0)
        .into_iter()
        .map(|(lm, _, _)| lm)
        .collect();
    let n = sets.len();
    let (mut ws, mut out) = (FitWorkspace::new(), FitResult::empty());
    let t_fresh = time_per(budget, n, |i| {
        fresh(&fitter, &sets[i], &o, &mut ws, &mut out)
    });
    let t_guard = time_per(budget, n, |i| {
        black_box(fitter.leave_one_out(&sets[i], &o, &mut ws));
    });
    println!(
        "calibration: fresh fits {t_fresh:.1} µs/row, guarded {t_guard:.1} µs/row ({:.2}×)",
        t_guard / t_fresh
    );
    let mut g = c.benchmark_group("leave_one_out");
    g.throughput(Throughput::Elements(1));
    let mut i = 0;
    g.bench_function("fresh", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            fresh(&fitter, &sets[i], &o, &mut ws, &mut out)
        })
    });
    g.bench_function("guarded", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            fitter.leave_one_out(black_box(&sets[i]), &o, &mut ws)
        })
    });
    g.finish();
    c.final_summary();
}
