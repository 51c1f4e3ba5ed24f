//! Fitting a morphable model to 2D landmarks (CAFM §2.3): minimise eq. 8,
//! `L(p) = Σᵢ wᵢ‖f·Pr·R·Xᵢ(α) + t2d − uᵢ‖² + λ Σⱼ (αⱼ/σⱼ)²`, `Xᵢ(α) = mᵢ + Bᵢα`,
//! over the weak-perspective camera (f, R, t2d) and the shape coefficients α, summing over
//! the present landmarks (`Some` point, weight > 0).
//!
//! [`Method::Paper`] is Algorithm 1 as published; [`Method::Exact`] (the default) reaches
//! a stationary point of eq. 8, which Algorithm 1 does not.
//!
//! # `Method::Paper` (Algorithm 1)
//! α = 0, then `iterations` times: (a) the Gold Standard affine camera
//! ([`cafm_affine::estimate`], weighted) from the current 3D landmarks `Xᵢ(α)` to `uᵢ`,
//! decomposed into f, the nearest *proper* rotation R and t; (b) with that camera fixed,
//! the ridge solve `min ‖Aα − b‖²_W + λ‖α/σ‖²`, `A = [f·R₁₂·Bᵢ]`, `bᵢ = uᵢ − t − f·R₁₂·mᵢ`.
//! The result is the last iterate. Differences from the released reference script:
//! - the reference decomposes the affine matrix face3d-style, so its "R" is not a rotation
//!   (|RᵀR − I| up to 0.6 on real data); here R is always proper (|RᵀR − I|, |det R − 1|
//!   at rounding level), which also makes the reported angles meaningful;
//! - the reference reshapes the basis with `PCA.reshape(-1, 3, 49)` (scrambling it) and
//!   subtracts 1 from the landmark indices; those are model/scheme issues handled by
//!   `cafm-model`: the fitter uses the correct per-landmark basis rows
//!   ([`cafm_model::LandmarkBasis`]) of whatever scheme it is given.
//!
//! Step (b) never inverts a matrix and never touches K inside the loop. With the rows
//! scaled by √wᵢ (so zero weights are simply absent), `Λ = λ·diag(1/σ²)` and
//! `G₀ = B·diag(σ²)·Bᵀ` precomputed per [`Fitter`] (3N × 3N), the solution is
//! `α = Λ⁻¹Ãᵀ(I + ÃΛ⁻¹Ãᵀ)⁻¹b̃`, whose 2n × 2n matrix has the 2 × 2 blocks
//! `(f²/λ)·√(wᵢwⱼ)·R₁₂·G₀ᵢⱼ·R₁₂ᵀ` (26 × 26 for 13 landmarks, one Cholesky). Every α
//! produced has the form `diag(σ²)·Bᵀ·c`, so the iterations carry the 3n-vector c:
//! `X = m + G₀c` and `λΣ(α/σ)² = λ·cᵀ(X − m)`; α itself is formed once at the end. When
//! 2n > K (many landmarks) the equivalent primal K × K system is solved instead.
//!
//! # `Method::Exact`
//! Starts from the best-objective iterate of the `iterations` Algorithm 1 steps and runs
//! Levenberg–Marquardt on the manifold over `(ω, log f, t, α)`, `R ← R·exp([ω]×)`
//! ([`cafm_camera::Rotation::perturbed`], so R stays proper), residuals
//! `√wᵢ(f·R₁₂·Xᵢ + t − uᵢ)` and `√λ·αⱼ/σⱼ`. The α block is eliminated by a Schur complement
//! onto the 6 pose parameters, its inverse applied through the same 2n × 2n dual
//! (Woodbury). The α block is damped by `μ·Λ` (Marquardt scaling: the dual matrix only
//! rescales by 1/(1+μ)), the pose block by `μ·diag(JpᵀJp)`; μ follows Nielsen's gain-ratio
//! rule. A step is accepted only if L decreases, so `Exact`'s objective is never above the
//! start's, which is never above `Paper`'s. It stops, `converged = true`, when an accepted
//! step decreases L by less than `relative_tolerance·L` (or, once successive decreases
//! shrink by a steady ratio ρ ≤ 0.1, when the whole remaining decrease they extrapolate
//! to, `rel·ρ/(1−ρ)`, is below a third of that) or the scaled gradient
//! `(Σₖ gₖ²/Hₖₖ)^½` (H the Gauss–Newton diagonal for pose, Λ for α) is below
//! `gradient_tolerance·√L`, or when a rejected step's linear model predicts a decrease
//! below `relative_tolerance·L` (the rounding floor); `iterations` counts Algorithm 1
//! steps plus LM trials.
//! For `Paper`, `converged` reports whether the last step changed L by at most
//! `relative_tolerance·L` (usually not: Algorithm 1 is not a descent method on eq. 8).
//!
//! Why full LM with a Schur complement rather than variable projection (eliminating α, t
//! for fixed f, R): the joint problem is bilinear in f and α, so VarPro's reduced Jacobian
//! needs the derivative of the dual solve with respect to (f, R); the Schur form reuses
//! exactly the factorisation Algorithm 1 already needs, and converges in a handful of
//! steps from Algorithm 1's iterate (mean ≈ 6 on the released model).
//!
//! Reported values are recomputed from α and the camera: `objective` is eq. 8,
//! `residuals` is `projected − observed` for every observed landmark (weight 0 included),
//! `rmse` is their root mean square (unweighted) over the observed landmarks.

mod linalg;
mod problem;
mod solver;

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_model::{LandmarkScheme, ModelError, MorphableModel};

use problem::Problem;
use solver::Bufs;

/// Errors of fitting.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// Fewer usable landmarks than the camera needs.
    #[error("too few landmarks: {got} present, at least {needed} needed")]
    TooFewLandmarks {
        /// Present landmarks (finite, positive weight).
        got: usize,
        /// Needed.
        needed: usize,
    },
    /// The observation count differs from the scheme's landmark count.
    #[error("{got} landmarks given, the scheme {scheme} has {expected}")]
    LandmarkCount {
        /// Scheme name.
        scheme: String,
        /// Landmarks in the scheme.
        expected: usize,
        /// Landmarks given.
        got: usize,
    },
    /// A landmark coordinate or weight is not finite, or a weight is negative.
    #[error("landmark {index}: {message}")]
    BadLandmark {
        /// Landmark index in the scheme.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Options out of range (λ < 0, zero iterations, …).
    #[error("invalid fit options: {message}")]
    Options {
        /// What is wrong.
        message: String,
    },
    /// `weights` has a different length than `points`.
    #[error("{got} weights given, the scheme has {expected} landmarks")]
    WeightCount {
        /// Landmarks in the scheme.
        expected: usize,
        /// Weights given.
        got: usize,
    },
    /// The minimiser produced a non-finite value (numerically degenerate input).
    #[error("the fit produced non-finite values (degenerate landmark configuration)")]
    NotFinite,
    /// The camera could not be estimated (degenerate configuration).
    #[error("camera estimation failed: {0}")]
    Camera(#[from] cafm_affine::AffineError),
    /// The model or scheme is unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// 2D observations of a scheme's landmarks in the y-up image frame, with weights.
/// A missing landmark is `None`.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    /// One entry per scheme landmark.
    pub points: Vec<Option<[f64; 2]>>,
    /// Per-landmark weights wᵢ (default 1).
    pub weights: Vec<f64>,
}

impl Landmarks {
    /// All weights 1.
    pub fn new(points: Vec<Option<[f64; 2]>>) -> Self {
        let weights = vec![1.0; points.len()];
        Self { points, weights }
    }
}

/// Which minimiser to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Method {
    /// A stationary point of eq. 8 over (f, R ∈ SO(3), t2d, α); never above `Paper`.
    #[default]
    Exact,
    /// Algorithm 1 as the paper states it (with a proper rotation).
    Paper,
}

/// Fitting options; [`FitOptions::default`] is the paper's λ = 3000, 10 iterations, `Exact`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Minimiser.
    pub method: Method,
    /// Regularisation weight λ of eq. 8.
    pub lambda: f64,
    /// Algorithm 1 iterations (for `Paper`, and as `Exact`'s start).
    pub iterations: usize,
    /// Most refinement iterations of `Exact`.
    pub max_refinement_iterations: usize,
    /// Convergence: relative decrease of L below this …
    pub relative_tolerance: f64,
    /// … or gradient norm (relative to L) below this.
    pub gradient_tolerance: f64,
}

/// The paper's λ (§2.3, used with the released model's σ).
pub const PAPER_LAMBDA: f64 = 3000.0;

/// λ for models whose σ is the training data's spread: eq. 8 is then the maximum-a-posteriori
/// objective for Gaussian landmark noise of variance λ (pixels²), and this is 1 px noise.
pub const DATA_SPREAD_LAMBDA: f64 = 1.0;

impl FitOptions {
    /// The default options with the λ that suits `model`'s σ: [`PAPER_LAMBDA`] for the CAFM
    /// release (σ only scales the regulariser), [`DATA_SPREAD_LAMBDA`] for models built by
    /// cafm (σ is the data's spread; see [`cafm_model::SigmaMeaning`]).
    pub fn for_model(model: &MorphableModel) -> Self {
        let lambda = match model.sigma_meaning() {
            cafm_model::SigmaMeaning::RegulariserScale => PAPER_LAMBDA,
            _ => DATA_SPREAD_LAMBDA,
        };
        Self {
            lambda,
            ..Self::default()
        }
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            method: Method::Exact,
            lambda: PAPER_LAMBDA,
            iterations: 10,
            max_refinement_iterations: 100,
            relative_tolerance: 1e-12,
            gradient_tolerance: 1e-9,
        }
    }
}

/// A fitted shape and camera.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// Shape coefficients α (length K).
    pub alpha: Vec<f64>,
    /// The camera; `camera.rotation` is proper.
    pub camera: WeakPerspective,
    /// Pitch, yaw, roll of `camera.rotation`.
    pub angles: EulerAngles,
    /// Per-landmark residual `projected − observed` (None for missing landmarks).
    pub residuals: Vec<Option<[f64; 2]>>,
    /// Root mean square landmark distance over the present landmarks (pixels).
    pub rmse: f64,
    /// The objective L(p) of eq. 8 at the result.
    pub objective: f64,
    /// Iterations done (Algorithm 1 plus refinement).
    pub iterations: usize,
    /// Whether the convergence test passed.
    pub converged: bool,
    /// The method that produced this.
    pub method: Method,
}

/// The landmark part of the model a fitter needs (see [`cafm_model::LandmarkBasis`]), with
/// `G₀ = B·diag(σ²)·Bᵀ` precomputed for the dual solve.
#[derive(Debug, Clone)]
pub(crate) struct ModelData {
    /// Landmarks N in the scheme.
    pub n: usize,
    /// Components K.
    pub k: usize,
    pub mean: Vec<[f64; 3]>,
    /// Row-major 3N × K.
    pub basis: Vec<f64>,
    pub sigma: Vec<f64>,
    pub sigma2: Vec<f64>,
    /// Row-major 3N × 3N; only for schemes small enough for the dual (N ≤ 2K).
    pub g0: Option<Vec<f64>>,
}

impl ModelData {
    fn new(lb: cafm_model::LandmarkBasis) -> Self {
        let n = lb.mean.len();
        let k = lb.components;
        let sigma2: Vec<f64> = lb.sigma.iter().map(|s| s * s).collect();
        let g0 = (n <= 2 * k).then(|| {
            let n3 = 3 * n;
            let scaled: Vec<f64> = lb
                .basis
                .chunks_exact(k)
                .flat_map(|row| row.iter().zip(&sigma2).map(|(b, s2)| b * s2))
                .collect();
            let mut g = vec![0.0; n3 * n3];
            for r in 0..n3 {
                for c in 0..=r {
                    let v = linalg::dot(&scaled[r * k..(r + 1) * k], &lb.basis[c * k..(c + 1) * k]);
                    g[r * n3 + c] = v;
                    g[c * n3 + r] = v;
                }
            }
            g
        });
        Self {
            n,
            k,
            mean: lb.mean,
            basis: lb.basis,
            sigma: lb.sigma,
            sigma2,
            g0,
        }
    }
}

/// Precomputed fitting state for one model and scheme; cheap to share across threads
/// (`Send + Sync`, immutable during fits).
#[derive(Debug, Clone)]
pub struct Fitter {
    data: ModelData,
    scheme: String,
    options: FitOptions,
}

/// Reusable scratch memory for [`Fitter::fit_into`]: one per thread makes batch fitting
/// allocation-free after the first fit (except inside `cafm_affine::estimate`).
#[derive(Debug, Clone, Default)]
pub struct FitWorkspace {
    problem: Problem,
    bufs: Bufs,
}

impl FitWorkspace {
    /// An empty workspace; it grows to the problem size on first use.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Smallest number of present, positively weighted landmarks a fit accepts (the affine
/// camera of Algorithm 1 step (a) needs 4 non-coplanar points).
pub const MIN_LANDMARKS: usize = cafm_affine::MIN_POINTS;

impl Fitter {
    /// Prepares fitting `model` with `scheme` and `options`: extracts the scheme's landmark
    /// basis and precomputes `G₀ = B·diag(σ²)·Bᵀ` (3N × 3N) for the dual shape solve.
    pub fn new(
        model: &MorphableModel,
        scheme: &LandmarkScheme,
        options: FitOptions,
    ) -> Result<Self, FitError> {
        validate_options(&options)?;
        let lb = model.landmark_basis(scheme)?;
        let data = ModelData::new(lb);
        if data.sigma.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(FitError::Options {
                message: "every component σ must be finite and positive (eq. 8 divides by it)"
                    .into(),
            });
        }
        Ok(Self {
            data,
            scheme: scheme.name.clone(),
            options,
        })
    }

    /// The options given to [`Fitter::new`].
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// Number of landmarks of the scheme (the length [`Landmarks`] must have).
    pub fn landmark_count(&self) -> usize {
        self.data.n
    }

    /// Number of shape components K.
    pub fn component_count(&self) -> usize {
        self.data.k
    }

    /// Fits with the options given to [`Fitter::new`].
    pub fn fit(&self, landmarks: &Landmarks) -> Result<FitResult, FitError> {
        self.fit_with(landmarks, &self.options)
    }

    /// Fits with other options (same model and scheme).
    pub fn fit_with(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
    ) -> Result<FitResult, FitError> {
        let mut ws = FitWorkspace::new();
        let mut out = FitResult::empty();
        self.fit_into(landmarks, options, &mut ws, &mut out)?;
        Ok(out)
    }

    /// Fits into `out`, reusing its vectors and the scratch memory of `workspace`, for
    /// allocation-free batch fitting (one workspace per thread).
    pub fn fit_into(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        workspace: &mut FitWorkspace,
        out: &mut FitResult,
    ) -> Result<(), FitError> {
        self.fit_mode(landmarks, options, workspace, out, None)
    }

    pub(crate) fn fit_mode(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        ws: &mut FitWorkspace,
        out: &mut FitResult,
        mode: Option<problem::Mode>,
    ) -> Result<(), FitError> {
        validate_options(options)?;
        self.validate_landmarks(landmarks)?;
        let FitWorkspace {
            problem: p,
            bufs: b,
        } = ws;
        p.setup(
            &self.data,
            &landmarks.points,
            &landmarks.weights,
            options.lambda,
            mode,
        );
        b.resize(p);
        let (last, best) = solver::paper(p, b, options.iterations, options.relative_tolerance)?;
        let outcome = match options.method {
            Method::Paper => last,
            Method::Exact => {
                b.coef.copy_from_slice(&b.coefb);
                let mut o = solver::refine(
                    p,
                    b,
                    &best,
                    options.max_refinement_iterations,
                    options.relative_tolerance,
                    options.gradient_tolerance,
                );
                o.iterations += best.iterations;
                o
            }
        };
        p.alpha(&self.data, &b.coef, &mut out.alpha);
        self.finish(landmarks, options, &outcome, out)
    }

    /// Fills residuals, RMSE and the objective of `out` from its α and the outcome's camera.
    fn finish(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        o: &solver::Outcome,
        out: &mut FitResult,
    ) -> Result<(), FitError> {
        let camera = o.pose.camera();
        let k = self.data.k;
        let mut data = 0.0;
        let mut sq = 0.0;
        let mut count = 0usize;
        out.residuals.clear();
        for (j, (p, &w)) in landmarks.points.iter().zip(&landmarks.weights).enumerate() {
            let Some(u) = p else {
                out.residuals.push(None);
                continue;
            };
            let mut x = self.data.mean[j];
            for (a, xa) in x.iter_mut().enumerate() {
                *xa += linalg::dot(
                    &self.data.basis[(3 * j + a) * k..(3 * j + a + 1) * k],
                    &out.alpha,
                );
            }
            let q = camera.project(x);
            let r = [q[0] - u[0], q[1] - u[1]];
            let d2 = r[0] * r[0] + r[1] * r[1];
            data += w * d2;
            sq += d2;
            count += 1;
            out.residuals.push(Some(r));
        }
        let prior: f64 = out
            .alpha
            .iter()
            .zip(&self.data.sigma)
            .map(|(a, s)| (a / s) * (a / s))
            .sum();
        out.objective = data + options.lambda * prior;
        out.rmse = (sq / count.max(1) as f64).sqrt();
        out.camera = camera;
        out.angles = camera.rotation.to_angles();
        out.iterations = o.iterations;
        out.converged = o.converged;
        out.method = options.method;
        let finite = out.objective.is_finite()
            && out.alpha.iter().all(|a| a.is_finite())
            && camera.scale.is_finite()
            && camera.translation.iter().all(|t| t.is_finite());
        if finite {
            Ok(())
        } else {
            Err(FitError::NotFinite)
        }
    }

    fn validate_landmarks(&self, l: &Landmarks) -> Result<(), FitError> {
        let expected = self.data.n;
        if l.points.len() != expected {
            return Err(FitError::LandmarkCount {
                scheme: self.scheme.clone(),
                expected,
                got: l.points.len(),
            });
        }
        if l.weights.len() != expected {
            return Err(FitError::WeightCount {
                expected,
                got: l.weights.len(),
            });
        }
        let mut usable = 0;
        for (index, (p, &w)) in l.points.iter().zip(&l.weights).enumerate() {
            if !w.is_finite() || w < 0.0 {
                return Err(FitError::BadLandmark {
                    index,
                    message: format!("weight {w} is not finite and non-negative"),
                });
            }
            if let Some(p) = p {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(FitError::BadLandmark {
                        index,
                        message: format!("coordinates ({}, {}) are not finite", p[0], p[1]),
                    });
                }
                if w > 0.0 {
                    usable += 1;
                }
            }
        }
        if usable < MIN_LANDMARKS {
            return Err(FitError::TooFewLandmarks {
                got: usable,
                needed: MIN_LANDMARKS,
            });
        }
        Ok(())
    }
}

fn validate_options(o: &FitOptions) -> Result<(), FitError> {
    let bad = |message: String| Err(FitError::Options { message });
    if !(o.lambda.is_finite() && o.lambda > 0.0) {
        return bad(format!("λ = {} must be finite and positive", o.lambda));
    }
    if o.iterations == 0 {
        return bad("iterations must be at least 1".into());
    }
    if !(o.relative_tolerance.is_finite() && o.relative_tolerance >= 0.0) {
        return bad(format!(
            "relative_tolerance = {} must be finite and non-negative",
            o.relative_tolerance
        ));
    }
    if !(o.gradient_tolerance.is_finite() && o.gradient_tolerance >= 0.0) {
        return bad(format!(
            "gradient_tolerance = {} must be finite and non-negative",
            o.gradient_tolerance
        ));
    }
    Ok(())
}

impl FitResult {
    /// A placeholder to be filled by [`Fitter::fit_into`].
    pub fn empty() -> Self {
        Self {
            alpha: Vec::new(),
            camera: WeakPerspective {
                scale: 1.0,
                rotation: Rotation::IDENTITY,
                translation: [0.0; 2],
            },
            angles: EulerAngles::default(),
            residuals: Vec::new(),
            rmse: 0.0,
            objective: 0.0,
            iterations: 0,
            converged: false,
            method: Method::Exact,
        }
    }

    /// The full fitted shape `S(α)`.
    pub fn shape(&self, model: &MorphableModel) -> Result<cafm_model::Shape, FitError> {
        Ok(model.shape(&self.alpha)?)
    }
    /// Every vertex projected into the y-up image frame.
    pub fn projected(&self, model: &MorphableModel) -> Result<Vec<[f64; 2]>, FitError> {
        let s = self.shape(model)?;
        Ok(s.vertices.iter().map(|&v| self.camera.project(v)).collect())
    }
    /// Every vertex in the camera frame, `f·R·X + (t2d, 0)`.
    pub fn posed(&self, model: &MorphableModel) -> Result<Vec<[f64; 3]>, FitError> {
        let s = self.shape(model)?;
        Ok(s.vertices.iter().map(|&v| self.camera.posed(v)).collect())
    }
    /// Fitted image position of every landmark of `scheme`, missing ones included.
    pub fn landmarks(
        &self,
        model: &MorphableModel,
        scheme: &LandmarkScheme,
    ) -> Result<Vec<[f64; 2]>, FitError> {
        let l = model.landmarks(scheme, &self.alpha)?;
        Ok(l.iter().map(|&v| self.camera.project(v)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cafm_model::{Landmark, Provenance};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The dual (2n × 2n) and primal (K × K) shape solves are the same mathematics
    /// (Woodbury); forcing each on the same problem must give the same fit.
    #[test]
    fn dual_and_primal_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (nv, k) = (60, 30);
        let mean = (0..nv)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        let basis = (0..nv * 3 * k)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let sigma = (0..k).map(|_| rng.random_range(0.5..0.8)).collect();
        let prov = Provenance {
            description: "unit test".into(),
            path: None,
            sha256: None,
        };
        let model = MorphableModel::new(mean, basis, sigma, vec![], prov).unwrap();
        let scheme = LandmarkScheme {
            name: "t".into(),
            landmarks: (0..12)
                .map(|i| Landmark {
                    name: format!("l{i}"),
                    weights: vec![(5 * i as u32, 1.0)],
                })
                .collect(),
        };
        let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
        let alpha: Vec<f64> = (0..k).map(|_| rng.random_range(-0.2..0.2)).collect();
        let rot = cafm_camera::Rotation::from_angles(EulerAngles {
            pitch: 10.0,
            yaw: -35.0,
            roll: 5.0,
        });
        let cam = WeakPerspective {
            scale: 150.0,
            rotation: rot,
            translation: [200.0, 250.0],
        };
        let pts = model.landmarks(&scheme, &alpha).unwrap();
        let mut lm = Landmarks::new(
            pts.iter()
                .map(|&x| {
                    let p = cam.project(x);
                    Some([
                        p[0] + rng.random_range(-1.0..1.0),
                        p[1] + rng.random_range(-1.0..1.0),
                    ])
                })
                .collect(),
        );
        lm.points[3] = None;
        lm.weights[5] = 2.5;
        for method in [Method::Paper, Method::Exact] {
            let opts = FitOptions {
                method,
                ..FitOptions::default()
            };
            let mut res = Vec::new();
            for mode in [problem::Mode::Dual, problem::Mode::Primal] {
                let mut ws = FitWorkspace::new();
                let mut out = FitResult::empty();
                fitter
                    .fit_mode(&lm, &opts, &mut ws, &mut out, Some(mode))
                    .unwrap();
                assert_eq!(ws.problem.mode, mode);
                res.push(out);
            }
            let (d, p) = (&res[0], &res[1]);
            assert!((d.objective - p.objective).abs() <= 1e-9 * p.objective);
            let da = d
                .alpha
                .iter()
                .zip(&p.alpha)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(da < 1e-7, "{method:?}: α differs by {da:e}");
            assert!((d.camera.scale - p.camera.scale).abs() < 1e-7 * p.camera.scale);
        }
    }
}
