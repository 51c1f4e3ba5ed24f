//! Shared test helpers: a random synthetic model, random poses, and an independent
//! evaluation of eq. 8 (through the model and camera crates, not the fitter's internals).
#![allow(dead_code)]

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_fit::Landmarks;
use cafm_model::{Landmark, LandmarkScheme, MorphableModel, Provenance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

/// Spread of α for the real CAFM model (its README: std 1/√50 looks plausible).
pub const CAFM_SPREAD: f64 = 0.141_421_356_237_309_5;

/// A random model of `vertices` vertices and `k` components: mean points in a unit
/// ball, basis entries N(0, sₖ²) with sₖ decreasing like the released model's row norms,
/// σ uniform in [0.5, 0.8] like the release.
pub fn synthetic_model(seed: u64, vertices: usize, k: usize) -> MorphableModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mean: Vec<[f64; 3]> = (0..vertices)
        .map(|_| {
            let mut p = [0.0; 3];
            for c in &mut p {
                *c = rng.random_range(-1.0..1.0);
            }
            p
        })
        .collect();
    let mut basis = Vec::with_capacity(k * 3 * vertices);
    for comp in 0..k {
        let s = 1.0 / (1.0 + comp as f64 / 4.0);
        let d = Normal::new(0.0, s).unwrap();
        for _ in 0..3 * vertices {
            basis.push(d.sample(&mut rng));
        }
    }
    let sigma: Vec<f64> = (0..k).map(|_| rng.random_range(0.5..0.8)).collect();
    let provenance = Provenance {
        description: "synthetic test model".into(),
        path: None,
        sha256: None,
    };
    MorphableModel::new(mean, basis, sigma, vec![[0, 1, 2]], provenance).unwrap()
}

/// A scheme of `count` distinct random vertices.
pub fn random_scheme(seed: u64, vertices: usize, count: usize) -> LandmarkScheme {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut idx: Vec<u32> = (0..vertices as u32).collect();
    for i in 0..count {
        let j = rng.random_range(i..vertices);
        idx.swap(i, j);
    }
    LandmarkScheme {
        name: format!("random{count}"),
        landmarks: idx[..count]
            .iter()
            .map(|&v| Landmark {
                name: format!("v{v}"),
                weights: vec![(v, 1.0)],
            })
            .collect(),
    }
}

/// The real model from `CAFM_MODEL_DIR`, or None after `test`'s visible skip line.
pub fn real_model(test: &str) -> Option<MorphableModel> {
    let dir = cafm_testdata::dir(cafm_testdata::Data::Model, test)?;
    Some(MorphableModel::load_cafm_release(&dir).unwrap())
}

/// yaw ±60°, pitch ±30°, roll ±30°, f ∈ [100, 300] px, t ∈ [0, 500]² px.
pub fn random_camera(rng: &mut impl Rng) -> WeakPerspective {
    let angles = EulerAngles {
        pitch: rng.random_range(-30.0..30.0),
        yaw: rng.random_range(-60.0..60.0),
        roll: rng.random_range(-30.0..30.0),
    };
    WeakPerspective {
        scale: rng.random_range(100.0..300.0),
        rotation: Rotation::from_angles(angles),
        translation: [rng.random_range(0.0..500.0), rng.random_range(0.0..500.0)],
    }
}

/// Isotropic α with standard deviation `spread`.
pub fn random_alpha(rng: &mut impl Rng, k: usize, spread: f64) -> Vec<f64> {
    (0..k)
        .map(|_| {
            let z: f64 = StandardNormal.sample(rng);
            spread * z
        })
        .collect()
}

/// Exact projections of the scheme's landmarks, plus isotropic Gaussian pixel noise.
pub fn observe(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    alpha: &[f64],
    camera: &WeakPerspective,
    noise: f64,
    rng: &mut impl Rng,
) -> Landmarks {
    let pts = model.landmarks(scheme, alpha).unwrap();
    Landmarks::new(
        pts.iter()
            .map(|&x| {
                let p = camera.project(x);
                let nx: f64 = StandardNormal.sample(rng);
                let ny: f64 = StandardNormal.sample(rng);
                Some([p[0] + noise * nx, p[1] + noise * ny])
            })
            .collect(),
    )
}

/// Eq. 8 evaluated independently of the fitter.
pub fn objective(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    lm: &Landmarks,
    alpha: &[f64],
    camera: &WeakPerspective,
    lambda: f64,
) -> f64 {
    let pts = model.landmarks(scheme, alpha).unwrap();
    let mut l = 0.0;
    for ((x, u), w) in pts.iter().zip(&lm.points).zip(&lm.weights) {
        if let Some(u) = u {
            let p = camera.project(*x);
            l += w * ((p[0] - u[0]).powi(2) + (p[1] - u[1]).powi(2));
        }
    }
    let prior: f64 = alpha
        .iter()
        .zip(model.sigma())
        .map(|(a, s)| (a / s).powi(2))
        .sum();
    l + lambda * prior
}

/// Largest |RᵀR − I| entry and det R.
pub fn rotation_stats(r: &Rotation) -> (f64, f64) {
    let m = r.rows();
    let mut e: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 =
                (0..3).map(|k| m[k][i] * m[k][j]).sum::<f64>() - if i == j { 1.0 } else { 0.0 };
            e = e.max(d.abs());
        }
    }
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    (e, det)
}

/// Largest absolute entry of `R_a − R_b`.
pub fn rotation_distance(a: &Rotation, b: &Rotation) -> f64 {
    let (ma, mb) = (a.rows(), b.rows());
    let mut e: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            e = e.max((ma[i][j] - mb[i][j]).abs());
        }
    }
    e
}

/// Number of pose parameters in [`perturb`]: ω (3), log f, t (2).
pub const NPOSE: usize = 6;

/// The parameters moved by `theta = (ω, δ log f, δt, δα)`: `R·exp([ω]×)`, `f·e^δ`, `t + δt`, `α + δα`.
pub fn perturb(
    camera: &WeakPerspective,
    alpha: &[f64],
    theta: &[f64],
) -> (WeakPerspective, Vec<f64>) {
    let cam = WeakPerspective {
        scale: camera.scale * theta[3].exp(),
        rotation: camera.rotation.perturbed([theta[0], theta[1], theta[2]]),
        translation: [
            camera.translation[0] + theta[4],
            camera.translation[1] + theta[5],
        ],
    };
    let a = alpha
        .iter()
        .zip(&theta[NPOSE..])
        .map(|(a, d)| a + d)
        .collect();
    (cam, a)
}

/// Central-difference gradient of eq. 8 in the parameters of [`perturb`], and the
/// Gauss–Newton curvature `2·(JᵀJ)ₖₖ` of each (from central differences of the residuals).
pub fn fd_gradient(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    lm: &Landmarks,
    alpha: &[f64],
    camera: &WeakPerspective,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let np = NPOSE + alpha.len();
    let mut g = vec![0.0; np];
    let mut h = vec![0.0; np];
    for k in 0..np {
        // Steps sized to the parameters' natural units (radians, log, pixels, α).
        let step = if k == 4 || k == 5 { 1e-3 } else { 1e-6 };
        let mut th = vec![0.0; np];
        th[k] = step;
        let (cp, ap) = perturb(camera, alpha, &th);
        th[k] = -step;
        let (cm, am) = perturb(camera, alpha, &th);
        let lp = objective(model, scheme, lm, &ap, &cp, lambda);
        let lmn = objective(model, scheme, lm, &am, &cm, lambda);
        g[k] = (lp - lmn) / (2.0 * step);
        let rp = residuals(model, scheme, lm, &ap, &cp);
        let rm = residuals(model, scheme, lm, &am, &cm);
        let jj: f64 = rp
            .iter()
            .zip(&rm)
            .map(|(a, b)| ((a - b) / (2.0 * step)).powi(2))
            .sum();
        let prior = if k >= NPOSE {
            lambda / model.sigma()[k - NPOSE].powi(2)
        } else {
            0.0
        };
        h[k] = 2.0 * (jj + prior);
    }
    (g, h)
}

/// Weighted landmark residuals `√wᵢ·(projected − observed)`, flattened.
pub fn residuals(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    lm: &Landmarks,
    alpha: &[f64],
    camera: &WeakPerspective,
) -> Vec<f64> {
    let pts = model.landmarks(scheme, alpha).unwrap();
    let mut r = Vec::new();
    for ((x, u), w) in pts.iter().zip(&lm.points).zip(&lm.weights) {
        if let Some(u) = u {
            let p = camera.project(*x);
            r.push(w.sqrt() * (p[0] - u[0]));
            r.push(w.sqrt() * (p[1] - u[1]));
        }
    }
    r
}

/// Largest scaled gradient component `|gₖ|/√hₖ`, relative to `√L` (dimensionless).
pub fn scaled_gradient(g: &[f64], h: &[f64], l: f64) -> f64 {
    g.iter()
        .zip(h)
        .map(|(g, h)| g.abs() / h.sqrt())
        .fold(0.0, f64::max)
        / l.sqrt()
}

/// First-order bias of the λ-regularised minimiser at the truth θ:
/// `δθ = −(JᵀJ)⁻¹·λ·D·θ_α` with J the residual Jacobian (central differences) and
/// `D = diag(1/σ²)`; returns max |δθ| per block (pose angles, log f, t, α).
pub fn predicted_bias(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    lm: &Landmarks,
    alpha: &[f64],
    cam: &WeakPerspective,
    lambda: f64,
) -> f64 {
    let np = NPOSE + alpha.len();
    let mut cols = Vec::with_capacity(np);
    for k in 0..np {
        let h = 1e-6;
        let mut th = vec![0.0; np];
        th[k] = h;
        let (cp, ap) = perturb(cam, alpha, &th);
        th[k] = -h;
        let (cm, am) = perturb(cam, alpha, &th);
        let rp = residuals(model, scheme, lm, &ap, &cp);
        let rm = residuals(model, scheme, lm, &am, &cm);
        cols.push(
            rp.iter()
                .zip(&rm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect::<Vec<_>>(),
        );
    }
    let mut n = vec![0.0; np * np];
    for i in 0..np {
        for j in 0..np {
            n[i * np + j] = cols[i].iter().zip(&cols[j]).map(|(a, b)| a * b).sum();
        }
    }
    let mut g = vec![0.0; np];
    for (k, a) in alpha.iter().enumerate() {
        g[NPOSE + k] = lambda * a / model.sigma()[k].powi(2);
    }
    // Plain Cholesky solve (the system is small and SPD for an identifiable problem).
    for i in 0..np {
        for j in 0..=i {
            let mut s = n[i * np + j];
            for k in 0..j {
                s -= n[i * np + k] * n[j * np + k];
            }
            n[i * np + j] = if i == j { s.sqrt() } else { s / n[j * np + j] };
        }
    }
    for i in 0..np {
        for k in 0..i {
            g[i] -= n[i * np + k] * g[k];
        }
        g[i] /= n[i * np + i];
    }
    for i in (0..np).rev() {
        for k in i + 1..np {
            g[i] -= n[k * np + i] * g[k];
        }
        g[i] /= n[i * np + i];
    }
    g.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// α drawn from the prior eq. 8 implies for λ and landmark noise `noise` px:
/// αⱼ ~ N(0, σⱼ²·noise²/λ).
#[allow(dead_code, reason = "shared by some of the test files")]
pub fn prior_alpha(
    model: &MorphableModel,
    lambda: f64,
    noise: f64,
    rng: &mut impl Rng,
) -> Vec<f64> {
    model
        .sigma()
        .iter()
        .map(|s| {
            let z: f64 = StandardNormal.sample(rng);
            z * s * noise / lambda.sqrt()
        })
        .collect()
}
