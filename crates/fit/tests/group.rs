//! One shape from several photos (`Fitter::fit_group`).

mod common;

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_fit::{FitError, FitOptions, Fitter, Landmarks, Loss, Method, OptionProblem};
use cafm_model::{LandmarkScheme, MorphableModel};
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn prior_alpha(rng: &mut impl Rng, model: &MorphableModel, lambda: f64) -> Vec<f64> {
    model
        .sigma()
        .iter()
        .map(|s| {
            let z: f64 = StandardNormal.sample(rng);
            z * s / lambda.sqrt()
        })
        .collect()
}

/// A camera at `yaw` (degrees), pitch and roll ±10°.
fn camera_at(rng: &mut impl Rng, yaw: f64) -> WeakPerspective {
    WeakPerspective {
        scale: rng.random_range(150.0..250.0),
        rotation: Rotation::from_angles(EulerAngles {
            pitch: rng.random_range(-10.0..10.0),
            yaw,
            roll: rng.random_range(-10.0..10.0),
        }),
        translation: [
            rng.random_range(200.0..300.0),
            rng.random_range(200.0..300.0),
        ],
    }
}

/// Sum of the images' data terms plus λ·prior once, evaluated independently.
fn group_objective(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    sets: &[Landmarks],
    alpha: &[f64],
    cams: &[WeakPerspective],
    lambda: f64,
) -> f64 {
    let prior = objective(model, scheme, &sets[0], alpha, &cams[0], lambda)
        - objective(model, scheme, &sets[0], alpha, &cams[0], 0.0);
    sets.iter()
        .zip(cams)
        .map(|(s, c)| objective(model, scheme, s, alpha, c, 0.0))
        .sum::<f64>()
        + prior
}

fn rms3(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>())
        .sum();
    (s / a.len() as f64).sqrt()
}

fn opts(lambda: f64) -> FitOptions {
    FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    }
}

#[test]
fn group_of_one_is_the_single_fit() {
    let model = synthetic_model(31, 300, 49);
    let scheme = random_scheme(32, 300, 13);
    let fitter = Fitter::new(&model, &scheme, opts(3000.0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    for _ in 0..10 {
        let alpha = random_alpha(&mut rng, 49, 0.02);
        let lm = observe(
            &model,
            &scheme,
            &alpha,
            &random_camera(&mut rng),
            1.0,
            &mut rng,
        );
        let single = fitter.fit(&lm).unwrap();
        let g = fitter.fit_group(std::slice::from_ref(&lm)).unwrap();
        assert_eq!(g.images.len(), 1);
        assert_eq!(g.images[0], single);
        assert_eq!(g.alpha, single.alpha);
        assert_eq!(g.objective.to_bits(), single.objective.to_bits());
    }
}

#[test]
fn group_errors_are_typed() {
    let model = synthetic_model(31, 300, 10);
    let scheme = random_scheme(32, 300, 13);
    let fitter = Fitter::new(&model, &scheme, opts(3000.0)).unwrap();
    assert!(matches!(fitter.fit_group(&[]), Err(FitError::EmptyGroup)));
    let mut rng = ChaCha8Rng::seed_from_u64(34);
    let lm = observe(
        &model,
        &scheme,
        &[0.0; 10],
        &random_camera(&mut rng),
        1.0,
        &mut rng,
    );
    let mut few = lm.clone();
    for p in &mut few.points[3..] {
        *p = None;
    }
    match fitter.fit_group(&[lm.clone(), few]) {
        Err(FitError::GroupImage { image: 1, source }) => {
            assert!(matches!(*source, FitError::TooFewLandmarks { .. }))
        }
        other => panic!("{other:?}"),
    }
    for o in [
        FitOptions {
            method: Method::Paper,
            ..opts(3000.0)
        },
        FitOptions {
            loss: Loss::CAUCHY,
            ..opts(3000.0)
        },
    ] {
        let e = fitter.fit_group_with(&[lm.clone(), lm.clone()], &o);
        assert!(
            matches!(
                e,
                Err(FitError::Options {
                    problem: OptionProblem::GroupMethod
                })
            ),
            "{e:?}"
        );
    }
}

/// At the group result the central-difference gradient of the group objective over every
/// camera and the shared α vanishes (scaled as `exact_is_stationary` does), the reported
/// objective is the independent one, and it is at most that of the feasible points the
/// single fits give (each single α, and their mean, with the single fits' cameras).
/// The scaled gradient of the summed eq. 8 at a group fit, by central differences over
/// (camera g: ω, log f, t) for every g, then α.
fn group_scaled_gradient(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    sets: &[Landmarks],
    gf: &cafm_fit::GroupFit,
    lambda: f64,
) -> f64 {
    let ng = sets.len();
    let kc = model.component_count();
    let cams: Vec<WeakPerspective> = gf.images.iter().map(|r| r.camera).collect();
    let l = group_objective(model, scheme, sets, &gf.alpha, &cams, lambda);
    // Gradient over (camera g: ω, log f, t) for every g, then α.
    let np = NPOSE * ng + kc;
    let eval = |th: &[f64]| {
        let mut cs = Vec::new();
        for g in 0..ng {
            let mut t = vec![0.0; NPOSE + kc];
            t[..NPOSE].copy_from_slice(&th[NPOSE * g..NPOSE * (g + 1)]);
            t[NPOSE..].copy_from_slice(&th[NPOSE * ng..]);
            cs.push(perturb(&cams[g], &gf.alpha, &t));
        }
        let a = cs[0].1.clone();
        let cams: Vec<_> = cs.into_iter().map(|c| c.0).collect();
        group_objective(model, scheme, sets, &a, &cams, lambda)
    };
    let (mut g, mut h) = (vec![0.0; np], vec![0.0; np]);
    for k in 0..np {
        let local = if k < NPOSE * ng { k % NPOSE } else { NPOSE };
        let step = if local == 4 || local == 5 { 1e-3 } else { 1e-6 };
        let mut th = vec![0.0; np];
        th[k] = step;
        let lp = eval(&th);
        th[k] = -step;
        let lm = eval(&th);
        g[k] = (lp - lm) / (2.0 * step);
        // Curvature scale for the test: a wider central second difference.
        let w = 1e3 * step;
        th[k] = w;
        let hp = eval(&th);
        th[k] = -w;
        let hm = eval(&th);
        h[k] = ((hp - 2.0 * l + hm) / (w * w)).abs();
    }
    scaled_gradient(&g, &h, l)
}

#[test]
fn group_is_stationary_and_below_feasible_points() {
    let model = synthetic_model(35, 400, 49);
    let scheme = random_scheme(36, 400, 13);
    let lambda = 3000.0;
    let fitter = Fitter::new(&model, &scheme, opts(lambda)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(37);
    for case in 0..10 {
        let alpha = prior_alpha(&mut rng, &model, lambda);
        let ng = 2 + case % 4;
        let sets: Vec<Landmarks> = (0..ng)
            .map(|g| {
                let cam = camera_at(&mut rng, -40.0 + 80.0 * g as f64 / (ng - 1) as f64);
                observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng)
            })
            .collect();
        let gf = fitter.fit_group(&sets).unwrap();
        assert!(gf.images.iter().all(|r| r.alpha == gf.alpha));
        let cams: Vec<WeakPerspective> = gf.images.iter().map(|r| r.camera).collect();
        let l = group_objective(&model, &scheme, &sets, &gf.alpha, &cams, lambda);
        assert!(
            (l - gf.objective).abs() <= 1e-9 * l,
            "{l} vs {}",
            gf.objective
        );
        let singles: Vec<_> = sets.iter().map(|s| fitter.fit(s).unwrap()).collect();
        let single_cams: Vec<WeakPerspective> = singles.iter().map(|r| r.camera).collect();
        let mut mean = vec![0.0; 49];
        for r in &singles {
            for (m, a) in mean.iter_mut().zip(&r.alpha) {
                *m += a / ng as f64;
            }
        }
        for a in singles.iter().map(|r| &r.alpha).chain([&mean]) {
            let f = group_objective(&model, &scheme, &sets, a, &single_cams, lambda);
            assert!(
                gf.objective <= f * (1.0 + 1e-12),
                "{} > feasible {f}",
                gf.objective
            );
        }
        let s = group_scaled_gradient(&model, &scheme, &sets, &gf, lambda);
        assert!(s < 1e-5, "case {case}: scaled gradient {s:e}");
    }
}

/// Photos of different heads in one group (nothing shares a shape, so the residuals at the
/// minimum are large): the joint Newton steps still converge, to a stationary point. (The
/// Gauss–Newton version stopped at the iteration limit on the README's made-up groups.)
#[test]
fn a_group_of_different_heads_converges() {
    let model = synthetic_model(45, 400, 20);
    let scheme = random_scheme(46, 400, 13);
    let lambda = 1.0;
    let fitter = Fitter::new(&model, &scheme, opts(lambda)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(47);
    for case in 0..6 {
        let ng = 3 + case % 3;
        let sets: Vec<Landmarks> = (0..ng)
            .map(|g| {
                let alpha = random_alpha(&mut rng, 20, 1.0);
                let cam = camera_at(&mut rng, -30.0 + 60.0 * g as f64 / (ng - 1) as f64);
                observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng)
            })
            .collect();
        let gf = fitter.fit_group(&sets).unwrap();
        assert_eq!(
            gf.convergence,
            cafm_fit::Convergence::Converged,
            "case {case}: {} iterations",
            gf.iterations
        );
        let s = group_scaled_gradient(&model, &scheme, &sets, &gf, lambda);
        assert!(s < 1e-5, "case {case}: scaled gradient {s:e}");
    }
}

/// A synthetic shape (released model, α from the prior of λ) seen in 5 photos at yaws
/// −40°, −20°, 0°, 20°, 40° (pitch and roll ±10°, 1 px noise), 200 shapes: the shared-shape
/// fit's 3D error (S(α) against the true shape, model frame, RMS over vertices) is at most
/// 0.6× the mean of the 5 single-photo fits' at λ = 50 (shapes as varied as the model's
/// plausible spread); at most 0.8× at the paper's λ = 3000.
#[test]
fn five_photos_beat_one() {
    let Some(dir) = cafm_testdata::dir(cafm_testdata::Data::Model, "five_photos_beat_one") else {
        return;
    };
    let model = MorphableModel::load_cafm_release(&dir).unwrap();
    let scheme = model
        .scheme("cafm13")
        .cloned()
        .unwrap_or_else(LandmarkScheme::cafm13);
    for lambda in [50.0, 3000.0] {
        let fitter = Fitter::new(&model, &scheme, opts(lambda)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(38);
        let (mut group, mut single, mut iters) = (0.0, 0.0, 0);
        let shapes = 200;
        for _ in 0..shapes {
            let alpha = prior_alpha(&mut rng, &model, lambda);
            let truth = model.shape(&alpha).unwrap().vertices;
            let sets: Vec<Landmarks> = [-40.0, -20.0, 0.0, 20.0, 40.0]
                .iter()
                .map(|&yaw| {
                    let cam = camera_at(&mut rng, yaw);
                    observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng)
                })
                .collect();
            let gf = fitter.fit_group(&sets).unwrap();
            assert!(gf.convergence == cafm_fit::Convergence::Converged);
            iters += gf.iterations;
            group += rms3(&model.shape(&gf.alpha).unwrap().vertices, &truth);
            for s in &sets {
                let r = fitter.fit(s).unwrap();
                single += rms3(&model.shape(&r.alpha).unwrap().vertices, &truth) / 5.0;
            }
        }
        let (g, s) = (group / shapes as f64, single / shapes as f64);
        eprintln!(
            "λ = {lambda}: 3D shape error, model frame: 5-photo group {g:.4}, single photo {s:.4} \
             (ratio {:.3}); mean joint iterations {:.1}",
            g / s,
            iters as f64 / shapes as f64
        );
        // At λ = 3000 (shapes ≈ 1/8 of the plausible spread) the prior alone already
        // explains most of the shape, so more photos help less (measured 0.63).
        let bound = if lambda == 50.0 { 0.6 } else { 0.8 };
        assert!(g <= bound * s, "λ = {lambda}: ratio {}", g / s);
    }
}
