//! Fitting a morphable model to 2D landmarks (CAFM §2.3): minimise eq. 8,
//! `L(p) = Σᵢ wᵢ‖f·Pr·R·Xᵢ(α) + t2d − uᵢ‖² + λ Σⱼ (αⱼ/σⱼ)²`,
//! over the weak-perspective camera (f, R, t2d) and the shape coefficients α.
//!
//! [`Method::Paper`] is Algorithm 1 as published; [`Method::Exact`] (the default) reaches
//! a stationary point of eq. 8, which Algorithm 1 does not.

use cafm_camera::{EulerAngles, WeakPerspective};
use cafm_model::{LandmarkScheme, ModelError, MorphableModel};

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

/// Precomputed fitting state for one model and scheme; cheap to share across threads.
#[derive(Debug, Clone)]
pub struct Fitter {
    _private: (),
}

impl Fitter {
    /// Prepares fitting `model` with `scheme` and `options`.
    pub fn new(
        model: &MorphableModel,
        scheme: &LandmarkScheme,
        options: FitOptions,
    ) -> Result<Self, FitError> {
        let _ = (model, scheme, options);
        todo!()
    }

    /// Fits with the options given to [`Fitter::new`].
    pub fn fit(&self, landmarks: &Landmarks) -> Result<FitResult, FitError> {
        let _ = landmarks;
        todo!()
    }

    /// Fits with other options (same model and scheme).
    pub fn fit_with(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
    ) -> Result<FitResult, FitError> {
        let _ = (landmarks, options);
        todo!()
    }
}

impl FitResult {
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
