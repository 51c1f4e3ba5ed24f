//! The landmarks a run was fitted to: the input `summary.json` names (`options.landmarks`,
//! read as its `format` with its `scheme`), read once per generation on the first row page
//! that asks, so each row page can show every landmark's fitted and given position and the
//! residual between them. The input is read on the server and never served.

use std::path::Path;

use cafm_dataset::{InputFormat, LandmarkReader};
use cafm_model::LandmarkScheme;
use serde_json::Value;

use crate::table::Table;

/// The given landmarks of every `params.csv` row, or why there are none.
#[derive(Debug)]
pub(crate) struct Given {
    /// Landmarks per row (the scheme's count).
    per_row: usize,
    /// `per_row` points per `params.csv` row, in its order; NaN where the input had none
    /// (a missing landmark, a row that did not parse, a row the input does not hold).
    points: Vec<[f64; 2]>,
}

impl Given {
    /// Reads the input that `summary` (the run's `summary.json`) names, for the rows of
    /// `table`; the reason as text when it cannot.
    pub(crate) fn load(summary: &Value, table: &Table) -> Result<Given, String> {
        let opts = &summary["options"];
        let path = opts["landmarks"]
            .as_str()
            .ok_or("summary.json names no landmark input")?;
        let format: InputFormat = opts["format"]
            .as_str()
            .ok_or("summary.json names no input format")?
            .parse()
            .map_err(|e| format!("{e}"))?;
        let scheme = scheme(opts, summary)?;
        let height = opts["image_height"].as_f64();
        let mut reader = LandmarkReader::open(Path::new(path), format, &scheme, height)
            .map_err(|e| format!("the input {path} cannot be read now: {e}"))?;
        let per_row = scheme.len();
        let mut points = vec![[f64::NAN; 2]; per_row * table.len];
        let mut seen = vec![false; table.len];
        for (i, item) in reader.by_ref().enumerate() {
            let Ok(row) = item else {
                return Err(format!("the input {path} cannot be read now"));
            };
            // Rows are in input order; a key that moved (or repeats) is found by name.
            let at = if i < table.len && table.image(i) == row.image {
                Some(i)
            } else {
                table.by_image.get(row.image.as_str()).map(|&r| r as usize)
            };
            let (Some(at), Ok(ps)) = (at, row.points) else {
                continue;
            };
            if std::mem::replace(&mut seen[at], true) {
                continue;
            }
            for (k, p) in ps.iter().take(per_row).enumerate() {
                if let Some(p) = p {
                    points[at * per_row + k] = *p;
                }
            }
        }
        Ok(Given { per_row, points })
    }

    /// The given position of each landmark of `row` (`None` where the input had none).
    pub(crate) fn row(&self, row: usize) -> Vec<Option<[f64; 2]>> {
        let from = row * self.per_row;
        self.points
            .get(from..from + self.per_row)
            .unwrap_or(&[])
            .iter()
            .map(|p| p.iter().all(|c| c.is_finite()).then_some(*p))
            .collect()
    }
}

/// The scheme the run was fitted with: a built-in by name, or the scheme file it names.
fn scheme(opts: &Value, summary: &Value) -> Result<LandmarkScheme, String> {
    if let Some(file) = opts["scheme_file"].as_str() {
        let vertices = summary["model"]["vertices"]
            .as_u64()
            .ok_or("summary.json has no model vertex count")?;
        return LandmarkScheme::read(Path::new(file), vertices as usize)
            .map_err(|e| format!("the scheme file {file}: {e}"));
    }
    let name = opts["scheme"]
        .as_str()
        .ok_or("summary.json names no scheme")?;
    LandmarkScheme::builtin(name)
        .ok_or_else(|| format!("the scheme `{name}` is the model's own; its input is not read"))
}
