//! Robust fitting (`FitOptions::loss`): IRLS inside `Exact` ends at a stationary point of
//! the robust objective, reports per-landmark weights, and resists a moved landmark.

mod common;

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_fit::{
    FitError, FitOptions, FitResult, Fitter, Landmarks, Loss, LossKind, Method, OptionProblem,
};
use cafm_model::{LandmarkScheme, MorphableModel};
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn with_loss(loss: Loss, lambda: f64) -> FitOptions {
    FitOptions {
        lambda: Some(lambda),
        loss,
        ..FitOptions::default()
    }
}

/// `Σ wᵢ·ρ(eᵢ) + λ Σ (αⱼ/σⱼ)²`, evaluated through the model and camera crates.
fn robust_objective(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    lm: &Landmarks,
    alpha: &[f64],
    camera: &WeakPerspective,
    lambda: f64,
    loss: Loss,
) -> f64 {
    let pts = model.landmarks(scheme, alpha).unwrap();
    let mut l = 0.0;
    for ((x, u), w) in pts.iter().zip(&lm.points).zip(&lm.weights) {
        if let Some(u) = u {
            let p = camera.project(*x);
            l += w * loss.rho(((p[0] - u[0]).powi(2) + (p[1] - u[1]).powi(2)).sqrt());
        }
    }
    l + lambda
        * alpha
            .iter()
            .zip(model.sigma())
            .map(|(a, s)| (a / s).powi(2))
            .sum::<f64>()
}

/// Moves landmark `i` by `dist` pixels in a random direction.
fn corrupt(lm: &mut Landmarks, i: usize, dist: f64, rng: &mut impl Rng) {
    let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let p = lm.points[i].as_mut().unwrap();
    p[0] += dist * a.cos();
    p[1] += dist * a.sin();
}

/// At the result of IRLS the robust objective's central-difference gradient vanishes
/// (scaled by the plain objective's Gauss–Newton curvature, as `exact_is_stationary` does
/// for eq. 8), for Huber, Cauchy and Geman–McClure, with one landmark moved 50 px. λ = 3000: these
/// random models are flexible enough that with a weak prior the shape absorbs the moved
/// point outright (all weights near 1, also a robust minimum, but no test of the weights).
#[test]
fn irls_ends_at_a_stationary_point_of_the_robust_objective() {
    let model = synthetic_model(21, 400, 49);
    let scheme = random_scheme(22, 400, 13);
    let lambda: f64 = 3000.0;
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for case in 0..20 {
        // α from the prior eq. 8 implies for 1 px noise, so clean residuals are ≈ 1 px.
        let alpha: Vec<f64> = model
            .sigma()
            .iter()
            .map(|s| {
                let z: f64 = StandardNormal.sample(&mut rng);
                z * s / lambda.sqrt()
            })
            .collect();
        let cam = random_camera(&mut rng);
        let mut lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        corrupt(&mut lm, case % 13, 50.0, &mut rng);
        lm.weights[(case + 3) % 13] = 2.0;
        for loss in [
            Loss::HUBER,
            Loss::CAUCHY,
            Loss::Cauchy { scale: 10.0 },
            Loss::GEMAN_MCCLURE,
            Loss::GemanMcClure { scale: 15.0 },
        ] {
            let opts = with_loss(loss, lambda);
            let fitter = Fitter::new(&model, &scheme, opts).unwrap();
            let r = fitter.fit(&lm).unwrap();
            assert!(
                r.converged(),
                "{loss:?}: {:?} after {} iterations, weights {:?}",
                r.convergence,
                r.iterations,
                r.robust_weights
            );
            let lr = robust_objective(&model, &scheme, &lm, &r.alpha, &r.camera, lambda, loss);
            assert!((lr - r.loss_objective).abs() <= 1e-9 * lr);
            let (_, h) = fd_gradient(&model, &scheme, &lm, &r.alpha, &r.camera, lambda);
            let np = NPOSE + 49;
            let mut g = vec![0.0; np];
            for k in 0..np {
                let step = if k == 4 || k == 5 { 1e-3 } else { 1e-6 };
                let mut th = vec![0.0; np];
                th[k] = step;
                let (cp, ap) = perturb(&r.camera, &r.alpha, &th);
                th[k] = -step;
                let (cm, am) = perturb(&r.camera, &r.alpha, &th);
                g[k] = (robust_objective(&model, &scheme, &lm, &ap, &cp, lambda, loss)
                    - robust_objective(&model, &scheme, &lm, &am, &cm, lambda, loss))
                    / (2.0 * step);
            }
            let s = scaled_gradient(&g, &h, lr);
            assert!(s < 1e-5, "{loss:?}: scaled gradient {s:e}");
            // The plain fit is not stationary for the robust objective.
            let p = fitter
                .fit_with(&lm, &with_loss(Loss::Squared, lambda))
                .unwrap();
            assert!(robust_objective(&model, &scheme, &lm, &p.alpha, &p.camera, lambda, loss) > lr);
            // The moved point is the one distrusted.
            let w: Vec<f64> = r.robust_weights.iter().map(|w| w.unwrap()).collect();
            let moved = case % 13;
            let least = (0..13).min_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap();
            assert_eq!(least, moved, "{loss:?}: weights {w:?}");
            // Each reported weight is the loss's weight at the reported residual.
            for (rw, res) in r.robust_weights.iter().zip(&r.residuals) {
                let e = res.map(|q| q[0].hypot(q[1])).unwrap();
                assert!((rw.unwrap() - loss.weight(e)).abs() <= 1e-12);
            }
        }
    }
}

/// Every loss is scaled so that ρ(e) ≈ e² near 0 and its IRLS weight is ρ'(e)/(2e)
/// (central differences of ρ), with the closed forms of the redescending losses' bounds:
/// Geman–McClure's ρ stays below c², Cauchy's passes it.
#[test]
fn loss_weights_are_the_derivatives_of_rho() {
    for loss in [
        Loss::Squared,
        Loss::Huber { scale: 2.0 },
        Loss::Cauchy { scale: 3.0 },
        Loss::GemanMcClure { scale: 5.0 },
    ] {
        assert!((loss.rho(1e-4) / 1e-8 - 1.0).abs() < 1e-6, "{loss}");
        assert_eq!(loss.weight(0.0), 1.0, "{loss}");
        for e in [0.3, 1.0, 2.5, 4.0, 7.0, 30.0, 80.0] {
            let h = 1e-5 * e;
            let d = (loss.rho(e + h) - loss.rho(e - h)) / (2.0 * h);
            let w = loss.weight(e);
            assert!(
                (d / (2.0 * e) - w).abs() <= 1e-7 * w.max(1e-3),
                "{loss} at {e}: {w}"
            );
        }
        assert_eq!(
            loss.redescends(),
            loss.kind() == LossKind::Cauchy || loss.kind() == LossKind::GemanMcClure
        );
    }
    let gm = Loss::GemanMcClure { scale: 5.0 };
    assert!((gm.rho(5.0) - 12.5).abs() < 1e-12 && gm.rho(1e6) < 25.0 && gm.rho(1e6) > 24.99);
    assert!(Loss::Cauchy { scale: 5.0 }.rho(50.0) > 25.0);
}

/// The squared loss is eq. 8: weights 1, `loss_objective == objective`, and missing
/// landmarks have no weight.
#[test]
fn squared_loss_reports_unit_weights() {
    let model = synthetic_model(24, 300, 10);
    let scheme = random_scheme(25, 300, 13);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let alpha = random_alpha(&mut rng, 10, 0.1);
    let mut lm = observe(
        &model,
        &scheme,
        &alpha,
        &random_camera(&mut rng),
        1.0,
        &mut rng,
    );
    lm.points[4] = None;
    for method in [Method::Exact, Method::Paper] {
        let r = fitter
            .fit_with(
                &lm,
                &FitOptions {
                    method,
                    ..FitOptions::default()
                },
            )
            .unwrap();
        assert_eq!(r.loss_objective, r.objective);
        for (i, w) in r.robust_weights.iter().enumerate() {
            assert_eq!(*w, if i == 4 { None } else { Some(1.0) });
        }
    }
}

#[test]
fn bad_loss_options_are_refused() {
    let model = synthetic_model(24, 300, 10);
    let scheme = random_scheme(25, 300, 13);
    let paper = FitOptions {
        method: Method::Paper,
        loss: Loss::CAUCHY,
        ..FitOptions::default()
    };
    let e = Fitter::new(&model, &scheme, paper).unwrap_err();
    assert!(
        matches!(
            e,
            FitError::Options {
                problem: OptionProblem::RobustPaper
            }
        ),
        "{e}"
    );
    for (loss, bad) in [
        (Loss::Huber { scale: 0.0 }, 0.0),
        (Loss::Cauchy { scale: -2.0 }, -2.0),
        (Loss::Cauchy { scale: f64::NAN }, f64::NAN),
    ] {
        let opts = FitOptions {
            loss,
            ..FitOptions::default()
        };
        let e = Fitter::new(&model, &scheme, opts).unwrap_err();
        assert!(
            matches!(
                e,
                FitError::Options {
                    problem: OptionProblem::LossScale { scale },
                } if scale.to_bits() == bad.to_bits()
            ),
            "{e}"
        );
    }
}

fn projected_error(model: &MorphableModel, r: &FitResult, truth: &[[f64; 2]]) -> f64 {
    let p = r.projected(model).unwrap();
    let s: f64 = p
        .iter()
        .zip(truth)
        .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
        .sum();
    (s / p.len() as f64).sqrt()
}

/// Mean projected-mesh errors (px) of one run of [`robust_losses_resist_a_moved_landmark`]:
/// `[plain, Cauchy, Huber, Geman–McClure]` on the corrupted sets, the plain fit on the same
/// sets uncorrupted, and the four on the clean sets.
struct Errors {
    corrupted: [f64; 4],
    plain_uncorrupted: f64,
    clean: [f64; 4],
}

fn moved_landmark_run(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    lambda: f64,
    seed: u64,
) -> Errors {
    let fitter = Fitter::new(model, scheme, with_loss(Loss::Squared, lambda)).unwrap();
    let losses = [
        Loss::Squared,
        Loss::CAUCHY,
        Loss::HUBER,
        Loss::GEMAN_MCCLURE,
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut corrupted = [0.0; 4];
    let mut clean = [0.0; 4];
    let mut plain_uncorrupted = 0.0;
    let (mut nc, mut nk) = (0usize, 0usize);
    for set in 0..1000 {
        let alpha: Vec<f64> = model
            .sigma()
            .iter()
            .map(|s| {
                let z: f64 = StandardNormal.sample(&mut rng);
                z * s / lambda.sqrt()
            })
            .collect();
        let cam = WeakPerspective {
            scale: rng.random_range(100.0..300.0),
            rotation: Rotation::from_angles(EulerAngles {
                pitch: rng.random_range(-30.0..30.0),
                yaw: rng.random_range(-60.0..60.0),
                roll: rng.random_range(-30.0..30.0),
            }),
            translation: [rng.random_range(0.0..500.0), rng.random_range(0.0..500.0)],
        };
        let lm = observe(model, scheme, &alpha, &cam, 1.0, &mut rng);
        let truth: Vec<[f64; 2]> = model
            .shape(&alpha)
            .unwrap()
            .vertices
            .iter()
            .map(|&v| cam.project(v))
            .collect();
        let fit =
            |lm: &Landmarks, loss: Loss| fitter.fit_with(lm, &with_loss(loss, lambda)).unwrap();
        if set % 5 == 0 {
            let mut bad = lm.clone();
            let i = rng.random_range(0..13);
            let dist = rng.random_range(30.0..80.0);
            corrupt(&mut bad, i, dist, &mut rng);
            plain_uncorrupted += projected_error(model, &fit(&lm, Loss::Squared), &truth);
            for (l, &loss) in losses.iter().enumerate() {
                corrupted[l] += projected_error(model, &fit(&bad, loss), &truth);
            }
            nc += 1;
        } else {
            for (l, &loss) in losses.iter().enumerate() {
                clean[l] += projected_error(model, &fit(&lm, loss), &truth);
            }
            nk += 1;
        }
    }
    let (ncf, nkf) = (nc as f64, nk as f64);
    Errors {
        corrupted: corrupted.map(|v| v / ncf),
        plain_uncorrupted: plain_uncorrupted / ncf,
        clean: clean.map(|v| v / nkf),
    }
}

/// 1,000 synthetic sets on the released model (cafm13, α from the prior eq. 8 implies for
/// 1 px noise, yaw ±60°), 20 % of them with one landmark moved 30–80 px, at the matching λ
/// for two priors: the paper's λ = 3000 and λ = 50 (shapes as varied as the model's
/// plausible spread 1/√50), and λ = 18. On the corrupted sets Cauchy (default scale)
/// keeps the projected-mesh error within 1.3× the plain fit's on the same sets uncorrupted
/// (the bound) at λ = 3000 and 50, Geman–McClure (default scale) at all three
/// (at λ = 18 Cauchy's own lowest minima are 1.36×, `benches/README.md`), and Huber
/// beats the plain fit; on the clean sets Cauchy and Huber differ from plain by < 5 %,
/// Geman–McClure by < 1 %. The same run at other loss scales, and sets for the scipy
/// reference, are tools in `benches/` (`robust_scale_sweep`, `robust_sets`).
#[test]
fn robust_losses_resist_a_moved_landmark() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "robust_losses_resist_a_moved_landmark",
    ) else {
        return;
    };
    let model = MorphableModel::load_cafm_release(&dir).unwrap();
    let scheme = model
        .scheme("cafm13")
        .cloned()
        .unwrap_or_else(LandmarkScheme::cafm13);
    let stiff = moved_landmark_run(&model, &scheme, 3000.0, 27);
    let soft = moved_landmark_run(&model, &scheme, 50.0, 28);
    let weak = moved_landmark_run(&model, &scheme, 18.0, 29);
    for (lambda, e) in [(3000, &stiff), (50, &soft), (18, &weak)] {
        eprintln!(
            "λ = {lambda}: corrupted / plain uncorrupted: plain {:.2}×, Cauchy {:.2}×, Huber \
             {:.2}×, Geman–McClure {:.2}×; clean / plain: Cauchy {:+.2} %, Huber {:+.2} %, \
             Geman–McClure {:+.2} %",
            e.corrupted[0] / e.plain_uncorrupted,
            e.corrupted[1] / e.plain_uncorrupted,
            e.corrupted[2] / e.plain_uncorrupted,
            e.corrupted[3] / e.plain_uncorrupted,
            100.0 * (e.clean[1] / e.clean[0] - 1.0),
            100.0 * (e.clean[2] / e.clean[0] - 1.0),
            100.0 * (e.clean[3] / e.clean[0] - 1.0),
        );
        assert!(
            e.corrupted[3] <= 1.3 * e.plain_uncorrupted,
            "λ = {lambda}: Geman–McClure {} px vs plain uncorrupted {} px",
            e.corrupted[3],
            e.plain_uncorrupted
        );
        assert!(
            (e.clean[3] / e.clean[0] - 1.0).abs() < 0.01,
            "λ = {lambda}: clean sets, [plain, Cauchy, Huber, Geman–McClure]: {:?} px",
            e.clean
        );
    }
    for e in [&stiff, &soft] {
        assert!(
            e.corrupted[1] <= 1.3 * e.plain_uncorrupted,
            "Cauchy {} px vs plain uncorrupted {} px",
            e.corrupted[1],
            e.plain_uncorrupted
        );
        // Huber is reported, and must at least beat the plain fit.
        assert!(
            e.corrupted[2] < e.corrupted[0],
            "corrupted sets, [plain, Cauchy, Huber, Geman–McClure]: {:?} px",
            e.corrupted
        );
    }
    for e in [&stiff, &soft] {
        for l in 1..3 {
            assert!(
                (e.clean[l] / e.clean[0] - 1.0).abs() < 0.05,
                "clean sets, [plain, Cauchy, Huber, Geman–McClure]: {:?} px",
                e.clean
            );
        }
    }
}
