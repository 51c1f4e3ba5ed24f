//! What a calibration returns: the calibrated scheme, the training errors before and
//! after, every λ tried, and the `calibration` record written with the scheme file.

use cafm_model::{LandmarkNoise, LandmarkScheme};

use super::options::CalibrateOptions;
use crate::lolo::EvalReport;

/// Per-landmark and overall mean leave-one-out error.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ErrorSummary {
    /// Mean over every evaluated (row, landmark).
    pub mean: f64,
    /// Mean per landmark, in scheme order (serialised as a map).
    #[serde(serialize_with = "ordered_means")]
    pub per_landmark: Vec<(String, f64)>,
}

fn ordered_means<S: serde::Serializer>(v: &[(String, f64)], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, x) in v {
        m.serialize_entry(k, x)?;
    }
    m.end()
}

impl ErrorSummary {
    /// The summary of a report.
    pub fn of(r: &EvalReport) -> Self {
        Self {
            mean: r.mean,
            per_landmark: r
                .per_landmark
                .iter()
                .map(|(n, s)| (n.clone(), s.mean))
                .collect(),
        }
    }
}

/// The outcome of one λ.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LambdaTrial {
    /// λ.
    pub lambda: f64,
    /// Training leave-one-out mean of the input scheme at this λ.
    pub before: f64,
    /// Training leave-one-out mean of the calibrated scheme at this λ.
    pub after: f64,
    /// The mean after each sweep (the first is the input scheme's).
    pub sweeps: Vec<f64>,
}

/// A calibrated scheme and how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The calibrated scheme (same name and landmark order as the input).
    pub scheme: LandmarkScheme,
    /// The estimated per-landmark noise, if `noise` was asked for and helped.
    pub noise: Option<LandmarkNoise>,
    /// The chosen λ.
    pub lambda: f64,
    /// Training error of the input scheme at the base λ (`fit.lambda`).
    pub before: ErrorSummary,
    /// Training error of the calibrated scheme at the chosen λ.
    pub after: ErrorSummary,
    /// Every λ tried.
    pub trials: Vec<LambdaTrial>,
    /// How far each landmark moved on the mean shape (model units).
    pub moved: Vec<f64>,
    /// The move limit used (model units).
    pub max_move: f64,
    /// The mean mesh's median edge length (model units).
    pub vertex_spacing: f64,
    /// Training rows and how many had at least one evaluated landmark.
    pub rows: usize,
    /// Rows with an evaluated landmark.
    pub evaluated_rows: usize,
}

impl Calibration {
    /// The `calibration` record of the output file: training set, its size, the options,
    /// the training leave-one-out error before and after, every λ tried, the moves.
    pub fn record(&self, training: &str, options: &CalibrateOptions) -> serde_json::Value {
        let moved: serde_json::Map<String, serde_json::Value> = self
            .scheme
            .landmarks
            .iter()
            .zip(&self.moved)
            .map(|(l, m)| (l.name.clone(), serde_json::Value::from(*m)))
            .collect();
        serde_json::json!({
            "training_set": training,
            "start_scheme": self.scheme.name,
            "rows": self.rows,
            "evaluated_rows": self.evaluated_rows,
            "options": {
                "method": options.fit.method.name(),
                "lambda": self.lambda,
                "lambdas_tried": self.trials.iter().map(|t| t.lambda).collect::<Vec<_>>(),
                "symmetric": options.symmetric,
                "max_move": self.max_move,
                "vertex_spacing": self.vertex_spacing,
                "noise": options.noise,
                "max_sweeps": options.max_sweeps,
                "significance": options.significance,
                "normaliser": format!("{:?}", options.normaliser),
            },
            "lolo_before": self.before,
            "lolo_after": self.after,
            "trials": self.trials,
            "moved": moved,
        })
    }
}

/// Scheme file text for `scheme` with optional per-landmark noise and a `calibration`
/// record: [`LandmarkScheme::to_json`], the writer beside the scheme reader in cafm-model.
pub fn scheme_json(
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    calibration: Option<&serde_json::Value>,
) -> String {
    scheme.to_json(noise, calibration)
}
