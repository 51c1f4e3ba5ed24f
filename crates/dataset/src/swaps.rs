//! [`crate::RunOptions::check_swaps`]: each fitted row refitted under the mirror hypotheses
//! of the scheme's symmetric pairs ([`Fitter::check_swaps`]); a row whose best swapped fit
//! has an objective below [`cafm_fit::SWAP_RATIO`] times its own is listed in `swaps.csv`,
//! never refitted in place.

use cafm_fit::{FitResult, Fitter, Landmarks};
use cafm_model::Symmetry;

use crate::input::InputRow;
use crate::output::{push_field, push_num};

/// The header of `swaps.csv` (the columns of `cargo xtask evaluate --flag`'s file).
pub(crate) const SWAPS_HEADER: &str =
    "image,line,swap,objective,swapped_objective,rmse,swapped_rmse\n";

/// A row flagged by the label-swap check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct SwapRecord {
    /// 0-based output row (of `params.csv`).
    pub row: u64,
    /// The image name.
    pub image: String,
    /// 1-based line of the row in its landmark file.
    pub line: u64,
    /// The swap: a part of the scheme's symmetry (`eyes`, `ears`) or `mirror`.
    pub swap: String,
    /// The objective minimised (`loss_objective`) as annotated.
    pub objective: f64,
    /// The same with the labels swapped.
    pub swapped_objective: f64,
    /// Landmark RMSE (pixels) as annotated.
    pub rmse: f64,
    /// Landmark RMSE (pixels) with the labels swapped.
    pub swapped_rmse: f64,
}

impl SwapRecord {
    /// The record's line of `swaps.csv` (its `row` is not a column).
    pub(crate) fn csv_line(&self) -> String {
        let mut line = String::with_capacity(96);
        push_field(&mut line, &self.image);
        line.push(',');
        line.push_str(&self.line.to_string());
        line.push(',');
        push_field(&mut line, &self.swap);
        for v in [
            self.objective,
            self.swapped_objective,
            self.rmse,
            self.swapped_rmse,
        ] {
            line.push(',');
            push_num(&mut line, v);
        }
        line.push('\n');
        line
    }
}

/// The row's flag, if its best swap fits far better (`row` is filled in when tallied). A
/// hypothesis check that fails (its refit did) flags nothing.
pub(crate) fn check_row(
    fitter: &Fitter,
    symmetry: &Symmetry,
    row: &InputRow,
    observed: &Landmarks,
    fit: &FitResult,
) -> Option<SwapRecord> {
    let check = fitter
        .check_swaps(observed, fit, symmetry, fitter.options())
        .ok()?;
    let best = check.flagged()?;
    Some(SwapRecord {
        row: 0,
        image: row.image.clone(),
        line: row.line,
        swap: best.name.clone(),
        objective: check.objective,
        swapped_objective: best.objective,
        rmse: fit.rmse,
        swapped_rmse: best.rmse,
    })
}
