//! Fitting the released CAFM model (reads `CAFM_MODEL_DIR`; skips with a message if unset).

mod common;

use cafm_fit::{FitOptions, Fitter, Method};
use cafm_model::LandmarkScheme;
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn paper() -> FitOptions {
    FitOptions {
        method: Method::Paper,
        ..FitOptions::default()
    }
}

fn cafm13(model: &cafm_model::MorphableModel) -> LandmarkScheme {
    model
        .scheme("cafm13")
        .cloned()
        .unwrap_or_else(LandmarkScheme::cafm13)
}

fn rms(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
        .sum();
    (s / a.len() as f64).sqrt()
}

fn rms3(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>())
        .sum();
    (s / a.len() as f64).sqrt()
}

/// 1,000 synthetic sets (α isotropic 1/√50, yaw ±60°, pitch ±30°, roll ±30°, 1 px noise),
/// λ = 3000, cafm13: Exact's mean objective ≤ 40 % of Paper's, never above Paper, every R
/// proper to 1e-12; prints the means and the mesh errors against the truth.
#[test]
fn thousand_sets_exact_vs_paper() {
    let Some(model) = real_model("thousand_sets_exact_vs_paper") else {
        return;
    };
    let scheme = cafm13(&model);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let n = 1000;
    let (mut le, mut lp, mut lt) = (0.0, 0.0, 0.0);
    let (mut pe, mut pp, mut ce, mut cp) = (0.0, 0.0, 0.0, 0.0);
    let (mut worst_orth, mut worst_det) = (0.0f64, 0.0f64);
    let (mut below_truth, mut converged, mut iters) = (0, 0, 0);
    for _ in 0..n {
        let alpha = random_alpha(&mut rng, model.component_count(), CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        let e = fitter.fit(&lm).unwrap();
        let p = fitter.fit_with(&lm, &paper()).unwrap();
        assert!(
            e.objective <= p.objective * (1.0 + 1e-12),
            "{} > {}",
            e.objective,
            p.objective
        );
        let truth = objective(&model, &scheme, &lm, &alpha, &cam, 3000.0);
        below_truth += usize::from(e.objective <= truth);
        converged += usize::from(e.converged());
        iters += e.iterations;
        for r in [&e, &p] {
            let (orth, det) = rotation_stats(&r.camera.rotation);
            worst_orth = worst_orth.max(orth);
            worst_det = worst_det.max((det - 1.0).abs());
        }
        le += e.objective;
        lp += p.objective;
        lt += truth;
        let shape = model.shape(&alpha).unwrap();
        let proj: Vec<[f64; 2]> = shape.vertices.iter().map(|&v| cam.project(v)).collect();
        let posed: Vec<[f64; 3]> = shape.vertices.iter().map(|&v| cam.posed(v)).collect();
        pe += rms(&e.projected(&model).unwrap(), &proj);
        pp += rms(&p.projected(&model).unwrap(), &proj);
        ce += rms3(&e.posed(&model).unwrap(), &posed);
        cp += rms3(&p.posed(&model).unwrap(), &posed);
    }
    let nf = n as f64;
    eprintln!(
        "mean objective: Exact {:.1}, Paper {:.1} (ratio {:.3}), truth {:.1}",
        le / nf,
        lp / nf,
        le / lp,
        lt / nf
    );
    eprintln!(
        "projected-mesh RMS error (px, all vertices): Exact {:.2}, Paper {:.2}",
        pe / nf,
        pp / nf
    );
    eprintln!(
        "camera-frame 3D RMS error (px): Exact {:.2}, Paper {:.2}",
        ce / nf,
        cp / nf
    );
    eprintln!(
        "worst |RᵀR−I| {worst_orth:.1e}, worst |det−1| {worst_det:.1e}; Exact ≤ truth {below_truth}/{n}; \
         converged {converged}/{n}; mean iterations {:.1}",
        iters as f64 / nf
    );
    assert!(
        le <= 0.4 * lp,
        "Exact mean {} vs Paper mean {}",
        le / nf,
        lp / nf
    );
    assert!(worst_orth < 1e-12 && worst_det < 1e-12);
    assert!(below_truth * 100 >= n * 99);
    assert_eq!(converged, n);
}

/// Exact is a stationary point on the real model too (central-difference gradient).
#[test]
fn real_exact_is_stationary() {
    let Some(model) = real_model("real_exact_is_stationary") else {
        return;
    };
    let scheme = cafm13(&model);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..10 {
        let alpha = random_alpha(&mut rng, model.component_count(), CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let mut lm = observe(&model, &scheme, &alpha, &cam, 1.0, &mut rng);
        lm.points[4] = None;
        let e = fitter.fit(&lm).unwrap();
        let (g, h) = fd_gradient(&model, &scheme, &lm, &e.alpha, &e.camera, 3000.0);
        let s = scaled_gradient(&g, &h, e.objective);
        assert!(s < 1e-5, "scaled gradient {s:e}");
    }
}

/// Noise-free landmarks on 300 random vertices of the real model, λ = 1e-6: the truth is
/// recovered (the real basis is not orthogonal, so this also exercises its conditioning).
#[test]
fn real_round_trip_many_landmarks() {
    let Some(model) = real_model("real_round_trip_many_landmarks") else {
        return;
    };
    let scheme = random_scheme(3, model.vertex_count(), 300);
    let opts = FitOptions {
        lambda: Some(1e-6),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..5 {
        let alpha = random_alpha(&mut rng, model.component_count(), CAFM_SPREAD);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &alpha, &cam, 0.0, &mut rng);
        let e = fitter.fit(&lm).unwrap();
        let da = e
            .alpha
            .iter()
            .zip(&alpha)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let dr = rotation_distance(&e.camera.rotation, &cam.rotation);
        let bias = predicted_bias(&model, &scheme, &lm, &alpha, &cam, 1e-6);
        let tol = 10.0 * bias + 1e-9;
        eprintln!(
            "real round trip: bias {bias:.1e}, α error {da:.1e}, R error {dr:.1e}, rmse {:.1e} px",
            e.rmse
        );
        assert!(da <= tol && dr <= tol && e.rmse < 1e-6, "tolerance {tol:e}");
    }
}
