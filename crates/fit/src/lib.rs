//! Fitting a morphable model to 2D landmarks (CAFM §2.3): minimise eq. 8,
//! `L(p) = Σᵢ wᵢ‖f·Pr·R·Xᵢ(α) + t2d − uᵢ‖² + λ Σⱼ (αⱼ/σⱼ)²`,
//! over the weak-perspective camera (f, R, t2d) and the shape coefficients α.
//!
//! [`Method::Paper`] is Algorithm 1 as published; [`Method::Exact`] (the default) reaches
//! a stationary point of eq. 8, which Algorithm 1 does not.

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

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            method: Method::Exact,
            lambda: 3000.0,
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
        let FitWorkspace { problem: p, bufs: b } = ws;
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
                *xa += linalg::dot(&self.data.basis[(3 * j + a) * k..(3 * j + a + 1) * k], &out.alpha);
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
    pub fn landmarks(&self, model: &MorphableModel, scheme: &LandmarkScheme) -> Result<Vec<[f64; 2]>, FitError> {
        let l = model.landmarks(scheme, &self.alpha)?;
        Ok(l.iter().map(|&v| self.camera.project(v)).collect())
    }
}
