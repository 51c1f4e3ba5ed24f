//! The crate's error type.

use cafm_dataset::DatasetError;
use cafm_fit::FitError;
use cafm_model::ModelError;

/// Errors of evaluation and calibration. Problems of single rows are not errors: such
/// rows are reported as not evaluated, with the reason.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The normaliser cannot be used with the scheme (an unknown landmark name, …).
    #[error("normaliser for scheme {scheme}: {message}")]
    Normaliser {
        /// The scheme's name.
        scheme: String,
        /// What is wrong, naming the landmark.
        message: String,
    },
    /// Options out of range (no folds, a non-positive move limit or λ, …).
    #[error("invalid options: {message}")]
    Options {
        /// What is wrong.
        message: String,
    },
    /// Nothing could be evaluated (no row, or every row failed).
    #[error("no landmark could be evaluated: {message}")]
    NothingEvaluated {
        /// Why, with the first failure.
        message: String,
    },
    /// The landmark input could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The fitter could not be prepared.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// The model or scheme is unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
}
