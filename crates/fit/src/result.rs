//! What a fit returns: the shape coefficients, the camera and how well they explain the
//! landmarks.

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_model::{LandmarkScheme, MorphableModel};

use crate::error::FitError;
use crate::options::Method;

/// How a fit stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Convergence {
    /// `Exact`: a convergence test passed (a stationary point of eq. 8 to the tolerances).
    Converged,
    /// `Exact`: the iteration limit was reached (or the damping ran out) before any
    /// convergence test passed; the result is still the best point found.
    #[default]
    NotConverged,
    /// `Paper`: Algorithm 1 runs a fixed number of iterations and has no convergence test.
    FixedIterations,
}

impl Convergence {
    /// Every state, in the order of [`Convergence::NAMES`].
    pub const ALL: [Convergence; 3] = [
        Convergence::Converged,
        Convergence::NotConverged,
        Convergence::FixedIterations,
    ];
    /// The names of [`Convergence::ALL`] (Python's `Fit.convergence`).
    pub const NAMES: [&'static str; 3] = [
        Convergence::Converged.name(),
        Convergence::NotConverged.name(),
        Convergence::FixedIterations.name(),
    ];

    /// `converged`, `not_converged` or `fixed_iterations`.
    pub const fn name(self) -> &'static str {
        match self {
            Convergence::Converged => "converged",
            Convergence::NotConverged => "not_converged",
            Convergence::FixedIterations => "fixed_iterations",
        }
    }

    /// The word written to `params.csv`'s `converged` column: `true`, `false` or `fixed`.
    pub fn as_str(self) -> &'static str {
        match self {
            Convergence::Converged => "true",
            Convergence::NotConverged => "false",
            Convergence::FixedIterations => "fixed",
        }
    }
}

impl std::fmt::Display for Convergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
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
    /// The objective L(p) of eq. 8 at the result: the *squared* data term
    /// `Σ wᵢeᵢ² + λ Σ (αⱼ/σⱼ)²`, whatever the loss. For a robust loss this is not what was
    /// minimised (that is [`FitResult::loss_objective`]); it is the value to compare with
    /// plain fits.
    pub objective: f64,
    /// The λ of eq. 8 the fit used (the options' or the model's own).
    pub lambda: f64,
    /// Iterations done (Algorithm 1 plus refinement).
    pub iterations: usize,
    /// How the fit stopped.
    pub convergence: Convergence,
    /// The method that produced this.
    pub method: Method,
    /// Per landmark, the robust loss's final IRLS weight `ρ'(e)/(2e)` at its residual
    /// distance e (1 for the squared loss; near 0 for points the fit distrusted; None for
    /// missing landmarks). The fit's effective weight is this times the landmark weight.
    pub robust_weights: Vec<Option<f64>>,
    /// The objective actually minimised: `Σ wᵢ·ρ(eᵢ) + λ Σ (αⱼ/σⱼ)²` with ρ the options'
    /// [`crate::Loss`] of each landmark's residual distance eᵢ (equal to
    /// [`FitResult::objective`] for the squared loss, ρ(e) = e²). Robust fits are compared
    /// with each other on this value.
    pub loss_objective: f64,
}

impl FitResult {
    /// A placeholder to be filled by [`crate::Fitter::fit_into`].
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
            lambda: 0.0,
            iterations: 0,
            convergence: Convergence::NotConverged,
            method: Method::Exact,
            robust_weights: Vec::new(),
            loss_objective: 0.0,
        }
    }

    /// Whether a convergence test passed (`false` for `Paper`, which has none).
    pub fn converged(&self) -> bool {
        self.convergence == Convergence::Converged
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
