//! The Laplace posterior (`Fitter::fit_with_uncertainty`): its Hessian against finite
//! differences, the noise estimate's degrees of freedom, and calibration on data drawn
//! from exactly the Gaussian model eq. 8 is the negative log posterior of.

// Index-heavy numeric checks read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

mod common;

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_fit::{FitOptions, Fitter, LandmarkNoise, NoiseSource};
use cafm_model::{LandmarkScheme, MorphableModel};
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn release(test: &str) -> Option<(MorphableModel, LandmarkScheme)> {
    let dir = cafm_testdata::dir(cafm_testdata::Data::Model, test)?;
    let model = MorphableModel::load_cafm_release(&dir).unwrap();
    let scheme = model
        .scheme("cafm13")
        .cloned()
        .unwrap_or_else(LandmarkScheme::cafm13);
    Some((model, scheme))
}

fn camera(rng: &mut impl Rng, max_yaw: f64) -> WeakPerspective {
    WeakPerspective {
        scale: rng.random_range(100.0..300.0),
        rotation: Rotation::from_angles(EulerAngles {
            pitch: rng.random_range(-30.0..30.0),
            yaw: rng.random_range(-max_yaw..max_yaw),
            roll: rng.random_range(-30.0..30.0),
        }),
        translation: [rng.random_range(0.0..500.0), rng.random_range(0.0..500.0)],
    }
}

/// Inverse of a small symmetric positive definite matrix by Gauss–Jordan (test-side,
/// independent of the crate's Cholesky).
fn inverse(a: &[f64], n: usize) -> Vec<f64> {
    let mut m = a.to_vec();
    let mut inv: Vec<f64> = (0..n * n)
        .map(|i| if i / n == i % n { 1.0 } else { 0.0 })
        .collect();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&x, &y| m[x * n + c].abs().total_cmp(&m[y * n + c].abs()))
            .unwrap();
        for j in 0..n {
            m.swap(c * n + j, p * n + j);
            inv.swap(c * n + j, p * n + j);
        }
        let d = m[c * n + c];
        for j in 0..n {
            m[c * n + j] /= d;
            inv[c * n + j] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[r * n + c];
                for j in 0..n {
                    m[r * n + j] -= f * m[c * n + j];
                    inv[r * n + j] -= f * inv[c * n + j];
                }
            }
        }
    }
    inv
}

/// Noise-free landmarks of the mean shape (α = 0, the prior's mode): the optimum has zero
/// residuals, so the Gauss–Newton Hessian equals the true one, and the posterior's
/// inverse covariance must equal ½∇²L/σ_n² from central second differences of an
/// independent evaluation of eq. 8 (through the model and camera crates).
#[test]
fn posterior_hessian_matches_finite_differences() {
    let (k, lambda, noise) = (8, 50.0, 1.5);
    let model = synthetic_model(3, 200, k);
    let scheme = random_scheme(4, 200, 13);
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..5 {
        let cam = camera(&mut rng, 60.0);
        let lm = observe(&model, &scheme, &vec![0.0; k], &cam, 0.0, &mut rng);
        let (fit, post) = fitter
            .fit_with_uncertainty(&lm, &opts, LandmarkNoise::Fixed(noise))
            .unwrap();
        assert_eq!(post.noise_source(), NoiseSource::Given);
        let d = NPOSE + k;
        let l = |th: &[f64]| {
            let (c, a) = perturb(&fit.camera, &fit.alpha, th);
            objective(&model, &scheme, &lm, &a, &c, lambda)
        };
        let step = |i: usize| if i == 4 || i == 5 { 1e-2 } else { 1e-4 };
        let mut h = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                let mut v = 0.0;
                for (si, sj, sign) in [
                    (1.0, 1.0, 1.0),
                    (1.0, -1.0, -1.0),
                    (-1.0, 1.0, -1.0),
                    (-1.0, -1.0, 1.0),
                ] {
                    let mut th = vec![0.0; d];
                    th[i] += si * step(i);
                    th[j] += sj * step(j);
                    v += sign * l(&th);
                }
                // ½∇²L: the Gauss–Newton matrix JᵀJ + Λ of the residual form.
                h[i * d + j] = 0.5 * v / (4.0 * step(i) * step(j));
            }
        }
        let cov_fd = inverse(&h, d);
        let c = post.covariance();
        assert_eq!(c.dim(), d);
        for i in 0..d {
            for j in 0..d {
                let want = noise * noise * cov_fd[i * d + j];
                let scale = (c.get(i, i) * c.get(j, j)).sqrt();
                let err = (c.get(i, j) - want).abs() / scale;
                assert!(
                    err < 1e-4,
                    "cov[{i}][{j}] = {} vs {want} (rel {err:e})",
                    c.get(i, j)
                );
            }
        }
        // The blocks and standard deviations are views of the same matrix.
        let ac = post.alpha_covariance();
        assert_eq!(ac.get(1, 2), c.get(NPOSE + 1, NPOSE + 2));
        assert_eq!(post.pose_covariance().get(3, 3), c.get(3, 3));
        assert_eq!(post.alpha_sd()[0], c.sd(NPOSE));
        // sd(f) = f·sd(log f).
        let csd = post.camera_sd();
        assert!((csd.scale - fit.camera.scale * c.sd(3)).abs() <= 1e-12 * csd.scale);
        // Vertex covariance against B_v·Σ_α·B_vᵀ formed here from the basis.
        let v = scheme.landmarks[0].weights[0].0 as usize;
        let cov3 = post.vertex_covariance(&model, v).unwrap();
        let nv3 = 3 * model.vertex_count();
        let b = |a: usize, j: usize| model.basis()[j * nv3 + 3 * v + a];
        for a in 0..3 {
            for bb in 0..3 {
                let mut want = 0.0;
                for i in 0..k {
                    for j in 0..k {
                        want += b(a, i) * ac.get(i, j) * b(bb, j);
                    }
                }
                assert!(
                    (cov3[a][bb] - want).abs() <= 1e-10 * (cov3[0][0] + cov3[1][1] + cov3[2][2])
                );
            }
        }
        let rms = post.vertex_rms_sd(&model).unwrap();
        let tr = cov3[0][0] + cov3[1][1] + cov3[2][2];
        assert!((rms[v] - (tr / 3.0).sqrt()).abs() <= 1e-9 * rms[v]);
        // The image covariance of a vertex against finite differences of its projection.
        let cov2 = post.vertex_image_covariance(&model, v).unwrap();
        let proj = |th: &[f64]| {
            let (c, a) = perturb(&fit.camera, &fit.alpha, th);
            c.project(model.shape(&a).unwrap().vertices[v])
        };
        let mut jac = vec![[0.0; 2]; d];
        for i in 0..d {
            let mut th = vec![0.0; d];
            th[i] = step(i);
            let p = proj(&th);
            th[i] = -step(i);
            let m = proj(&th);
            jac[i] = [
                (p[0] - m[0]) / (2.0 * step(i)),
                (p[1] - m[1]) / (2.0 * step(i)),
            ];
        }
        for a in 0..2 {
            for bb in 0..2 {
                let mut want = 0.0;
                for i in 0..d {
                    for j in 0..d {
                        want += jac[i][a] * c.get(i, j) * jac[j][bb];
                    }
                }
                assert!(
                    (cov2[a][bb] - want).abs() <= 1e-5 * (cov2[0][0] + cov2[1][1]),
                    "{cov2:?} vs {want}"
                );
            }
        }
    }
}

/// Under the Gaussian model the minimum of eq. 8 is σ_n² times a χ² with 2n − 6 degrees of
/// freedom (to first order): the mean of the estimated σ_n² over many fits is σ_n²
/// within its sampling error, and the result names the degrees of freedom.
#[test]
fn estimated_noise_has_the_right_degrees_of_freedom() {
    let (k, lambda, noise) = (20, 50.0, 2.0);
    let model = synthetic_model(7, 300, k);
    let scheme = random_scheme(8, 300, 13);
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let cases = 400;
    let (mut mean, mut local) = (0.0, 0);
    for _ in 0..cases {
        let alpha = prior_alpha(&model, lambda, noise, &mut rng);
        let cam = camera(&mut rng, 45.0);
        let lm = observe(&model, &scheme, &alpha, &cam, noise, &mut rng);
        let (fit, post) = fitter
            .fit_with_uncertainty(&lm, &opts, LandmarkNoise::Estimated)
            .unwrap();
        // A global minimum is never above the truth's objective; one that is is a local
        // minimum of these random models (a mirrored pose), about which the estimate says
        // nothing.
        if fit.objective > objective(&model, &scheme, &lm, &alpha, &cam, lambda) {
            local += 1;
            continue;
        }
        assert_eq!(
            post.noise_source(),
            NoiseSource::Estimated {
                degrees_of_freedom: 20
            }
        );
        mean += post.noise_sigma().powi(2);
    }
    let used = cases - local;
    mean /= used as f64;
    assert!(local * 20 <= cases, "{local} local minima");
    // χ²₂₀/20 has relative sd √(2/20) = 0.32 per fit, 0.016 over 400; dividing by 2n = 26
    // instead would give 0.77 σ_n², by 2n − 6 − K (α counted as free) a negative count.
    let ratio = mean / (noise * noise);
    eprintln!(
        "mean σ̂_n²/σ_n² = {ratio:.3} over {used} fits (2n − 6 = 20 degrees of freedom; \
         {local} local minima left out)"
    );
    assert!((ratio - 1.0).abs() < 0.06, "ratio {ratio}");
}

#[derive(Default)]
struct Tally {
    n: usize,
    inside: usize,
    sum: f64,
    sum2: f64,
}

impl Tally {
    fn add(&mut self, z: f64) {
        self.n += 1;
        self.inside += usize::from(z.abs() <= 1.959_964);
        self.sum += z;
        self.sum2 += z * z;
    }
    fn coverage(&self) -> f64 {
        self.inside as f64 / self.n as f64
    }
    fn sd(&self) -> f64 {
        let m = self.sum / self.n as f64;
        (self.sum2 / self.n as f64 - m * m).sqrt()
    }
    fn line(&self) -> String {
        format!(
            "coverage {:.1} %, z sd {:.3} (n = {})",
            100.0 * self.coverage(),
            self.sd(),
            self.n
        )
    }
}

/// 1,000 fits of the released model (cafm13) to data drawn from exactly the Gaussian model
/// of eq. 8: α from the prior `N(0, σⱼ²σ_n²/λ)` with λ = 50, landmarks with 1 px noise,
/// yaw ±60°, pitch and roll ±30°. The 95 % posterior intervals of αⱼ and of vertex
/// coordinates (model frame) contain the truth 93–97 % of the time and the z-scores have
/// standard deviation 0.9–1.1; prints the same per |yaw| band and for f and yaw.
#[test]
fn calibrated_on_release_model() {
    let Some((model, scheme)) = release("calibrated_on_release_model") else {
        return;
    };
    let (lambda, noise) = (50.0, 1.0);
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let vertices: Vec<usize> = (0..model.vertex_count()).step_by(25).collect();
    let (mut za, mut zv, mut zf, mut zyaw) = (
        Tally::default(),
        Tally::default(),
        Tally::default(),
        Tally::default(),
    );
    let mut bands: Vec<(Tally, Tally)> = (0..3).map(|_| Default::default()).collect();
    let cases = 1000;
    for _ in 0..cases {
        let alpha = prior_alpha(&model, lambda, noise, &mut rng);
        let cam = camera(&mut rng, 60.0);
        let lm = observe(&model, &scheme, &alpha, &cam, noise, &mut rng);
        let (fit, post) = fitter
            .fit_with_uncertainty(&lm, &opts, LandmarkNoise::Fixed(noise))
            .unwrap();
        let band = &mut bands[((cam.rotation.to_angles().yaw.abs() / 20.0) as usize).min(2)];
        for (j, sd) in post.alpha_sd().iter().enumerate() {
            let z = (fit.alpha[j] - alpha[j]) / sd;
            za.add(z);
            band.0.add(z);
        }
        let truth = model.shape(&alpha).unwrap();
        let est = model.shape(&fit.alpha).unwrap();
        for &v in &vertices {
            let c = post.vertex_covariance(&model, v).unwrap();
            for a in 0..3 {
                let z = (est.vertices[v][a] - truth.vertices[v][a]) / c[a][a].sqrt();
                zv.add(z);
                band.1.add(z);
            }
        }
        let csd = post.camera_sd();
        zf.add((fit.camera.scale - cam.scale) / csd.scale);
        zyaw.add((fit.angles.yaw - cam.rotation.to_angles().yaw) / csd.angles.yaw);
    }
    eprintln!("α_j (49 × {cases}): {}", za.line());
    eprintln!(
        "vertex coordinates ({} vertices × 3 × {cases}): {}",
        vertices.len(),
        zv.line()
    );
    eprintln!("f: {}", zf.line());
    eprintln!("yaw: {}", zyaw.line());
    for (i, (a, v)) in bands.iter().enumerate() {
        eprintln!(
            "|yaw| {}–{}°: α {}; vertices {}",
            20 * i,
            20 * i + 20,
            a.line(),
            v.line()
        );
    }
    for t in [&za, &zv] {
        assert!((0.93..=0.97).contains(&t.coverage()), "{}", t.line());
        assert!((0.9..=1.1).contains(&t.sd()), "{}", t.line());
    }
}

/// Posterior sd per region of the mesh (distance from the nearest landmark on the mean
/// shape), averaged over 100 fits as in [`calibrated_on_release_model`]: in the image
/// (what the landmarks observe; camera and shape uncertainty together) it is smallest at
/// the landmarks and grows with the distance from them; in the model frame the fraction
/// of the prior's sd that remains grows the same way (the absolute model-frame sd also
/// follows the prior's, which is largest at the ears, where four landmarks sit).
#[test]
fn sigma_grows_away_from_landmarks() {
    let Some((model, scheme)) = release("sigma_grows_away_from_landmarks") else {
        return;
    };
    let (lambda, noise) = (50.0, 1.0);
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let lms: Vec<usize> = scheme
        .landmarks
        .iter()
        .map(|l| l.weights[0].0 as usize)
        .collect();
    let mean = model.mean();
    let edges = [0.0, 0.1, 0.25, 0.5, 1.0, f64::INFINITY];
    let nr = edges.len();
    let region = |v: usize| {
        let d = lms
            .iter()
            .map(|&l| {
                (0..3)
                    .map(|a| (mean[v][a] - mean[l][a]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        if d == 0.0 {
            0
        } else {
            edges[1..].iter().position(|&e| d <= e).unwrap() + 1
        }
    };
    let regions: Vec<usize> = (0..model.vertex_count()).map(region).collect();
    let nv = model.vertex_count();
    // The prior's own RMS sd per vertex: √(Σⱼ σⱼ²σ_n²/λ·‖b_vj‖²/3).
    let nv3 = 3 * nv;
    let prior: Vec<f64> = (0..nv)
        .map(|v| {
            let mut s = 0.0;
            for (j, sg) in model.sigma().iter().enumerate() {
                let b = &model.basis()[j * nv3 + 3 * v..j * nv3 + 3 * v + 3];
                s += sg * sg * noise * noise / lambda * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
            }
            (s / 3.0).sqrt()
        })
        .collect();
    let (mut model_sd, mut ratio, mut image_sd) = (vec![0.0; nr], vec![0.0; nr], vec![0.0; nr]);
    let mut count = vec![0usize; nr];
    let cases = 100;
    for _ in 0..cases {
        let alpha = prior_alpha(&model, lambda, noise, &mut rng);
        let cam = camera(&mut rng, 60.0);
        let lm = observe(&model, &scheme, &alpha, &cam, noise, &mut rng);
        let (fit, post) = fitter
            .fit_with_uncertainty(&lm, &opts, LandmarkNoise::Fixed(noise))
            .unwrap();
        for (v, s) in post.vertex_rms_sd(&model).unwrap().iter().enumerate() {
            let r = regions[v];
            let c = post.vertex_image_covariance(&model, v).unwrap();
            model_sd[r] += s;
            ratio[r] += s / prior[v];
            // In model units (÷ f), so fits at different scales average.
            image_sd[r] += ((c[0][0] + c[1][1]) / 2.0).sqrt() / fit.camera.scale;
            count[r] += 1;
        }
    }
    for r in 0..nr {
        let c = count[r].max(1) as f64;
        let name = if r == 0 {
            "at a landmark".to_string()
        } else {
            format!("{}–{} away", edges[r - 1], edges[r])
        };
        eprintln!(
            "{name:>14}: {:4} vertices; image sd {:.4}, model-frame RMS sd {:.4} = {:.3} of the prior's",
            count[r] / cases,
            image_sd[r] / c,
            model_sd[r] / c,
            ratio[r] / c
        );
        image_sd[r] /= c;
        ratio[r] /= c;
    }
    for r in 1..nr {
        assert!(
            image_sd[r] > image_sd[r - 1],
            "image sd not growing: {image_sd:?}"
        );
    }
    assert!(
        ratio[nr - 1] > ratio[1] && ratio[nr - 2] > ratio[1],
        "{ratio:?}"
    );
}

/// Where the Laplace approximation is worst: 300 fits each under harder conditions than
/// [`calibrated_on_release_model`] (same Gaussian model otherwise): yaw 60–85°, tiny faces
/// (f 15–30 px and 5–10 px, a face a few pixels across, so 1 px noise is large against
/// it and the camera's nonlinearity shows), and the 9-point CAT scheme. Prints coverage and z-score sd; asserts only that
/// the 95 % intervals still cover at least 85 % (the approximation degrades, it does not
/// break).
#[test]
fn laplace_under_stress() {
    let Some((model, scheme13)) = release("laplace_under_stress") else {
        return;
    };
    let cat9 = model
        .scheme("cat9")
        .cloned()
        .unwrap_or_else(LandmarkScheme::cat9);
    let (lambda, noise) = (50.0, 1.0);
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    type CamFn = fn(&mut ChaCha8Rng) -> WeakPerspective;
    let high_yaw: CamFn = |rng| {
        let mut c = camera(rng, 30.0);
        let yaw = rng.random_range(60.0..85.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let a = c.rotation.to_angles();
        c.rotation = Rotation::from_angles(EulerAngles { yaw, ..a });
        c
    };
    let tiny: CamFn = |rng| {
        let mut c = camera(rng, 60.0);
        c.scale = rng.random_range(15.0..30.0);
        c
    };
    let very_tiny: CamFn = |rng| {
        let mut c = camera(rng, 60.0);
        c.scale = rng.random_range(5.0..10.0);
        c
    };
    let normal: CamFn = |rng| camera(rng, 60.0);
    for (name, scheme, cam_fn) in [
        ("yaw 60–85°", &scheme13, high_yaw),
        ("f 15–30 px", &scheme13, tiny),
        ("f 5–10 px", &scheme13, very_tiny),
        ("cat9 scheme", &cat9, normal),
    ] {
        let fitter = Fitter::new(&model, scheme, opts).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (mut za, mut zv) = (Tally::default(), Tally::default());
        for _ in 0..300 {
            let alpha = prior_alpha(&model, lambda, noise, &mut rng);
            let cam = cam_fn(&mut rng);
            let lm = observe(&model, scheme, &alpha, &cam, noise, &mut rng);
            let (fit, post) = fitter
                .fit_with_uncertainty(&lm, &opts, LandmarkNoise::Fixed(noise))
                .unwrap();
            for (j, sd) in post.alpha_sd().iter().enumerate() {
                za.add((fit.alpha[j] - alpha[j]) / sd);
            }
            let truth = model.shape(&alpha).unwrap();
            let est = model.shape(&fit.alpha).unwrap();
            for v in (0..model.vertex_count()).step_by(50) {
                let c = post.vertex_covariance(&model, v).unwrap();
                for a in 0..3 {
                    zv.add((est.vertices[v][a] - truth.vertices[v][a]) / c[a][a].sqrt());
                }
            }
        }
        eprintln!("{name}: α {}; vertices {}", za.line(), zv.line());
        assert!(za.coverage() > 0.85 && zv.coverage() > 0.85, "{name}");
    }
}
