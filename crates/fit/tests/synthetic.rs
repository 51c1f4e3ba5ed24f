//! Fitting random synthetic models (always runs; no model files needed).

mod common;

use cafm_fit::{
    FitError, FitOptions, FitResult, Fitter, LandmarkProblem, Landmarks, Method, OptionProblem,
    PAPER_LAMBDA,
};
use cafm_model::{LandmarkScheme, MorphableModel};
use common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `Exact` at the paper's λ: the synthetic models here stand in for the CAFM release, whose
/// σ only scales the regulariser (the tests' objectives are computed at λ = 3000).
fn exact() -> FitOptions {
    FitOptions {
        lambda: Some(PAPER_LAMBDA),
        ..FitOptions::default()
    }
}

fn paper() -> FitOptions {
    FitOptions {
        method: Method::Paper,
        ..exact()
    }
}

/// Exact ≤ Paper up to rounding of the recomputed objective (relative 1e-12).
fn assert_exact_not_above(e: &FitResult, p: &FitResult) {
    assert!(
        e.objective <= p.objective * (1.0 + 1e-12),
        "Exact {} above Paper {}",
        e.objective,
        p.objective
    );
}

fn assert_proper(r: &FitResult) {
    let (orth, det) = rotation_stats(&r.camera.rotation);
    assert!(
        orth < 1e-12 && (det - 1.0).abs() < 1e-12,
        "|RᵀR−I| = {orth:e}, det = {det}"
    );
}

/// The 13-landmark problem of the paper on random models: K = 49 runs the dual shape
/// solve (2·13 ≤ 49), K = 10 the primal one.
fn thirteen(k: usize) -> (MorphableModel, LandmarkScheme) {
    (
        synthetic_model(11 + k as u64, 400, k),
        random_scheme(5, 400, 13),
    )
}

proptest! {
    #![proptest_config(cafm_testdata::proptest_config(48))]

    #[test]
    fn exact_never_above_paper(seed in any::<u64>(), big in any::<bool>()) {
        let (model, scheme) = thirteen(if big { 49 } else { 10 });
        let fitter = Fitter::new(&model, &scheme, exact()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let k = model.component_count();
        let alpha = random_alpha(&mut rng, k, CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        let e = fitter.fit(&lm).unwrap();
        let p = fitter.fit_with(&lm, &paper()).unwrap();
        assert_exact_not_above(&e, &p);
        prop_assert!(e.converged());
        prop_assert_eq!(e.method, Method::Exact);
        prop_assert_eq!(p.method, Method::Paper);
        prop_assert_eq!(p.iterations, 10);
        // Algorithm 1 has no convergence test: it says so rather than `false`.
        prop_assert_eq!(p.convergence, cafm_fit::Convergence::FixedIterations);
        assert_proper(&e);
        assert_proper(&p);
        // The reported objective is eq. 8 at the reported parameters.
        let l = objective(&model, &scheme, &lm, &e.alpha, &e.camera, 3000.0);
        prop_assert!((l - e.objective).abs() <= 1e-10 * l);
    }
}

/// At least 99 % of 1-px-noise cases end at or below the objective of the true
/// parameters (anything else is a local minimum or a stalled minimiser).
#[test]
fn exact_below_truth_in_99_percent() {
    for k in [49, 10] {
        let (model, scheme) = thirteen(k);
        let fitter = Fitter::new(&model, &scheme, exact()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(99 + k as u64);
        let cases = 200;
        let mut below = 0;
        for _ in 0..cases {
            let alpha = random_alpha(&mut rng, k, CAFM_SPREAD);
            let cam = random_camera(&mut rng);
            let lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
            let e = fitter.fit(&lm).unwrap();
            let p = fitter.fit_with(&lm, &paper()).unwrap();
            assert_exact_not_above(&e, &p);
            if e.objective <= objective(&model, &scheme, &lm, &alpha, &cam, 3000.0) {
                below += 1;
            }
        }
        eprintln!("K = {k}: Exact ≤ truth in {below}/{cases}");
        assert!(below * 100 >= cases * 99, "K = {k}: only {below}/{cases}");
    }
}

proptest! {
    #![proptest_config(cafm_testdata::proptest_config(12))]

    /// Noise-free landmarks on 300 vertices, λ = 1e-6: α, f, R, t are recovered to within
    /// 10× the predicted first-order bias of the regulariser (plus 1e-9 for the stopping rule).
    #[test]
    fn round_trip_many_landmarks(seed in any::<u64>()) {
        let model = synthetic_model(21, 400, 49);
        let scheme = random_scheme(22, 400, 300);
        let lambda = 1e-6;
        let opts = FitOptions { lambda: Some(lambda), ..exact() };
        let fitter = Fitter::new(&model, &scheme, opts).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let alpha = random_alpha(&mut rng, 49, CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &alpha, &cam, 0.0, &mut rng);
        let e = fitter.fit(&lm).unwrap();
        let bias = predicted_bias(&model, &scheme, &lm, &alpha, &cam, lambda);
        let tol = 10.0 * bias + 1e-9;
        let da = e.alpha.iter().zip(&alpha).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let dr = rotation_distance(&e.camera.rotation, &cam.rotation);
        let df = (e.camera.scale / cam.scale).ln().abs();
        let dt = (e.camera.translation[0] - cam.translation[0]).abs()
            .max((e.camera.translation[1] - cam.translation[1]).abs());
        eprintln!("bias {bias:e}: errors α {da:e} R {dr:e} log f {df:e} t {dt:e}");
        prop_assert!(da <= tol, "α error {da:e} > {tol:e}");
        prop_assert!(dr <= tol, "R error {dr:e} > {tol:e}");
        prop_assert!(df <= tol, "log f error {df:e} > {tol:e}");
        prop_assert!(dt <= tol * cam.scale, "t error {dt:e} px");
        prop_assert!(e.rmse < 1e-6, "rmse {}", e.rmse);
    }
}

/// At the Exact result the objective's gradient (central differences, independent of the
/// fitter's Jacobian) vanishes: the scaled gradient `|gₖ|/√hₖ/√L` is below 1e-5, while
/// the relative stopping rule 1e-12 allows ≈ √1e-12 = 1e-6. Paper's results are visibly
/// not stationary.
#[test]
fn exact_is_stationary() {
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, exact()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut paper_far = 0;
    let cases = 20;
    for _ in 0..cases {
        let alpha = random_alpha(&mut rng, 49, CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        let e = fitter.fit(&lm).unwrap();
        let (g, h) = fd_gradient(&model, &scheme, &lm, &e.alpha, &e.camera, 3000.0);
        let s = scaled_gradient(&g, &h, e.objective);
        assert!(s < 1e-5, "scaled gradient {s:e}");
        let p = fitter.fit_with(&lm, &paper()).unwrap();
        let (g, h) = fd_gradient(&model, &scheme, &lm, &p.alpha, &p.camera, 3000.0);
        if scaled_gradient(&g, &h, p.objective) > 1e-3 {
            paper_far += 1;
        }
    }
    assert!(
        paper_far > cases / 2,
        "Paper stationary too often: {paper_far}/{cases} far"
    );
}

/// A fit with some landmarks missing equals the fit with a scheme of only the present ones.
#[test]
fn missing_landmarks_equal_subscheme() {
    for k in [49, 10] {
        let (model, scheme) = thirteen(k);
        let fitter = Fitter::new(&model, &scheme, exact()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for missing in [vec![0], vec![2, 5, 11], vec![0, 1, 2, 3, 4, 5, 6, 7, 8]] {
            let alpha = random_alpha(&mut rng, k, CAFM_SPREAD);
            let cam = random_camera(&mut rng);
            let mut lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
            for &m in &missing {
                lm.points[m] = None;
            }
            let keep: Vec<usize> = (0..13).filter(|i| !missing.contains(i)).collect();
            let sub = LandmarkScheme {
                name: "sub".into(),
                landmarks: keep.iter().map(|&i| scheme.landmarks[i].clone()).collect(),
            };
            let sub_lm = Landmarks::new(keep.iter().map(|&i| lm.points[i]).collect());
            let sub_fitter = Fitter::new(&model, &sub, exact()).unwrap();
            for opts in [exact(), paper()] {
                let a = fitter.fit_with(&lm, &opts).unwrap();
                let b = sub_fitter.fit_with(&sub_lm, &opts).unwrap();
                assert!((a.objective - b.objective).abs() <= 1e-9 * b.objective);
                for &m in &missing {
                    assert!(a.residuals[m].is_none());
                }
                assert_eq!(a.residuals.iter().flatten().count(), keep.len());
                let da = a
                    .alpha
                    .iter()
                    .zip(&b.alpha)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                assert!(da < 1e-6, "α differs by {da:e}");
                assert!(a.landmarks(&model, &scheme).unwrap().len() == 13);
            }
        }
    }
}

/// Weight 2 on a landmark equals observing it twice; weight 0 equals missing.
#[test]
fn weights_equal_duplicates() {
    let (model, scheme) = thirteen(49);
    let mut dup = scheme.clone();
    dup.landmarks.push(scheme.landmarks[3].clone());
    dup.landmarks[13].name = "dup".into();
    let f1 = Fitter::new(&model, &scheme, exact()).unwrap();
    let f2 = Fitter::new(&model, &dup, exact()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for _ in 0..5 {
        let alpha = random_alpha(&mut rng, 49, CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let mut lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        let mut lm2 = lm.clone();
        lm2.points.push(lm.points[3]);
        lm2.weights.push(1.0);
        lm.weights[3] = 2.0;
        for opts in [exact(), paper()] {
            let a = f1.fit_with(&lm, &opts).unwrap();
            let b = f2.fit_with(&lm2, &opts).unwrap();
            assert!(
                (a.objective - b.objective).abs() <= 1e-9 * b.objective,
                "{} vs {}",
                a.objective,
                b.objective
            );
            let da = a
                .alpha
                .iter()
                .zip(&b.alpha)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(da < 1e-6, "α differs by {da:e}");
        }
        // Weight 0 drops the landmark from eq. 8 but it still gets a residual.
        let mut z = lm.clone();
        z.weights[3] = 2.0;
        z.weights[7] = 0.0;
        let mut m = lm.clone();
        m.weights[3] = 2.0;
        m.points[7] = None;
        let a = f1.fit(&z).unwrap();
        let b = f1.fit(&m).unwrap();
        assert!((a.objective - b.objective).abs() <= 1e-12 * b.objective);
        assert!(a.residuals[7].is_some() && b.residuals[7].is_none());
    }
}

#[test]
fn invalid_input_gives_typed_errors() {
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, exact()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let alpha = random_alpha(&mut rng, 49, CAFM_SPREAD);
    let cam = random_camera(&mut rng);
    let good = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
    assert!(fitter.fit(&good).is_ok());

    let mut few = good.clone();
    for p in &mut few.points[3..] {
        *p = None;
    }
    assert!(matches!(
        fitter.fit(&few),
        Err(FitError::TooFewLandmarks { got: 3, needed: 4 })
    ));
    let mut zero_w = good.clone();
    for w in &mut zero_w.weights[4..] {
        *w = 0.0;
    }
    assert!(fitter.fit(&zero_w).is_ok());
    for w in &mut zero_w.weights[3..4] {
        *w = 0.0;
    }
    assert!(matches!(
        fitter.fit(&zero_w),
        Err(FitError::TooFewLandmarks { got: 3, .. })
    ));

    let mut nan = good.clone();
    nan.points[5] = Some([f64::NAN, 1.0]);
    let e = fitter.fit(&nan).unwrap_err();
    assert!(
        matches!(
            e,
            FitError::BadLandmark {
                index: 5,
                problem: LandmarkProblem::Coordinates { x, y: 1.0 },
            } if x.is_nan()
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "landmark 5: coordinates (NaN, 1) are not finite"
    );
    let mut inf = good.clone();
    inf.points[2] = Some([1.0, f64::INFINITY]);
    assert!(matches!(
        fitter.fit(&inf),
        Err(FitError::BadLandmark {
            index: 2,
            problem: LandmarkProblem::Coordinates {
                x: 1.0,
                y: f64::INFINITY
            },
        })
    ));
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let mut w = good.clone();
        w.weights[6] = bad;
        assert!(matches!(
            fitter.fit(&w),
            Err(FitError::BadLandmark {
                index: 6,
                problem: LandmarkProblem::Weight { weight },
            }) if weight.to_bits() == bad.to_bits()
        ));
    }
    let short = Landmarks::new(good.points[..12].to_vec());
    assert!(matches!(
        fitter.fit(&short),
        Err(FitError::LandmarkCount {
            expected: 13,
            got: 12,
            ..
        })
    ));
    let mut wshort = good.clone();
    wshort.weights.pop();
    assert!(matches!(
        fitter.fit(&wshort),
        Err(FitError::WeightCount {
            expected: 13,
            got: 12
        })
    ));

    // λ outside [MIN_LAMBDA, MAX_LAMBDA], subnormal λ (1e-320) included: it would fail
    // every row.
    for lambda in [0.0, -1.0, f64::NAN, 1e-320, 2e9, f64::INFINITY] {
        let opts = FitOptions {
            lambda: Some(lambda),
            ..exact()
        };
        let same = |l: f64| l.to_bits() == lambda.to_bits();
        assert!(matches!(
            fitter.fit_with(&good, &opts),
            Err(FitError::LambdaOutOfRange { lambda: l, min: cafm_fit::MIN_LAMBDA, max: cafm_fit::MAX_LAMBDA }) if same(l)
        ));
        assert!(matches!(
            Fitter::new(&model, &scheme, opts),
            Err(FitError::LambdaOutOfRange { lambda: l, .. }) if same(l)
        ));
    }
    for lambda in [cafm_fit::MIN_LAMBDA, cafm_fit::MAX_LAMBDA] {
        assert_eq!(cafm_fit::check_lambda(lambda).ok(), Some(lambda));
    }
    for (opts, want) in [
        (
            FitOptions {
                iterations: 0,
                ..exact()
            },
            OptionProblem::Iterations,
        ),
        (
            FitOptions {
                start_iterations: 0,
                ..exact()
            },
            OptionProblem::StartIterations,
        ),
        (
            FitOptions {
                relative_tolerance: f64::INFINITY,
                ..exact()
            },
            OptionProblem::RelativeTolerance {
                value: f64::INFINITY,
            },
        ),
        (
            FitOptions {
                gradient_tolerance: -1.0,
                ..exact()
            },
            OptionProblem::GradientTolerance { value: -1.0 },
        ),
    ] {
        assert!(matches!(
            fitter.fit_with(&good, &opts),
            Err(FitError::Options { problem }) if problem == want
        ));
        assert!(matches!(
            Fitter::new(&model, &scheme, opts),
            Err(FitError::Options { problem }) if problem == want
        ));
    }
    let nan_tol = FitOptions {
        relative_tolerance: f64::NAN,
        ..exact()
    };
    assert!(matches!(
        fitter.fit_with(&good, &nan_tol),
        Err(FitError::Options {
            problem: OptionProblem::RelativeTolerance { value },
        }) if value.is_nan()
    ));
    // All landmarks on one point: the camera is degenerate, reported as a camera error.
    let same = Landmarks::new(vec![Some([10.0, 10.0]); 13]);
    assert!(matches!(fitter.fit(&same), Err(FitError::Camera(_))));
}

#[test]
fn fitter_is_send_sync_and_workspace_reuse_matches() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Fitter>();
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, exact()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut ws = cafm_fit::FitWorkspace::new();
    let mut out = FitResult::empty();
    for i in 0..6 {
        let alpha = random_alpha(&mut rng, 49, CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let mut lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        if i % 2 == 1 {
            lm.points[i] = None;
        }
        fitter
            .fit_into(&lm, fitter.options(), &mut ws, &mut out)
            .unwrap();
        assert_eq!(out, fitter.fit(&lm).unwrap());
    }
}

/// The gradient stopping rule alone (relative_tolerance = 0): the fitter's scaled
/// gradient `(Σ gₖ²/Dₖ)^½ ≤ tol·√L` with Dₖ ≤ the Gauss–Newton curvature implies the
/// central-difference measure `maxₖ |∂L/∂θₖ|/√(∂²L/∂θₖ²)/√L ≤ √2·tol`.
#[test]
fn gradient_tolerance_stops_at_that_gradient() {
    let (model, scheme) = thirteen(49);
    let tol = 1e-3;
    let opts = FitOptions {
        relative_tolerance: 0.0,
        gradient_tolerance: tol,
        ..exact()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for _ in 0..10 {
        let alpha = random_alpha(&mut rng, 49, CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        let loose = fitter.fit(&lm).unwrap();
        let tight = fitter.fit_with(&lm, &exact()).unwrap();
        assert!(loose.converged());
        assert!(loose.iterations <= tight.iterations);
        assert!(tight.objective <= loose.objective * (1.0 + 1e-12));
        let (g, h) = fd_gradient(&model, &scheme, &lm, &loose.alpha, &loose.camera, 3000.0);
        let s = scaled_gradient(&g, &h, loose.objective);
        assert!(s <= 2f64.sqrt() * tol * 1.01, "scaled gradient {s:e}");
    }
}

/// `FitOptions::default()` leaves λ to the model: 1 for a model whose σ is the data's
/// spread, the paper's 3000 for one whose σ only scales the regulariser; the fit reports
/// the value it used, and its objective is eq. 8 at that λ.
#[test]
fn default_lambda_is_the_models() {
    let (model, scheme) = thirteen(10);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let alpha = random_alpha(&mut rng, 10, CAFM_SPREAD);
    let cam = random_camera(&mut rng);
    let lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
    for (meaning, lambda) in [
        (
            cafm_model::SigmaMeaning::DataSpread,
            cafm_fit::DATA_SPREAD_LAMBDA,
        ),
        (cafm_model::SigmaMeaning::RegulariserScale, PAPER_LAMBDA),
    ] {
        let m = model.clone().with_sigma_meaning(meaning);
        let fitter = Fitter::new(&m, &scheme, FitOptions::default()).unwrap();
        let e = fitter.fit(&lm).unwrap();
        assert_eq!(e.lambda, lambda, "{meaning:?}");
        let l = objective(&m, &scheme, &lm, &e.alpha, &e.camera, lambda);
        assert!(
            (l - e.objective).abs() <= 1e-10 * l,
            "{meaning:?}: {l} vs {}",
            e.objective
        );
        // An explicit λ wins over the model's.
        let explicit = FitOptions {
            lambda: Some(7.0),
            ..FitOptions::default()
        };
        assert_eq!(fitter.fit_with(&lm, &explicit).unwrap().lambda, 7.0);
    }
}

/// Every enum's names parse back to it, and an unknown name is a typed error listing them.
#[test]
fn option_names_round_trip() {
    use cafm_fit::{Convergence, LossKind, Method};
    for m in Method::ALL {
        assert_eq!(m.to_string().parse::<Method>().unwrap(), m);
    }
    for k in LossKind::ALL {
        assert_eq!(k.to_string().parse::<LossKind>().unwrap(), k);
        assert_eq!(k.with_scale(2.5).kind(), k);
    }
    assert_eq!(Method::NAMES, ["exact", "paper"]);
    assert_eq!(
        LossKind::NAMES,
        ["squared", "huber", "cauchy", "geman-mcclure"]
    );
    assert_eq!(
        Convergence::ALL.map(Convergence::as_str),
        ["true", "false", "fixed"]
    );
    match "Exact".parse::<Method>() {
        Err(FitError::UnknownName {
            what,
            name,
            expected,
        }) => {
            assert_eq!((what, name.as_str()), ("method", "Exact"));
            assert_eq!(expected, Method::NAMES);
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        "l2".parse::<LossKind>(),
        Err(FitError::UnknownName { what: "loss", .. })
    ));
}
