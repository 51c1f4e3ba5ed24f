//! Issue 28's basin check of the plain fits on the CAT annotations: is cafm's `Exact`
//! result the lowest minimum of eq. 8 that an independent multi-start minimiser finds
//! (`cafm_benches::basins`: LM over (ω, log f, t, α) from a 45-start yaw × pitch × roll
//! grid, from cafm's `Paper` solution and from `Exact`'s own), and is it stationary?
//!
//! `CAFM_MODEL_DIR=… CAFM_CAT9_DIR=… cargo run --release -p cafm-benches --example
//! plain_basins -- [SCHEME] [lolo [unguarded]] [ROWS]`: SCHEME `cat9` (default, the shipped one
//! `evaluate` uses) or `cat9-vertex` (`calibrate-scheme`'s start); `lolo` checks the
//! 8-point fits with each landmark left out in turn (what `evaluate` and
//! `calibrate-scheme` run, `Fitter::leave_one_out`; `unguarded`: the fresh fits alone)
//! instead of the 9-point fits.
//!
//! Prints the rows whose `Exact` result is above the lowest minimum by more than 1e-9
//! relative, the largest gap and decrement, and the counts.

use cafm::camera::ImageFrame;
use cafm::dataset::{InputFormat, LandmarkReader};
use cafm::fit::{FitOptions, FitWorkspace, Fitter, Landmarks, Method};
use cafm::model::{LandmarkScheme, MorphableModel};
use cafm_benches::basins::{Problem, State, check, grid};
use rayon::prelude::*;

fn main() {
    if let Err(e) = run() {
        eprintln!("plain_basins: {e}");
        std::process::exit(1);
    }
}

type Error = Box<dyn std::error::Error + Send + Sync>;

fn run() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scheme_name = args.first().map_or("cat9", String::as_str);
    let lolo = args.iter().any(|a| a == "lolo");
    let limit: Option<usize> = args.iter().find_map(|a| a.parse().ok());
    let model = MorphableModel::load(std::path::Path::new(&std::env::var("CAFM_MODEL_DIR")?))?;
    let scheme = LandmarkScheme::builtin(scheme_name).ok_or("unknown scheme")?;
    let reader = LandmarkReader::open(
        std::path::Path::new(&std::env::var("CAFM_CAT9_DIR")?),
        InputFormat::Cat9,
        &scheme,
        None,
    )?;
    let mut samples = cafm::eval::read_samples(reader)?;
    if let Some(n) = limit {
        samples.truncate(n);
    }
    let options = FitOptions::for_model(&model);
    let fitter = Fitter::new(&model, &scheme, options)?;
    let basis = model.landmark_basis(&scheme)?;
    let lambda = fitter.lambda(&options);
    let angles = grid();
    let unguarded = args.iter().any(|a| a == "unguarded");
    // Every problem: (row name, left-out landmark, landmarks, cafm's fit of them).
    let mut problems = Vec::new();
    for s in &samples {
        let Ok(points) = &s.points else { continue };
        let frame = ImageFrame { height: s.height };
        let up: Vec<Option<[f64; 2]>> = points
            .iter()
            .map(|p| p.map(|p| frame.from_pixel(p)))
            .collect();
        let lm = Landmarks {
            weights: vec![1.0; up.len()],
            points: up,
        };
        if lolo {
            let fits = if unguarded {
                let fresh = |j: usize| {
                    let mut l = lm.clone();
                    l.points[j] = None;
                    fitter.fit(&l)
                };
                (0..lm.points.len())
                    .map(|j| lm.points[j].map(|_| fresh(j)))
                    .collect()
            } else {
                fitter.leave_one_out(&lm, &options, &mut FitWorkspace::new())
            };
            for (j, fit) in fits.into_iter().enumerate() {
                if let Some(fit) = fit {
                    let mut l = lm.clone();
                    l.points[j] = None;
                    problems.push((s.image.clone(), Some(j), l, fit));
                }
            }
        } else {
            let fit = fitter.fit(&lm);
            problems.push((s.image.clone(), None, lm, fit));
        }
    }
    let paper = FitOptions {
        method: Method::Paper,
        ..options
    };
    let results: Vec<_> = problems
        .par_iter()
        .map(|(name, j, lm, fit)| {
            let exact = fit.as_ref().ok()?;
            let p = Problem::new(&basis, lm, lambda);
            let mut starts = vec![State::of_fit(exact)];
            if let Ok(pp) = fitter.fit_with(lm, &paper) {
                starts.push(State::of_fit(&pp));
            }
            let c = check(&p, exact, starts, &angles);
            Some((name.clone(), *j, c))
        })
        .collect();
    let (mut misses, mut worst_gap, mut worst_dec, mut worst_match) = (0, 0.0f64, 0.0f64, 0.0f64);
    let mut failed = 0;
    for r in &results {
        let Some((name, j, c)) = r else {
            failed += 1;
            continue;
        };
        worst_gap = worst_gap.max(c.gap);
        worst_dec = worst_dec.max(c.decrement);
        worst_match = worst_match.max((c.exact - c.reported).abs() / c.reported);
        if c.gap > 1e-9 {
            misses += 1;
            println!(
                "  {name} (left out {j:?}): Exact {:.6} vs lowest {:.6} ({:.3e} relative, {} starts lower)",
                c.exact, c.lowest, c.gap, c.below
            );
        }
    }
    println!(
        "{scheme_name}{}: {} fits, {misses} above the lowest of {} starts by > 1e-9 \
         relative; largest gap {worst_gap:.3e}, largest decrement at Exact {worst_dec:.3e}, \
         objective recomputed vs reported {worst_match:.1e}; {failed} fits failed",
        if lolo { " leave-one-out" } else { "" },
        results.len(),
        angles.len() + 2,
    );
    Ok(())
}
