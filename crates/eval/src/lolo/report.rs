//! What an evaluation reports: per row, per landmark and overall errors, the flagged
//! annotations, and the table and CSV made from them.

use std::path::PathBuf;

use serde::ser::{SerializeMap, Serializer};

/// A landmark that is annotated but could not be predicted.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NotEvaluated {
    /// Landmark name.
    pub landmark: String,
    /// Why (the fit without it failed, …).
    pub reason: String,
}

/// The leave-one-out result of one row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RowEval {
    /// Image name.
    pub image: String,
    /// The file the row came from.
    pub file: PathBuf,
    /// 1-based line in that file.
    pub line: u64,
    /// The row's normaliser in pixels (`None` when it could not be computed).
    pub normaliser_px: Option<f64>,
    /// Why no landmark of the row was evaluated (malformed row, normaliser missing, …).
    pub reason: Option<String>,
    /// Per scheme landmark: the leave-one-out error divided by the normaliser (`None`:
    /// not annotated or not evaluated).
    pub errors: Vec<Option<f64>>,
    /// Per scheme landmark: the predicted position in pixels (y down).
    pub predicted: Vec<Option<[f64; 2]>>,
    /// Annotated landmarks whose prediction failed, with the reason.
    pub not_evaluated: Vec<NotEvaluated>,
}

/// Mean, median and 90th percentile of a set of errors.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Number of errors.
    pub count: usize,
    /// Mean (NaN when empty).
    pub mean: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// 90th percentile, nearest rank (the ⌈0.9·n⌉-th smallest).
    pub p90: f64,
}

impl Stats {
    /// The statistics of `values` (any order).
    pub fn of(values: &[f64]) -> Self {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return Self {
                count: 0,
                mean: f64::NAN,
                median: f64::NAN,
                p90: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let rank = (0.9 * n as f64).ceil() as usize;
        Self {
            count: n,
            mean,
            median,
            p90: v[rank.clamp(1, n) - 1],
        }
    }
}

/// The result of [`evaluate`](super::evaluate): statistics per landmark and overall, and every row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    /// Scheme name.
    pub scheme: String,
    /// Rows read.
    pub rows: usize,
    /// Rows with at least one evaluated landmark.
    pub evaluated_rows: usize,
    /// Landmark names, in scheme order (the order of every per-row list).
    pub landmarks: Vec<String>,
    /// What errors are divided by.
    pub normaliser: String,
    /// Method and λ of the leave-one-out fits.
    pub method: String,
    /// λ of eq. 8.
    pub lambda: f64,
    /// Number of evaluated (row, landmark) errors.
    pub evaluated: usize,
    /// Number of annotated (row, landmark) pairs that were not evaluated.
    pub not_evaluated: usize,
    /// Mean over every evaluated error.
    pub mean: f64,
    /// Median over every evaluated error.
    pub median: f64,
    /// 90th percentile (nearest rank) over every evaluated error.
    pub p90: f64,
    /// Statistics per landmark, in scheme order (serialised as a map name → stats).
    #[serde(serialize_with = "ordered_map")]
    pub per_landmark: Vec<(String, Stats)>,
    /// Every row, in input order.
    pub per_row: Vec<RowEval>,
}

fn ordered_map<S: Serializer>(v: &[(String, Stats)], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, st) in v {
        m.serialize_entry(k, st)?;
    }
    m.end()
}

/// One annotation whose leave-one-out error exceeds K × that landmark's median.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Flag {
    /// Image name.
    pub image: String,
    /// Landmark name.
    pub landmark: String,
    /// Normalised leave-one-out error.
    pub error: f64,
    /// Predicted position in pixels (y down).
    pub predicted: [f64; 2],
}

impl EvalReport {
    /// Annotations whose error exceeds `k` × their landmark's median: candidates for
    /// mislabelled points and swapped ears, worst first.
    pub fn flagged(&self, k: f64) -> Vec<Flag> {
        let mut out = Vec::new();
        for row in &self.per_row {
            for (j, (e, p)) in row.errors.iter().zip(&row.predicted).enumerate() {
                if let (Some(e), Some(p)) = (e, p)
                    && *e > k * self.per_landmark[j].1.median
                {
                    out.push(Flag {
                        image: row.image.clone(),
                        landmark: self.landmarks[j].clone(),
                        error: *e,
                        predicted: *p,
                    });
                }
            }
        }
        out.sort_by(|a, b| b.error.total_cmp(&a.error));
        out
    }

    /// The flags as CSV text: `image,landmark,error,predicted_x,predicted_y` (RFC 4180
    /// quoting for names with commas, quotes or line breaks; shortest round-trip floats).
    pub fn flags_csv(flags: &[Flag]) -> String {
        fn field(s: &str) -> String {
            if s.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        }
        let mut out = String::from("image,landmark,error,predicted_x,predicted_y\n");
        for f in flags {
            out += &format!(
                "{},{},{:?},{:?},{:?}\n",
                field(&f.image),
                field(&f.landmark),
                f.error,
                f.predicted[0],
                f.predicted[1]
            );
        }
        out
    }

    /// A plain-text table: one line per landmark (n, mean, median, p90) and the overall.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>6} {:>8} {:>8} {:>8}\n",
            "landmark", "n", "mean", "median", "p90"
        );
        let line = |name: &str, st: &Stats| {
            format!(
                "{:<16} {:>6} {:>8.4} {:>8.4} {:>8.4}\n",
                name, st.count, st.mean, st.median, st.p90
            )
        };
        for (name, st) in &self.per_landmark {
            s += &line(name, st);
        }
        s += &line(
            "overall",
            &Stats {
                count: self.evaluated,
                mean: self.mean,
                median: self.median,
                p90: self.p90,
            },
        );
        s
    }
}
