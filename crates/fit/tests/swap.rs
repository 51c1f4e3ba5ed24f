//! `Fitter::check_swaps`: rows with planted label swaps (eyes, ears, the whole mirror)
//! are flagged with the swap named; clean rows are not.

mod common;

use cafm_fit::{FitOptions, Fitter, Landmarks};
use cafm_model::{LandmarkScheme, MIRROR, MorphableModel, Symmetry};
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The row with hypothesis `name`'s labels exchanged (what a mistaken annotator writes).
fn plant(lm: &Landmarks, symmetry: &Symmetry, name: &str) -> Landmarks {
    let (_, pi) = symmetry
        .hypotheses(lm.points.len())
        .into_iter()
        .find(|(n, _)| n == name)
        .unwrap();
    Landmarks {
        points: pi.iter().map(|&j| lm.points[j]).collect(),
        weights: pi.iter().map(|&j| lm.weights[j]).collect(),
    }
}

/// Counts over `rows` sets: `[clean rows flagged, eyes found, ears found, mirror found]`
/// (found: flagged with the planted swap's name).
fn run(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    symmetry: &Symmetry,
    lambda: f64,
    rows: usize,
    seed: u64,
) -> [usize; 4] {
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(model, scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut counts = [0; 4];
    for _ in 0..rows {
        let alpha = prior_alpha(model, lambda, 1.0, &mut rng);
        let lm = observe(
            model,
            scheme,
            &alpha,
            &random_camera(&mut rng),
            1.0,
            &mut rng,
        );
        let fit = fitter.fit(&lm).unwrap();
        let check = fitter.check_swaps(&lm, &fit, symmetry, &opts).unwrap();
        assert_eq!(check.hypotheses.len(), 3);
        assert_eq!(check.objective, fit.loss_objective);
        if check.flagged().is_some() {
            counts[0] += 1;
        }
        for (k, name) in ["eyes", "ears", MIRROR].into_iter().enumerate() {
            let bad = plant(&lm, symmetry, name);
            let bad_fit = fitter.fit(&bad).unwrap();
            let check = fitter.check_swaps(&bad, &bad_fit, symmetry, &opts).unwrap();
            if check.flagged().is_some_and(|h| h.name == name) {
                counts[k + 1] += 1;
            }
        }
    }
    counts
}

/// A random model (no symmetry, so any label swap is far off) with three made-up pairs:
/// every planted swap is found and named, no clean row is flagged.
#[test]
fn planted_swaps_are_found_on_a_random_model() {
    let model = synthetic_model(61, 300, 20);
    let scheme = random_scheme(62, 300, 9);
    let names: Vec<&str> = scheme.landmarks.iter().map(|l| l.name.as_str()).collect();
    let symmetry = Symmetry::from_names(
        &scheme,
        &[
            ("eyes", names[0], names[1]),
            ("ears", names[3], names[8]),
            ("ears", names[4], names[7]),
            ("ears", names[5], names[6]),
        ],
    )
    .unwrap();
    let counts = run(&model, &scheme, &symmetry, 3000.0, 20, 63);
    assert_eq!(counts, [0, 20, 20, 20]);
}

/// The released model with `cafm13`'s own pairs (the face is mirror symmetric, so a
/// mirrored row of a near-frontal face fits almost as well: the hard case): ≥ 95 % of each
/// planted swap found, ≤ 1 clean row of 40 flagged (1,000 rows: `benches/README.md`).
#[test]
fn planted_swaps_are_found_on_the_released_model() {
    let Some(model) = real_model("planted_swaps_are_found_on_the_released_model") else {
        return;
    };
    let scheme = model.scheme("cafm13").cloned().unwrap();
    let symmetry = Symmetry::builtin(&scheme).unwrap();
    let rows = 40;
    let counts = run(&model, &scheme, &symmetry, 3000.0, rows, 64);
    assert!(counts[0] <= 1, "clean rows flagged: {counts:?}");
    for found in &counts[1..] {
        assert!(*found * 100 >= 95 * rows, "{counts:?} of {rows}");
    }
}
