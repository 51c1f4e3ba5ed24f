//! Warm starts (`Fitter::improve_into`, `fit_with_starts_into`) and the guarded
//! leave-one-out fits (`Fitter::leave_one_out`) on synthetic rows with known cameras. The
//! real-data cases where a fresh fit stops in a higher basin are in
//! `benches/tests/plain_basins.rs`.

mod common;

use cafm_camera::{Rotation, WeakPerspective};
use cafm_fit::{
    FitOptions, FitResult, FitWorkspace, Fitter, Landmarks, Method, START_GAIN, turned_starts,
};
use cafm_model::{LandmarkScheme, MorphableModel};
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn setup(points: usize) -> (MorphableModel, LandmarkScheme, Fitter) {
    let model = synthetic_model(3, 400, 10);
    let scheme = random_scheme(7, 400, points);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    (model, scheme, fitter)
}

/// `count` rows with their true cameras, 0.5 px noise.
fn rows(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    count: usize,
) -> Vec<(Landmarks, WeakPerspective)> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..count)
        .map(|_| {
            let camera = random_camera(&mut rng);
            let alpha = random_alpha(&mut rng, model.component_count(), 0.5);
            (
                observe(model, scheme, &alpha, &camera, 0.5, &mut rng),
                camera,
            )
        })
        .collect()
}

#[test]
fn a_start_in_the_fresh_fits_basin_keeps_its_bits() {
    let (model, scheme, fitter) = setup(13);
    let options = FitOptions::default();
    let mut ws = FitWorkspace::new();
    for (lm, _) in rows(&model, &scheme, 20) {
        let fresh = fitter.fit(&lm).unwrap();
        // Its own camera and one turned by 2°: Newton returns to the same minimum, so
        // the fresh fit stays, bit for bit.
        let mut near = fresh.camera;
        near.rotation = Rotation::exp([0.02, -0.03, 0.01]).mul(&fresh.camera.rotation);
        let mut out = fresh.clone();
        let replaced = fitter.improve_into(&lm, &options, &[fresh.camera, near], &mut ws, &mut out);
        assert!(!replaced);
        assert_eq!(out, fresh);
        let mut with = FitResult::empty();
        fitter
            .fit_with_starts_into(&lm, &options, &[near], &mut ws, &mut with)
            .unwrap();
        assert_eq!(with, fresh);
        // Paper ignores the starts.
        let paper = FitOptions {
            method: Method::Paper,
            ..options
        };
        let mut out = fitter.fit_with(&lm, &paper).unwrap();
        let before = out.clone();
        assert!(!fitter.improve_into(&lm, &paper, &turned_starts(&near), &mut ws, &mut out));
        assert_eq!(out, before);
    }
}

#[test]
fn a_lower_start_replaces_the_fit_by_a_true_minimum() {
    let (model, scheme, fitter) = setup(13);
    let options = FitOptions::default();
    let lambda = fitter.lambda(&options);
    let mut ws = FitWorkspace::new();
    let mut taken = 0;
    for (lm, truth) in rows(&model, &scheme, 20) {
        let fresh = fitter.fit(&lm).unwrap();
        // The head turned away from the camera: Newton from there stops at another
        // stationary point (or, when it finds its way back, at the fresh fit's).
        let mut away = truth;
        away.rotation = Rotation::exp([0.0, 150f64.to_radians(), 0.0]).mul(&truth.rotation);
        let mut out = FitResult::empty();
        out.loss_objective = f64::INFINITY;
        assert!(fitter.improve_into(&lm, &options, &[away], &mut ws, &mut out));
        let recomputed = objective(&model, &scheme, &lm, &out.alpha, &out.camera, lambda);
        assert!((recomputed - out.objective).abs() <= 1e-9 * out.objective);
        assert!(out.objective >= fresh.objective * (1.0 - 1e-9));
        if out.objective > fresh.objective * (1.0 + 1e-6) {
            taken += 1;
            assert!(fitter.improve_into(&lm, &options, &[truth], &mut ws, &mut out));
            assert!((out.objective - fresh.objective).abs() <= 1e-9 * fresh.objective);
            assert!(rotation_distance(&out.camera.rotation, &fresh.camera.rotation) < 1e-4);
        }
    }
    assert!(taken > 0, "no start reached a higher stationary point");
}

#[test]
fn leave_one_out_fits_each_landmark_out_and_skips_absent_ones() {
    let (model, scheme, fitter) = setup(13);
    let mut ws = FitWorkspace::new();
    let mut lower = 0;
    for method in [Method::Exact, Method::Paper] {
        let options = FitOptions {
            method,
            ..FitOptions::default()
        };
        for (mut lm, _) in rows(&model, &scheme, 8) {
            lm.points[4] = None;
            lm.weights[9] = 0.0;
            let fits = fitter.leave_one_out(&lm, &options, &mut ws);
            assert_eq!(fits.len(), 13);
            for (j, fit) in fits.into_iter().enumerate() {
                if j == 4 || j == 9 {
                    assert!(fit.is_none(), "{j}");
                    continue;
                }
                let mut without = lm.clone();
                without.points[j] = None;
                let fresh = fitter.fit_with(&without, &options).unwrap();
                let fit = fit.unwrap().unwrap();
                // Never above the fresh fit; where no start is lower, its bits.
                assert!(fit.objective <= fresh.objective, "{method:?}, without {j}");
                if fit.objective >= fresh.objective * (1.0 - START_GAIN) {
                    assert_eq!(fit, fresh, "{method:?}, without {j}");
                } else {
                    assert_eq!(method, Method::Exact);
                    lower += 1;
                }
            }
        }
    }
    eprintln!("leave-one-out: {lower} of 88 Exact fits lower than the fresh fit");
}

#[test]
fn leave_one_out_of_too_few_points_gives_errors_not_panics() {
    let (model, scheme, fitter) = setup(13);
    let (mut lm, _) = rows(&model, &scheme, 1).remove(0);
    for p in lm.points.iter_mut().skip(4) {
        *p = None;
    }
    let fits = fitter.leave_one_out(&lm, &FitOptions::default(), &mut FitWorkspace::new());
    for (j, fit) in fits.into_iter().enumerate() {
        match fit {
            None => assert!(j >= 4),
            Some(r) => assert!(r.is_err(), "{j}: three points fitted: {r:?}"),
        }
    }
}
