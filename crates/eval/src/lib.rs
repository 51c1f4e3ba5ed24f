//! How well a fit predicts points it has not seen, and where a dataset's annotations sit
//! on the model.
//!
//! **Leave-one-landmark-out (LOLO)**, [`evaluate`]: for every row and every annotated
//! landmark j, fit eq. 8 to the row's other landmarks, predict j with the fitted shape and
//! camera (eqs. 2–3), and divide the distance to j's annotation by a size of the face
//! ([`Normaliser`]: the inter-ocular distance for schemes with `left_eye` and `right_eye`,
//! else the landmarks' bounding-box diagonal, or a named pair). A fit's RMSE on its own
//! points says little (49 components can hit 9 points); LOLO is the honest measure.
//! The same pass flags annotations far from their prediction ([`EvalReport::flagged`]).
//!
//! **Scheme calibration**, [`calibrate`]: for each landmark, learn the point on the mesh
//! surface (a triangle and barycentric weights) that best predicts a training set's
//! annotations, alternating leave-one-out fits and small least-squares moves, optionally
//! symmetric, with per-landmark noise ([`cafm_model::LandmarkNoise`]) and λ chosen by the
//! training LOLO error.
//!
//! Rows come from `cafm_dataset`'s streaming readers; fits run in parallel (rayon) and
//! results are in input order, identical for any thread count.
//!
//! ```no_run
//! use cafm_dataset::{InputFormat, LandmarkReader};
//! use cafm_eval::{EvalOptions, evaluate};
//! use cafm_model::MorphableModel;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let model = MorphableModel::load("CAFM".as_ref())?;
//! let scheme = model.scheme("cat9").ok_or("no cat9")?;
//! let rows = LandmarkReader::open("cat9-folder".as_ref(), InputFormat::Cat9, scheme, None)?;
//! let report = evaluate(&model, scheme, rows, &EvalOptions::default())?;
//! println!("{}", report.table()); // mean, median, p90 per landmark, in IOD
//! # Ok(())
//! # }
//! ```

mod calibrate;
mod error;
mod lolo;
mod surface;
mod swaps;

pub use calibrate::{
    CalibrateOptions, Calibration, CrossValidation, DEFAULT_MAX_MOVE_SPACINGS,
    DEFAULT_SIGNIFICANCE, ErrorSummary, LambdaTrial, calibrate, cross_validate, scheme_json,
};
pub use error::{EvalError, OptionProblem, RowFailure};
pub use lolo::{
    EvalOptions, EvalReport, Flag, Normaliser, NotEvaluated, RowEval, Sample, Stats, evaluate,
    evaluate_samples, read_samples,
};
pub use surface::{mirror_map, vertex_spacing};
pub use swaps::{SwapFlag, check_swaps, swaps_csv};
