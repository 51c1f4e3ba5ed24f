//! The errors of fitting.

use std::sync::Arc;

use cafm_model::ModelError;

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
    /// A landmark's coordinates, weight or noise σ cannot be used.
    #[error("landmark {index}: {problem}")]
    BadLandmark {
        /// Landmark index in the scheme.
        index: usize,
        /// What is wrong with it.
        problem: LandmarkProblem,
    },
    /// λ outside [[`crate::MIN_LAMBDA`], [`crate::MAX_LAMBDA`]] (or not a number).
    #[error(
        "λ = {lambda:e} is outside [{min:e}, {max:e}] (below, the fit is indeterminate in \
         floating point; above, α is 0)"
    )]
    LambdaOutOfRange {
        /// The λ given.
        lambda: f64,
        /// The smallest λ accepted ([`crate::MIN_LAMBDA`]).
        min: f64,
        /// The largest λ accepted ([`crate::MAX_LAMBDA`]).
        max: f64,
    },
    /// A name that is not one of an option's values (`--method`, `--loss`, …).
    #[error("unknown {what} {name:?} (expected {})", expected.join(", "))]
    UnknownName {
        /// Which option: `method`, `loss`.
        what: &'static str,
        /// The name given.
        name: String,
        /// The names accepted.
        expected: Vec<&'static str>,
    },
    /// Options out of range (zero iterations, a negative tolerance, …), or arguments that
    /// do not go together (a fit result with landmarks of another fit, …).
    #[error("invalid fit options: {problem}")]
    Options {
        /// What is wrong.
        problem: OptionProblem,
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
    /// [`crate::Fitter::fit_group`] was given no landmark sets.
    #[error("a group fit needs at least one landmark set")]
    EmptyGroup,
    /// One image of a group could not be fitted.
    #[error("group image {image}: {source}")]
    GroupImage {
        /// Index of the image in the group.
        image: usize,
        /// Why.
        source: Box<FitError>,
    },
    /// A group fit failed as a whole (not because of one image), or left a member out.
    #[error("the group fit failed: {reason}")]
    GroupFailed {
        /// Why.
        reason: GroupFailure,
    },
    /// [`crate::Fitter::estimate_noise`]: the rows leave too few residual degrees of
    /// freedom (what the pose and shape do not absorb) to estimate the noise from.
    #[error(
        "too few residuals to estimate the landmark noise: {dof:.1} degrees of freedom, at \
         least {needed} needed (more rows or more landmarks per row)"
    )]
    TooFewResiduals {
        /// Residual degrees of freedom of the rows given.
        dof: f64,
        /// Needed ([`crate::MIN_NOISE_DOF`]).
        needed: f64,
    },
    /// The model or scheme is unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// What is wrong with one landmark ([`FitError::BadLandmark`]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LandmarkProblem {
    /// Its weight is negative, NaN or infinite.
    #[error("weight {weight} is not finite and non-negative")]
    Weight {
        /// The weight given.
        weight: f64,
    },
    /// A coordinate of its point is NaN or infinite.
    #[error("coordinates ({x}, {y}) are not finite")]
    Coordinates {
        /// The point's x.
        x: f64,
        /// The point's y.
        y: f64,
    },
    /// The noise σ given for it ([`crate::Fitter::with_landmark_noise`]) is not finite
    /// and positive.
    #[error("noise σ = {sigma} must be finite and > 0")]
    NoiseSigma {
        /// The σ given.
        sigma: f64,
    },
}

/// What is wrong with the options or arguments of a fit ([`FitError::Options`]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptionProblem {
    /// [`FitOptions::iterations`](crate::FitOptions::iterations) is 0.
    #[error("iterations must be at least 1")]
    Iterations,
    /// [`FitOptions::start_iterations`](crate::FitOptions::start_iterations) is 0.
    #[error("start_iterations must be at least 1")]
    StartIterations,
    /// [`FitOptions::relative_tolerance`](crate::FitOptions::relative_tolerance) is
    /// negative or not finite.
    #[error("relative_tolerance = {value} must be finite and non-negative")]
    RelativeTolerance {
        /// The tolerance given.
        value: f64,
    },
    /// [`FitOptions::gradient_tolerance`](crate::FitOptions::gradient_tolerance) is
    /// negative or not finite.
    #[error("gradient_tolerance = {value} must be finite and non-negative")]
    GradientTolerance {
        /// The tolerance given.
        value: f64,
    },
    /// The robust loss's scale is not finite and positive.
    #[error("loss scale = {scale} px must be finite and positive")]
    LossScale {
        /// The scale given (px).
        scale: f64,
    },
    /// A robust loss with [`Method::Paper`](crate::Method::Paper).
    #[error("a robust loss needs Method::Exact (Algorithm 1 is kept as published)")]
    RobustPaper,
    /// A group fit with another method than `Exact` or another loss than the squared one.
    #[error("a group fit needs Method::Exact and the squared loss")]
    GroupMethod,
    /// A fixed landmark noise σ_n that is not finite and positive.
    #[error("landmark noise σ_n = {sigma} must be finite and positive")]
    NoiseSigma {
        /// The σ_n given.
        sigma: f64,
    },
    /// A component σ of the model is not finite and positive.
    #[error("every component σ must be finite and positive (eq. 8 divides by it)")]
    ComponentSigma {
        /// The first such component.
        component: usize,
        /// Its σ.
        sigma: f64,
    },
    /// A fit result given with other landmarks, or to another fitter, than its own.
    #[error("the fit result does not belong to these landmarks and this fitter")]
    ForeignFit,
    /// A group fit given with other landmark sets, or to another fitter, than its own.
    #[error("the group fit does not belong to these landmark sets and this fitter")]
    ForeignGroupFit,
    /// A posterior used with a model of another component count.
    #[error("the model has {model} components, the posterior {posterior}")]
    ComponentCount {
        /// The model's components.
        model: usize,
        /// The posterior's.
        posterior: usize,
    },
    /// A vertex index beyond the model's vertices.
    #[error("vertex {vertex} out of range (the model has {vertices})")]
    VertexOutOfRange {
        /// The index given.
        vertex: usize,
        /// The model's vertex count.
        vertices: usize,
    },
}

/// Why a group fit failed ([`FitError::GroupFailed`]).
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum GroupFailure {
    /// The joint fit of the whole group failed with this error (shared: every member of
    /// the group reports it).
    #[error(transparent)]
    Fit(Arc<FitError>),
    /// The member's landmarks could not be read, so it was not in the group's fit.
    #[error("the row's points did not parse")]
    Unreadable,
    /// The member got no result.
    #[error("the row was not fitted")]
    NotFitted,
}

/// `s` as the value of `all` whose `name` it is, else [`FitError::UnknownName`].
pub(crate) fn parse_name<T: Copy>(
    what: &'static str,
    s: &str,
    all: &[T],
    name: fn(T) -> &'static str,
) -> Result<T, FitError> {
    all.iter()
        .copied()
        .find(|&v| name(v) == s)
        .ok_or_else(|| FitError::UnknownName {
            what,
            name: s.to_string(),
            expected: all.iter().map(|&v| name(v)).collect(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The texts that reach `params.csv`'s `reason` column, byte for byte.
    #[test]
    fn texts_that_reach_outputs_are_pinned() {
        let few = || FitError::TooFewLandmarks { got: 3, needed: 4 };
        let bad = |index, problem| FitError::BadLandmark { index, problem };
        let group = |reason| FitError::GroupFailed { reason };
        let cases = [
            (few(), "too few landmarks: 3 present, at least 4 needed"),
            (
                bad(3, LandmarkProblem::Weight { weight: -1.0 }),
                "landmark 3: weight -1 is not finite and non-negative",
            ),
            (
                bad(
                    0,
                    LandmarkProblem::Coordinates {
                        x: f64::NAN,
                        y: f64::INFINITY,
                    },
                ),
                "landmark 0: coordinates (NaN, inf) are not finite",
            ),
            (
                bad(7, LandmarkProblem::NoiseSigma { sigma: 0.0 }),
                "landmark 7: noise σ = 0 must be finite and > 0",
            ),
            (
                FitError::NotFinite,
                "the fit produced non-finite values (degenerate landmark configuration)",
            ),
            (
                group(GroupFailure::Unreadable),
                "the group fit failed: the row's points did not parse",
            ),
            (
                group(GroupFailure::NotFitted),
                "the group fit failed: the row was not fitted",
            ),
            (
                group(GroupFailure::Fit(Arc::new(FitError::EmptyGroup))),
                "the group fit failed: a group fit needs at least one landmark set",
            ),
            (
                FitError::GroupImage {
                    image: 2,
                    source: Box::new(few()),
                },
                "group image 2: too few landmarks: 3 present, at least 4 needed",
            ),
            (
                FitError::Options {
                    problem: OptionProblem::LossScale { scale: -1.5 },
                },
                "invalid fit options: loss scale = -1.5 px must be finite and positive",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(e.to_string(), text);
        }
    }
}
