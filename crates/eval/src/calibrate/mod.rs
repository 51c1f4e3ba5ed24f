//! Scheme calibration: where on the mesh surface a dataset's annotations sit.
//!
//! [`calibrate`] ([`run`]) searches λ around an alternation ([`alternate`]) of
//! leave-one-out passes and surface moves ([`update`]) on the triangles each landmark may
//! reach ([`prepare`]); [`cross_validate`] ([`cross`]) holds rows out to measure it.

mod alternate;
mod cross;
mod options;
mod prepare;
mod result;
mod run;
mod update;

pub use cross::{CrossValidation, cross_validate};
pub use options::{CalibrateOptions, DEFAULT_MAX_MOVE_SPACINGS, DEFAULT_SIGNIFICANCE};
pub use result::{Calibration, ErrorSummary, LambdaTrial, scheme_json};
pub use run::calibrate;
