//! The crate's error type, [`EvalError`], and the typed problems it carries.

use cafm_dataset::DatasetError;
use cafm_fit::FitError;
use cafm_model::ModelError;

/// Errors of evaluation and calibration. Problems of single rows are not errors: such
/// rows are reported as not evaluated, with the reason.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// A normaliser names a landmark the scheme does not have.
    #[error(
        "normaliser for scheme {scheme}: no landmark named {name:?} (its landmarks: {})",
        .landmarks.join(", ")
    )]
    UnknownLandmark {
        /// The scheme's name.
        scheme: String,
        /// The name asked for.
        name: String,
        /// The scheme's landmark names, in order.
        landmarks: Vec<String>,
    },
    /// Options out of range (no folds, a non-positive move limit or λ, …).
    #[error("invalid options: {problem}")]
    Options {
        /// What is wrong.
        problem: OptionProblem,
    },
    /// Nothing could be evaluated (no row, or every row failed).
    #[error(
        "no landmark could be evaluated: {}",
        match .first {
            Some(f) => format!("{} rows; first: {}: {}", .rows, f.image, f.reason),
            None => "the input has no rows".to_string(),
        }
    )]
    NothingEvaluated {
        /// Rows read.
        rows: usize,
        /// The first row that failed, if there was a row.
        first: Option<RowFailure>,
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

/// A row that could not be evaluated, as [`EvalError::NothingEvaluated`] names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowFailure {
    /// The row's image name.
    pub image: String,
    /// Why it failed.
    pub reason: String,
}

/// What is wrong with the options of an evaluation or calibration
/// ([`EvalError::Options`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptionProblem {
    /// A normaliser text is neither `A,B` (two different names), `bbox` nor `auto`.
    #[error("normaliser {text:?}: expected two different landmark names `A,B`, `bbox` or `auto`")]
    Normaliser {
        /// The text given.
        text: String,
    },
    /// Zero worker threads.
    #[error("threads must be at least 1")]
    NoThreads,
    /// The worker threads could not be started.
    #[error("cannot start {threads} threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The thread pool's message.
        message: String,
    },
    /// The move limit is not finite and positive.
    #[error("the move limit must be finite and > 0, got {value}")]
    MoveLimit {
        /// The limit.
        value: f64,
    },
    /// The model has no triangles, so no surface to move points on.
    #[error("the model has no triangles: no surface to move points on")]
    NoTriangles,
    /// The significance is not finite and ≥ 0.
    #[error("significance must be finite and ≥ 0, got {value}")]
    Significance {
        /// The significance.
        value: f64,
    },
    /// Zero alternation sweeps.
    #[error("max_sweeps must be at least 1")]
    NoSweeps,
    /// A λ candidate is not finite and positive.
    #[error("λ candidates must be finite and > 0, got {value}")]
    Lambda {
        /// The candidate.
        value: f64,
    },
    /// No λ to try.
    #[error("no λ to try")]
    NoLambda,
    /// The fold count is not in `2..=rows`.
    #[error("{folds} folds for {rows} rows: need 2 ≤ folds ≤ rows")]
    Folds {
        /// Folds asked for.
        folds: usize,
        /// Rows given.
        rows: usize,
    },
}

impl From<OptionProblem> for EvalError {
    fn from(problem: OptionProblem) -> Self {
        EvalError::Options { problem }
    }
}
