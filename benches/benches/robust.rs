//! The cost of a robust fit (issue 28's fresh leave-one-out starts) against the plain
//! `Exact` fit of the same sets, in the same run: Cauchy and Huber at the default 3 px,
//! Geman–McClure at its default 5 px, on
//! the prior sets of λ = 18, 50 and 3000 (13 landmarks, 49 components, α from the prior eq.
//! 8 implies for λ and 1 px noise), every fifth set with one point moved 30–80 px.
//!
//! Uses the released model if `CAFM_MODEL_DIR` is set, else a random model of the same
//! size. A same-run calibration prints µs per fit and the ratio to the plain `Exact` fit
//! before criterion runs: `cargo bench -p cafm-benches --bench robust`. The `_fit_many`
//! entries fit the 200 sets as one `Fitter::fit_many` batch (Cauchy's leave-one-out fits
//! in the lanes; criterion's throughput is per row).

use std::hint::black_box;
use std::time::Duration;

use cafm::fit::{Fitter, Landmarks, Loss};
use cafm_benches::robust::{move_one, options, prior_sets};
use cafm_benches::{Setup, time_per};
use criterion::{Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let setup = Setup::from_env().expect("bench model");
    println!("bench model: {}", setup.describe());
    let budget = Duration::from_millis(1500);
    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    for lambda in [18.0, 50.0, 3000.0] {
        let fitter = Fitter::new(&setup.model, &setup.scheme, options(lambda, Loss::Squared))
            .expect("fitter");
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let sets: Vec<Landmarks> = prior_sets(&setup, 200, 30, lambda)
            .into_iter()
            .enumerate()
            .map(|(i, (mut lm, _, _))| {
                if i % 5 == 0 {
                    move_one(&mut lm, &mut rng);
                }
                lm
            })
            .collect();
        let n = sets.len();
        let runs = [
            ("Exact", Loss::Squared),
            ("Huber", Loss::HUBER),
            ("Cauchy", Loss::CAUCHY),
            ("GemanMcClure", Loss::GEMAN_MCCLURE),
        ];
        let us: Vec<f64> = runs
            .iter()
            .map(|&(_, loss)| {
                let o = options(lambda, loss);
                time_per(budget, n, |i| {
                    black_box(fitter.fit_with(&sets[i], &o).expect("fit"));
                })
            })
            .collect();
        for ((name, _), t) in runs.iter().zip(&us) {
            println!(
                "calibration: λ = {lambda}: {name}: {t:.2} µs/fit ({:.2}× plain Exact)",
                t / us[0]
            );
        }
        // The batch path (`fit_many`): Cauchy's leave-one-out fits run through the lanes.
        let batch: Vec<f64> = [Loss::Squared, Loss::CAUCHY]
            .iter()
            .map(|&loss| {
                let o = options(lambda, loss);
                time_per(budget, 1, |_| {
                    black_box(fitter.fit_many(&sets, &o));
                }) / n as f64
            })
            .collect();
        println!(
            "calibration: λ = {lambda}: fit_many: Exact {:.2} µs/row, Cauchy {:.2} µs/row \
             ({:.2}× fit_many Exact, {:.2}× single-row Exact)",
            batch[0],
            batch[1],
            batch[1] / batch[0],
            batch[1] / us[0]
        );
        let mut g = c.benchmark_group(format!("robust_lambda_{lambda}"));
        g.throughput(Throughput::Elements(1));
        for (name, loss) in runs {
            let o = options(lambda, loss);
            let mut i = 0;
            g.bench_function(name, |b| {
                b.iter(|| {
                    i = (i + 1) % n;
                    fitter.fit_with(black_box(&sets[i]), &o).expect("fit")
                })
            });
        }
        for (name, loss) in [
            ("Exact_fit_many", Loss::Squared),
            ("Cauchy_fit_many", Loss::CAUCHY),
        ] {
            let o = options(lambda, loss);
            g.throughput(Throughput::Elements(n as u64));
            g.bench_function(name, |b| b.iter(|| fitter.fit_many(black_box(&sets), &o)));
        }
        g.finish();
    }
    c.final_summary();
}
