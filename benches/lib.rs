//! Shared inputs for the fitting benches and the eos comparison: the real CAFM model with
//! the `cafm13` scheme when `CAFM_MODEL_DIR` is set, otherwise a random model of the same
//! size (1256 vertices, 49 components, same landmark indices), and seeded synthetic
//! landmark sets (α isotropic with std 1/√50, yaw ±60°, pitch ±30°, roll ±30°,
//! f ∈ [100, 300] px, t ∈ [0, 500]² px, 1 px Gaussian noise).
//!
//! Run: `cargo bench -p cafm-benches` (criterion, about 2 minutes; prints µs per fit and
//! ratios to the baselines first), `cargo run --release -p cafm-benches --example
//! fit_timing -- [SECONDS] [DUMP.csv]` (a quick µs per fit, and every result dumped to
//! compare two builds) and `python3 benches/eos/compare.py [COUNT]` (needs
//! `pip install eos-py numpy`; compares with eos on the same inputs).

pub mod basins;

use cafm::camera::{EulerAngles, Rotation, WeakPerspective};
use cafm::fit::Landmarks;
use cafm::model::{LandmarkScheme, ModelError, MorphableModel, Provenance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Spread of α: the released model's README says std 1/√50 gives plausible faces.
pub const ALPHA_SPREAD: f64 = 0.141_421_356_237_309_5;

/// A model, its scheme, and where they came from.
pub struct Setup {
    /// The model.
    pub model: MorphableModel,
    /// The `cafm13` scheme.
    pub scheme: LandmarkScheme,
    /// True for the released model, false for the synthetic stand-in.
    pub real: bool,
}

impl Setup {
    /// The real model from `CAFM_MODEL_DIR`, else the synthetic stand-in.
    pub fn from_env() -> Result<Self, ModelError> {
        match std::env::var_os("CAFM_MODEL_DIR") {
            Some(dir) => {
                let model = MorphableModel::load_cafm_release(std::path::Path::new(&dir))?;
                let scheme = model
                    .scheme("cafm13")
                    .cloned()
                    .unwrap_or_else(LandmarkScheme::cafm13);
                Ok(Self {
                    model,
                    scheme,
                    real: true,
                })
            }
            None => Ok(Self {
                model: synthetic_model(7)?,
                scheme: LandmarkScheme::cafm13(),
                real: false,
            }),
        }
    }

    /// A sentence for bench output.
    pub fn describe(&self) -> &'static str {
        if self.real {
            "released CAFM model (CAFM_MODEL_DIR), cafm13 landmarks"
        } else {
            "synthetic random model of the released size (CAFM_MODEL_DIR not set), cafm13 indices"
        }
    }

    /// `count` seeded landmark sets with their true (α, camera).
    pub fn sets(&self, count: usize, seed: u64) -> Vec<(Landmarks, Vec<f64>, WeakPerspective)> {
        let spread = vec![ALPHA_SPREAD; self.model.component_count()];
        self.sets_with_spread(count, seed, &spread)
    }

    /// [`Setup::sets`] with αⱼ of std `spread[j]` instead of [`ALPHA_SPREAD`] (for example
    /// σⱼ/√λ, the prior eq. 8 implies for λ and 1 px noise).
    pub fn sets_with_spread(
        &self,
        count: usize,
        seed: u64,
        spread: &[f64],
    ) -> Vec<(Landmarks, Vec<f64>, WeakPerspective)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..count)
            .map(|_| {
                let alpha: Vec<f64> = spread.iter().map(|s| s * normal(&mut rng)).collect();
                let camera = random_camera(&mut rng);
                // The scheme was validated when the model was built; a failure is a bench bug.
                let pts = self
                    .model
                    .landmarks(&self.scheme, &alpha)
                    .expect("scheme fits the model");
                let lm = Landmarks::new(
                    pts.iter()
                        .map(|&x| {
                            let p = camera.project(x);
                            Some([p[0] + normal(&mut rng), p[1] + normal(&mut rng)])
                        })
                        .collect(),
                );
                (lm, alpha, camera)
            })
            .collect()
    }
}

/// Mean µs per call of `f` over `count` inputs, repeated for about `budget` (the benches'
/// same-run calibration before criterion runs).
pub fn time_per(budget: std::time::Duration, count: usize, mut f: impl FnMut(usize)) -> f64 {
    let start = std::time::Instant::now();
    let mut n = 0usize;
    while start.elapsed() < budget {
        for i in 0..count {
            f(i);
        }
        n += count;
    }
    start.elapsed().as_secs_f64() * 1e6 / n.max(1) as f64
}

fn normal(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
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

/// A random model with the released model's size (1256 vertices, 49 components): mean in
/// the released extents' box, basis entries with row norms decreasing like the release's,
/// σ uniform in [0.5, 0.8].
pub fn synthetic_model(seed: u64) -> Result<MorphableModel, ModelError> {
    let (n, k) = (1256, 49);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mean: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            [
                rng.random_range(-1.15..1.19),
                rng.random_range(-0.59..1.67),
                rng.random_range(-1.63..0.02),
            ]
        })
        .collect();
    let mut basis = Vec::with_capacity(k * 3 * n);
    for comp in 0..k {
        let s = 1.0 / (1.0 + comp as f64 / 4.0);
        for _ in 0..3 * n {
            basis.push(s * normal(&mut rng));
        }
    }
    let sigma = (0..k).map(|_| rng.random_range(0.5..0.8)).collect();
    let mut model = MorphableModel::new(
        mean,
        basis,
        sigma,
        vec![[0, 1, 2]],
        Provenance {
            description: "synthetic bench model".into(),
            path: None,
            sha256: None,
        },
    )?
    // A stand-in for the release: its σ, like the release's, only scales the regulariser,
    // so fits use the release's λ = 3000.
    .with_sigma_meaning(cafm::model::SigmaMeaning::RegulariserScale);
    model.add_scheme(LandmarkScheme::cafm13())?;
    Ok(model)
}

/// One landmark moved far off, and how far a fit's mesh lands from the truth: the robust
/// losses' tools (`examples/robust_sets.rs`, `examples/robust_scale_sweep.rs`).
pub mod robust {
    use cafm::camera::WeakPerspective;
    use cafm::fit::{FitOptions, FitResult, Landmarks, Loss};
    use cafm::model::MorphableModel;
    use rand::Rng;

    use crate::Setup;

    /// The default options with λ = `lambda` and `loss`.
    pub fn options(lambda: f64, loss: Loss) -> FitOptions {
        FitOptions {
            lambda: Some(lambda),
            loss,
            ..FitOptions::default()
        }
    }

    /// [`Setup::sets_with_spread`] with α from the prior eq. 8 implies for λ and 1 px
    /// noise: αⱼ ~ N(0, σⱼ²/λ).
    pub fn prior_sets(
        setup: &Setup,
        count: usize,
        seed: u64,
        lambda: f64,
    ) -> Vec<(Landmarks, Vec<f64>, WeakPerspective)> {
        let spread: Vec<f64> = setup
            .model
            .sigma()
            .iter()
            .map(|s| s / lambda.sqrt())
            .collect();
        setup.sets_with_spread(count, seed, &spread)
    }

    /// Moves a random present landmark of `lm` 30–80 px in a random direction; returns its
    /// index (None if no landmark is present).
    pub fn move_one(lm: &mut Landmarks, rng: &mut impl Rng) -> Option<usize> {
        let present: Vec<usize> = (0..lm.points.len())
            .filter(|&i| lm.points[i].is_some())
            .collect();
        let i = *present.get(rng.random_range(0..present.len().max(1)))?;
        let (dist, angle) = (
            rng.random_range(30.0..80.0),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let p = lm.points[i].as_mut()?;
        p[0] += dist * f64::cos(angle);
        p[1] += dist * f64::sin(angle);
        Some(i)
    }

    /// Every vertex of the mesh of `alpha`, projected by `camera`.
    pub fn projected_mesh(
        model: &MorphableModel,
        alpha: &[f64],
        camera: &WeakPerspective,
    ) -> Vec<[f64; 2]> {
        match model.shape(alpha) {
            Ok(mesh) => mesh.vertices.iter().map(|&v| camera.project(v)).collect(),
            Err(_) => Vec::new(),
        }
    }

    /// Root mean square distance (px) between the projected mesh of `fit` and `truth`.
    pub fn mesh_error(model: &MorphableModel, fit: &FitResult, truth: &[[f64; 2]]) -> f64 {
        let mesh = projected_mesh(model, &fit.alpha, &fit.camera);
        let sum: f64 = mesh
            .iter()
            .zip(truth)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]).powi(2))
            .sum();
        (sum / mesh.len().max(1) as f64).sqrt()
    }
}

/// A deliberately plain Algorithm 1 used as the benches' baseline: it solves the primal
/// K × K normal equations `(AᵀA + Λ)·α = Aᵀb` of step (b) with fresh allocations each
/// iteration, the way a direct transcription of the paper would.
pub mod naive {
    use cafm::fit::Landmarks;
    use cafm::model::{LandmarkScheme, MorphableModel};

    /// Baseline fitter (all landmarks must be present, weights 1).
    pub struct NaivePaper {
        mean: Vec<[f64; 3]>,
        basis: Vec<f64>,
        sigma: Vec<f64>,
        k: usize,
    }

    impl NaivePaper {
        /// Extracts the scheme's landmark basis (panics on a scheme that does not fit the
        /// model: bench setup only).
        pub fn new(model: &MorphableModel, scheme: &LandmarkScheme) -> Self {
            let lb = model.landmark_basis(scheme).expect("scheme fits the model");
            Self {
                mean: lb.mean,
                basis: lb.basis,
                sigma: lb.sigma,
                k: lb.components,
            }
        }

        /// Ten Algorithm 1 iterations at λ = 3000; returns α (or empty on failure).
        pub fn fit(&self, lm: &Landmarks) -> Vec<f64> {
            let (n, k, lambda) = (self.mean.len(), self.k, 3000.0);
            let u: Vec<[f64; 2]> = lm.points.iter().map(|p| p.unwrap_or([0.0; 2])).collect();
            let mut alpha = vec![0.0; k];
            for _ in 0..10 {
                let x: Vec<[f64; 3]> = (0..n)
                    .map(|i| {
                        std::array::from_fn(|c| {
                            let row = &self.basis[(3 * i + c) * k..(3 * i + c + 1) * k];
                            self.mean[i][c]
                                + row.iter().zip(&alpha).map(|(b, a)| b * a).sum::<f64>()
                        })
                    })
                    .collect();
                let Ok(cam) =
                    cafm::affine::estimate(&x, &u, None).and_then(|a| a.to_weak_perspective())
                else {
                    return Vec::new();
                };
                let r = cam.rotation.rows();
                let mut a = vec![0.0; 2 * n * k];
                let mut b = vec![0.0; 2 * n];
                for i in 0..n {
                    for row in 0..2 {
                        for j in 0..k {
                            a[(2 * i + row) * k + j] = cam.scale
                                * (0..3)
                                    .map(|c| r[row][c] * self.basis[(3 * i + c) * k + j])
                                    .sum::<f64>();
                        }
                        let m: f64 = (0..3).map(|c| r[row][c] * self.mean[i][c]).sum();
                        b[2 * i + row] = u[i][row] - cam.translation[row] - cam.scale * m;
                    }
                }
                let mut h = vec![0.0; k * k];
                let mut rhs = vec![0.0; k];
                for p in 0..k {
                    for q in 0..k {
                        h[p * k + q] = (0..2 * n).map(|row| a[row * k + p] * a[row * k + q]).sum();
                    }
                    h[p * k + p] += lambda / (self.sigma[p] * self.sigma[p]);
                    rhs[p] = (0..2 * n).map(|row| a[row * k + p] * b[row]).sum();
                }
                // Cholesky and two triangular solves.
                for i in 0..k {
                    for j in 0..=i {
                        let s =
                            h[i * k + j] - (0..j).map(|l| h[i * k + l] * h[j * k + l]).sum::<f64>();
                        h[i * k + j] = if i == j { s.sqrt() } else { s / h[j * k + j] };
                    }
                }
                for i in 0..k {
                    rhs[i] = (rhs[i] - (0..i).map(|l| h[i * k + l] * rhs[l]).sum::<f64>())
                        / h[i * k + i];
                }
                for i in (0..k).rev() {
                    rhs[i] = (rhs[i] - (i + 1..k).map(|l| h[l * k + i] * rhs[l]).sum::<f64>())
                        / h[i * k + i];
                }
                alpha = rhs;
            }
            alpha
        }
    }
}
