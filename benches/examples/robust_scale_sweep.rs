//! The robust losses against one moved landmark, at several loss scales:
//! `CAFM_MODEL_DIR=… cargo run --release -p cafm-benches --example robust_scale_sweep -- [LAMBDA] [SETS] [SCALE…]`
//! (default λ = 50, 1000 sets, scales 1.5 2 3 px).
//!
//! The sets are the bench model's cafm13 landmarks with α from the prior eq. 8 implies for
//! λ and 1 px noise (αⱼ ~ N(0, σⱼ²/λ)), random poses and 1 px noise; every fifth set also
//! has one landmark moved 30–80 px. For each scale it prints the mean projected-mesh error
//! (px, every vertex against the true projection) of the plain, Cauchy, Huber and
//! Geman–McClure fits on
//! the corrupted sets, as a ratio to the plain fit of the same sets uncorrupted (the
//! robustness test's bound is 1.3 for Cauchy at the default scale), how often the moved
//! landmark got the smallest robust weight, and the clean sets' change against the plain
//! fit.

use cafm::fit::{Fitter, Loss};
use cafm_benches::Setup;
use cafm_benches::robust::{mesh_error, move_one, options, prior_sets, projected_mesh};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    if let Err(e) = run() {
        eprintln!("robust_scale_sweep: {e}");
        std::process::exit(1);
    }
}

/// Sums over one kind of set: plain, Cauchy, Huber, Geman–McClure.
#[derive(Default)]
struct Tally {
    error: [f64; 4],
    sets: usize,
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let lambda: f64 = args.next().map_or(Ok(50.0), |s| s.parse())?;
    let count: usize = args.next().map_or(Ok(1000), |s| s.parse())?;
    let mut scales: Vec<f64> = args.map(|s| s.parse()).collect::<Result<_, _>>()?;
    if scales.is_empty() {
        scales = vec![1.5, 2.0, 3.0];
    }
    let setup = Setup::from_env()?;
    println!("{}, λ = {lambda}, {count} sets", setup.describe());
    let fitter = Fitter::new(&setup.model, &setup.scheme, options(lambda, Loss::Squared))?;
    let sets = prior_sets(&setup, count, 28, lambda);
    for scale in scales {
        let losses = [
            Loss::Squared,
            Loss::Cauchy { scale },
            Loss::Huber { scale },
            Loss::GemanMcClure { scale },
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let (mut corrupted, mut clean) = (Tally::default(), Tally::default());
        let mut uncorrupted = 0.0;
        let mut least = [0usize; 4];
        for (n, (lm, alpha, camera)) in sets.iter().enumerate() {
            let truth = projected_mesh(&setup.model, alpha, camera);
            if n % 5 != 0 {
                for (e, &loss) in clean.error.iter_mut().zip(&losses) {
                    *e += mesh_error(
                        &setup.model,
                        &fitter.fit_with(lm, &options(lambda, loss))?,
                        &truth,
                    );
                }
                clean.sets += 1;
                continue;
            }
            let plain = fitter.fit_with(lm, &options(lambda, Loss::Squared))?;
            uncorrupted += mesh_error(&setup.model, &plain, &truth);
            let mut bad = lm.clone();
            let moved = move_one(&mut bad, &mut rng).ok_or("a set without landmarks")?;
            for (l, &loss) in losses.iter().enumerate() {
                let fit = fitter.fit_with(&bad, &options(lambda, loss))?;
                corrupted.error[l] += mesh_error(&setup.model, &fit, &truth);
                let w = |j: usize| fit.robust_weights[j].unwrap_or(f64::NAN);
                if (0..bad.points.len()).all(|j| w(moved) <= w(j)) {
                    least[l] += 1;
                }
            }
            corrupted.sets += 1;
        }
        let (nc, nk) = (corrupted.sets, clean.sets);
        let base = uncorrupted / nc.max(1) as f64;
        let [p, c, h, g] = corrupted.error.map(|e| e / nc.max(1) as f64);
        let [kp, kc, kh, kg] = clean.error.map(|e| e / nk.max(1) as f64);
        println!(
            "scale {scale} px: {nc} corrupted sets: plain {p:.2} px ({:.2}×), Cauchy {c:.2} \
             ({:.2}×), Huber {h:.2} ({:.2}×), Geman–McClure {g:.2} ({:.2}×) against {base:.2} \
             px uncorrupted; moved point weighted least: Cauchy {}/{nc}, Huber {}/{nc}, \
             Geman–McClure {}/{nc}; {nk} clean sets: plain {kp:.3} px, Cauchy {:+.1} %, Huber \
             {:+.1} %, Geman–McClure {:+.1} %",
            p / base,
            c / base,
            h / base,
            g / base,
            least[1],
            least[2],
            least[3],
            100.0 * (kc / kp - 1.0),
            100.0 * (kh / kp - 1.0),
            100.0 * (kg / kp - 1.0),
        );
    }
    Ok(())
}
