//! Issue 28's label-swap recall: `CAFM_MODEL_DIR=… cargo run --release -p cafm-benches
//! --example swap_recall -- [ROWS]` (default 1000 per scheme).
//!
//! Synthetic rows of the released model for `cafm13` and `cat9` (α from the prior of the
//! model's default λ with 1 px noise, the benches' random cameras: yaw ±60°, pitch ±30°,
//! roll ±30°; 1 px noise). Each row is checked clean and with each planted swap of the
//! scheme's `Symmetry` (eyes, ears, the whole mirror). Prints per scheme the share of clean
//! rows flagged and, per swap, the share found (flagged with that swap's name) and flagged
//! at all, at `SWAP_RATIO`.

use cafm::fit::{FitOptions, Fitter, Landmarks, SWAP_RATIO};
use cafm::model::{LandmarkScheme, MorphableModel, Symmetry};
use cafm_benches::random_camera;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

fn main() {
    if let Err(e) = run() {
        eprintln!("swap_recall: {e}");
        std::process::exit(1);
    }
}

type Error = Box<dyn std::error::Error + Send + Sync>;

fn swapped(lm: &Landmarks, pi: &[usize]) -> Landmarks {
    Landmarks {
        points: pi.iter().map(|&j| lm.points[j]).collect(),
        weights: pi.iter().map(|&j| lm.weights[j]).collect(),
    }
}

/// One row's outcome: the clean row flagged, then per hypothesis (found by name, flagged).
type RowOutcome = (bool, Vec<(bool, bool)>);

fn run() -> Result<(), Error> {
    let rows: usize = std::env::args().nth(1).map_or(Ok(1000), |s| s.parse())?;
    let model = MorphableModel::load(std::path::Path::new(&std::env::var("CAFM_MODEL_DIR")?))?;
    let options = FitOptions::for_model(&model);
    println!("released model, {rows} rows per scheme, flag ratio {SWAP_RATIO}");
    for name in ["cafm13", "cat9"] {
        let scheme = LandmarkScheme::builtin(name).ok_or("scheme")?;
        let symmetry = Symmetry::builtin(&scheme).ok_or("no pairs")?;
        let fitter = Fitter::new(&model, &scheme, options)?;
        let lambda = fitter.lambda(&options);
        let hyps = symmetry.hypotheses(scheme.len());
        let names: Vec<String> = hyps.iter().map(|(n, _)| n.clone()).collect();
        let per_row: Vec<Result<RowOutcome, Error>> = (0..rows)
            .into_par_iter()
            .map(|r| {
                let mut rng = ChaCha8Rng::seed_from_u64(1_000 + r as u64);
                let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
                let alpha: Vec<f64> = model
                    .sigma()
                    .iter()
                    .map(|s| s / lambda.sqrt() * normal())
                    .collect();
                let noise: Vec<f64> = (0..2 * scheme.len()).map(|_| normal()).collect();
                let camera = random_camera(&mut ChaCha8Rng::seed_from_u64(7_000 + r as u64));
                let pts = model.landmarks(&scheme, &alpha)?;
                let lm = Landmarks::new(
                    pts.iter()
                        .enumerate()
                        .map(|(i, &x)| {
                            let p = camera.project(x);
                            Some([p[0] + noise[2 * i], p[1] + noise[2 * i + 1]])
                        })
                        .collect(),
                );
                let fit = fitter.fit(&lm)?;
                let clean = fitter.check_swaps(&lm, &fit, &symmetry, &options)?;
                let mut found = Vec::new();
                for (h, pi) in &hyps {
                    let bad = swapped(&lm, pi);
                    let bad_fit = fitter.fit(&bad)?;
                    let c = fitter.check_swaps(&bad, &bad_fit, &symmetry, &options)?;
                    let flag = c.flagged();
                    found.push((flag.is_some_and(|f| &f.name == h), flag.is_some()));
                }
                Ok((clean.flagged().is_some(), found))
            })
            .collect();
        let mut clean = 0;
        let mut found = vec![(0, 0); names.len()];
        for r in per_row {
            let (c, f) = r?;
            clean += usize::from(c);
            for (k, (named, any)) in f.into_iter().enumerate() {
                found[k].0 += usize::from(named);
                found[k].1 += usize::from(any);
            }
        }
        let pct = |n: usize| 100.0 * n as f64 / rows as f64;
        let found: Vec<String> = names
            .iter()
            .zip(&found)
            .map(|(n, &(named, any))| {
                format!("{n} {:.1} % named ({:.1} % flagged)", pct(named), pct(any))
            })
            .collect();
        println!(
            "{name} (λ = {lambda}): clean rows flagged {:.2} %; planted: {}",
            pct(clean),
            found.join(", ")
        );
    }
    Ok(())
}
