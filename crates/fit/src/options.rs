//! Fitting options: the minimiser, λ of eq. 8 and the stopping rules.

use std::fmt;
use std::str::FromStr;

use cafm_model::MorphableModel;

use crate::error::{FitError, OptionProblem};
use crate::loss::Loss;

/// Which minimiser to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Method {
    /// A stationary point of eq. 8 over (f, R ∈ SO(3), t2d, α), by Newton steps on the pose
    /// with α eliminated (see the crate docs); in the tests never above `Paper`.
    #[default]
    Exact,
    /// Algorithm 1 as the paper states it (with a proper rotation).
    Paper,
}

impl Method {
    /// Every method, in the order of [`Method::NAMES`].
    pub const ALL: [Method; 2] = [Method::Exact, Method::Paper];
    /// The names of [`Method::ALL`]: the one list the command line, Python and the output
    /// files use.
    pub const NAMES: [&'static str; 2] = [Method::Exact.name(), Method::Paper.name()];

    /// `exact` or `paper`.
    pub const fn name(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Paper => "paper",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = FitError;
    /// One of [`Method::NAMES`]; anything else is [`FitError::UnknownName`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::error::parse_name("method", s, &Self::ALL, Self::name)
    }
}

/// Fitting options. [`FitOptions::default`] is `Exact` (from one Algorithm 1 iteration),
/// 10 Algorithm 1 iterations for `Paper` and
/// `lambda: None`, which means the λ that suits the model being fitted
/// ([`FitOptions::model_lambda`]); set `lambda` to override it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Minimiser.
    pub method: Method,
    /// Regularisation weight λ of eq. 8; `None`: the model's own ([`FitOptions::model_lambda`]).
    pub lambda: Option<f64>,
    /// Algorithm 1 iterations of `Paper`.
    pub iterations: usize,
    /// Algorithm 1 iterations that start `Exact` (its Newton steps need only a pose near
    /// the minimum's basin; one iteration gives it, and more rarely change the minimum
    /// reached while each costs about a Newton step).
    pub start_iterations: usize,
    /// Most Newton trials of `Exact` (and of the robust losses' refinement).
    pub max_refinement_iterations: usize,
    /// Convergence: relative decrease of L below this …
    pub relative_tolerance: f64,
    /// … or gradient norm (relative to L) below this.
    pub gradient_tolerance: f64,
    /// Loss on each landmark's residual distance ([`Loss::Squared`]: eq. 8 as written);
    /// a robust loss is minimised by IRLS inside `Exact` (`Paper` refuses it).
    pub loss: Loss,
}

/// The paper's λ (§2.3, used with the released model's σ).
pub const PAPER_LAMBDA: f64 = 3000.0;

/// λ for models whose σ is the training data's spread: eq. 8 is then the maximum-a-posteriori
/// objective for Gaussian landmark noise of variance λ (pixels²), and this is 1 px noise.
pub const DATA_SPREAD_LAMBDA: f64 = 1.0;

/// Smallest λ accepted (σ_noise² for 1e-6 px landmark noise). Below it the regulariser is
/// lost in rounding next to the data term of any realistic fit (pixel residuals, σ of order
/// one), the shape block of eq. 8 is numerically singular whenever components outnumber
/// landmark coordinates, and every row would fail; such options are refused up front.
pub const MIN_LAMBDA: f64 = 1e-12;

/// Largest λ accepted: at 1e9 the fitted α is 0 to rounding (the mean shape) for both the
/// CAFM release and the demo model; larger values only hide a typo.
pub const MAX_LAMBDA: f64 = 1e9;

impl FitOptions {
    /// The default options with the model's λ written out (`lambda: Some(…)`).
    pub fn for_model(model: &MorphableModel) -> Self {
        Self {
            lambda: Some(Self::model_lambda(model)),
            ..Self::default()
        }
    }

    /// The λ these options fit `model` with: [`FitOptions::lambda`] when set, else
    /// [`FitOptions::model_lambda`]. The one place the default is decided.
    pub fn resolved_lambda(&self, model: &MorphableModel) -> f64 {
        self.lambda.unwrap_or_else(|| Self::model_lambda(model))
    }

    /// The λ that suits `model`'s σ: [`PAPER_LAMBDA`] for the CAFM release (σ only scales
    /// the regulariser), [`DATA_SPREAD_LAMBDA`] for models whose σ is the data's spread
    /// (models built by cafm; see [`cafm_model::SigmaMeaning`]).
    pub fn model_lambda(model: &MorphableModel) -> f64 {
        match model.sigma_meaning() {
            cafm_model::SigmaMeaning::RegulariserScale => PAPER_LAMBDA,
            _ => DATA_SPREAD_LAMBDA,
        }
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            method: Method::Exact,
            lambda: None,
            iterations: 10,
            start_iterations: 1,
            max_refinement_iterations: 100,
            relative_tolerance: 1e-12,
            gradient_tolerance: 1e-9,
            loss: Loss::Squared,
        }
    }
}

/// Checks that λ lies in [[`MIN_LAMBDA`], [`MAX_LAMBDA`]] (the one rule for every caller:
/// the library, the command line and Python).
pub fn check_lambda(lambda: f64) -> Result<f64, FitError> {
    if (MIN_LAMBDA..=MAX_LAMBDA).contains(&lambda) {
        Ok(lambda)
    } else {
        Err(FitError::LambdaOutOfRange {
            lambda,
            min: MIN_LAMBDA,
            max: MAX_LAMBDA,
        })
    }
}

/// Checks `o`, with `lambda` the λ it resolves to.
pub(crate) fn validate_options(o: &FitOptions, lambda: f64) -> Result<(), FitError> {
    let bad = |problem| Err(FitError::Options { problem });
    check_lambda(lambda)?;
    if o.iterations == 0 {
        return bad(OptionProblem::Iterations);
    }
    if o.start_iterations == 0 {
        return bad(OptionProblem::StartIterations);
    }
    if !(o.relative_tolerance.is_finite() && o.relative_tolerance >= 0.0) {
        return bad(OptionProblem::RelativeTolerance {
            value: o.relative_tolerance,
        });
    }
    if !(o.gradient_tolerance.is_finite() && o.gradient_tolerance >= 0.0) {
        return bad(OptionProblem::GradientTolerance {
            value: o.gradient_tolerance,
        });
    }
    if let Some(scale) = o.loss.scale()
        && !(scale.is_finite() && scale > 0.0)
    {
        return bad(OptionProblem::LossScale { scale });
    }
    if o.method == Method::Paper && !o.loss.is_squared() {
        return bad(OptionProblem::RobustPaper);
    }
    Ok(())
}
