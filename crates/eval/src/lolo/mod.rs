//! Leave-one-landmark-out evaluation: fit all points of a row but one, predict the one
//! left out, divide the distance by a size of the face.
//!
//! [`evaluate`] ([`run`]) reads rows ([`sample`]) and runs the leave-one-out pass
//! ([`engine`]) under [`EvalOptions`] ([`options`]) with a [`Normaliser`]
//! ([`normaliser`]); the results are an [`EvalReport`] ([`report`]).

mod engine;
mod normaliser;
mod options;
mod report;
mod run;
mod sample;

pub(crate) use engine::{Engine, LeftOut};
pub use normaliser::Normaliser;
pub use options::EvalOptions;
pub use report::{EvalReport, Flag, NotEvaluated, RowEval, Stats};
pub(crate) use run::with_threads;
pub use run::{evaluate, evaluate_samples};
pub use sample::{Sample, read_samples};
