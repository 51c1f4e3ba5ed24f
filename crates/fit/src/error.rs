//! The errors of fitting.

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
    /// A landmark coordinate or weight is not finite, or a weight is negative.
    #[error("landmark {index}: {message}")]
    BadLandmark {
        /// Landmark index in the scheme.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// λ outside the accepted range (or not a number); see `check_lambda`.
    #[error(
        "λ = {lambda:e} is outside [{min:e}, {max:e}] (below, the fit is indeterminate in \
         floating point; above, α is 0)"
    )]
    LambdaOutOfRange {
        /// The λ given.
        lambda: f64,
        /// The smallest λ accepted, `MIN_LAMBDA`.
        min: f64,
        /// The largest λ accepted, `MAX_LAMBDA`.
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
    /// Options out of range (zero iterations, a negative tolerance, …).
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
    /// A group fit failed as a whole (not because of one image).
    #[error("the group fit failed: {message}")]
    Group {
        /// Why.
        message: String,
    },
    /// The model or scheme is unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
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
