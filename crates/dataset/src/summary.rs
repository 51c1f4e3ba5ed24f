//! What `summary.json` records, and the tally of rows that feeds it.

use std::path::PathBuf;

use cafm_fit::Convergence;

use crate::error::DatasetError;
use crate::estimate::OutputEstimate;
use crate::input::{HeightSource, InputRow};
use crate::noise::{NoiseRecord, RobustWeights};
use crate::output::Writers;
use crate::row::RowOutput;
use crate::swaps::SwapRecord;

/// One failed row in the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FailureRecord {
    /// 0-based row index: the row of `params.csv` (after its header) and of every `.npy`.
    pub row: u64,
    /// The file the row came from.
    pub file: PathBuf,
    /// 1-based line in that file.
    pub line: u64,
    /// The image name.
    pub image: String,
    /// Why it failed: file, line, field and what is wrong.
    pub reason: String,
}

/// A problem that did not fail its row, as `summary.json` lists it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct WarningRecord {
    /// 0-based output row.
    pub row: u64,
    /// The file to blame (the photo).
    pub file: PathBuf,
    /// The row's image name.
    pub image: String,
    /// What is wrong.
    pub reason: String,
}

/// How many rows took their image height from where.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct HeightCounts {
    /// From the JPEG beside a `.cat` file.
    pub jpeg: u64,
    /// From the `image_height` column.
    pub column: u64,
    /// From `--image-height`.
    pub option: u64,
    /// None: y flipped about 0.
    pub none: u64,
}

/// Mean and 95th percentile (nearest rank) of the landmark RMSE of the fitted rows, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RmseStats {
    /// Mean; `None` when nothing was fitted.
    pub mean: Option<f64>,
    /// 95th percentile, nearest rank: the `⌈0.95·n⌉`-th smallest.
    pub p95: Option<f64>,
}

/// The run's options as recorded in `summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OptionsRecord {
    /// The landmark input as given.
    pub landmarks: PathBuf,
    /// Its format.
    pub format: String,
    /// The scheme's name.
    pub scheme: String,
    /// The scheme's file, when read from one.
    pub scheme_file: Option<PathBuf>,
    /// `exact` or `paper`.
    pub method: String,
    /// λ of eq. 8.
    pub lambda: f64,
    /// Algorithm 1 iterations.
    pub iterations: usize,
    /// The outputs, as a `--outputs` list.
    pub outputs: String,
    /// `--image-height`, if given.
    pub image_height: Option<f64>,
    /// `--group-by`, if given; absent from `summary.json` otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub group_by: Option<String>,
    /// The robust loss (`huber`, `cauchy`); absent for the squared loss.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loss: Option<String>,
    /// The robust loss's scale in pixels, given or chosen (`auto_loss_scale`); absent for
    /// the squared loss.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loss_scale: Option<f64>,
}

/// The model as recorded in `summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelRecord {
    /// Where it was loaded from.
    pub path: Option<PathBuf>,
    /// SHA-256 of its bytes (see `Provenance::sha256`).
    pub sha256: Option<String>,
    /// Its provenance text.
    pub description: String,
    /// Vertex count n.
    pub vertices: usize,
    /// Component count K.
    pub components: usize,
}

/// Machine-dependent fields: the only part of `summary.json` that differs between two runs of
/// the same input (for instance with 1 and N threads).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Wall time from preparing the run to the last rename, seconds.
    pub wall_seconds: f64,
    /// Rows processed per wall second.
    pub fits_per_second: f64,
    /// Worker threads used.
    pub threads: usize,
    /// The threads asked for, when fewer were used (at most one per row and a few per core
    /// of the machine); absent from `summary.json` otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threads_asked: Option<usize>,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// The run's number in its output folder (1, 2, …): the generation folder `.cafm-gen-RUN`
    /// holds exactly this run's outputs, and `current` points to it.
    pub run: String,
    /// Rows read.
    pub rows: u64,
    /// Rows fitted (`status = ok`).
    pub fitted: u64,
    /// Fitted rows whose convergence test did not pass (`converged = false`; `Exact` only): the
    /// result is the best point found within the iteration limit.
    pub not_converged: u64,
    /// Fitted rows of `Paper`, which runs a fixed number of iterations with no convergence test
    /// (`converged = fixed`).
    pub fixed_iterations: u64,
    /// Groups of a `--group-by` run (a row with an empty group cell counts as one); absent
    /// from `summary.json` otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub groups: Option<u64>,
    /// Rows failed.
    pub failed: u64,
    /// Every failure, in row order.
    pub failures: Vec<FailureRecord>,
    /// Problems that did not fail a row (a photo for `overlays` missing or unreadable), in row
    /// order; absent from `summary.json` when there are none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<WarningRecord>,
    /// Where the image heights came from.
    pub height_sources: HeightCounts,
    /// Landmark RMSE of the fitted rows.
    pub rmse_px: RmseStats,
    /// The first pass's noise estimate and the scale chosen (`auto_loss_scale`); absent
    /// otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_estimate: Option<NoiseRecord>,
    /// A robust run's points weighted below [`crate::LOW_WEIGHT`]; absent for the squared
    /// loss.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust_weights: Option<RobustWeights>,
    /// Rows flagged by the label-swap check (`check_swaps`, listed in `swaps.csv`); absent
    /// without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub swap_flags: Option<u64>,
    /// Those rows, in row order (in `swaps.csv`, not in `summary.json`).
    #[serde(skip)]
    pub swaps: Vec<SwapRecord>,
    /// The options.
    pub options: OptionsRecord,
    /// The model.
    pub model: ModelRecord,
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
    /// The size expected before the run (printed before writing).
    pub expected_output: OutputEstimate,
    /// Wall time, speed and threads (machine-dependent).
    pub timing: Timing,
}

impl Summary {
    /// The process exit code of the run: 0 if every row was fitted, 2 if some failed
    /// (fatal errors, which return `Err` instead, are 1).
    pub fn exit_code(&self) -> u8 {
        if self.failed == 0 { 0 } else { 2 }
    }
}

pub(crate) fn rmse_stats(values: &mut [f64]) -> RmseStats {
    if values.is_empty() {
        return RmseStats::default();
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    values.sort_unstable_by(f64::total_cmp);
    let rank = (0.95 * values.len() as f64).ceil() as usize;
    RmseStats {
        mean: Some(mean),
        p95: Some(values[rank.clamp(1, values.len()) - 1]),
    }
}

/// What the summary accumulates, row by row, in input order.
#[derive(Default)]
pub(crate) struct Tally {
    pub(crate) rows: u64,
    pub(crate) failures: Vec<FailureRecord>,
    pub(crate) warnings: Vec<WarningRecord>,
    #[cfg(feature = "overlays")]
    pub(crate) sheet: crate::overlay::ContactSheet,
    pub(crate) rmse: Vec<f64>,
    pub(crate) heights: HeightCounts,
    pub(crate) not_converged: u64,
    pub(crate) fixed_iterations: u64,
    pub(crate) weights: RobustWeights,
    pub(crate) swaps: Vec<SwapRecord>,
}

impl Tally {
    /// Writes one row's outputs and counts it.
    pub(crate) fn add(
        &mut self,
        w: &mut Writers,
        row: &InputRow,
        out: RowOutput,
    ) -> Result<(), DatasetError> {
        match row.height_source {
            HeightSource::Jpeg => self.heights.jpeg += 1,
            HeightSource::Column => self.heights.column += 1,
            HeightSource::Option => self.heights.option += 1,
            HeightSource::None => self.heights.none += 1,
        }
        w.write_params(&out.params)?;
        w.write_landmarks(&out.landmarks)?;
        w.write_projected(out.projected.as_deref())?;
        w.write_cafm(out.cafm.as_ref())?;
        w.write_vertex_sigma(out.vertex_sigma.as_deref())?;
        #[cfg(feature = "overlays")]
        if let Some(mut overlay) = out.overlay {
            if let Some(p) = overlay.problem.take() {
                self.warnings.push(WarningRecord {
                    row: self.rows,
                    file: p.file,
                    image: row.image.clone(),
                    reason: p.reason,
                });
            }
            self.sheet.push(self.rows, overlay);
        }
        #[cfg(feature = "texture")]
        for p in out.texture_problems {
            self.warnings.push(WarningRecord {
                row: self.rows,
                file: p.file,
                image: row.image.clone(),
                reason: p.reason,
            });
        }
        match out.failure {
            Some(reason) => self.failures.push(FailureRecord {
                row: self.rows,
                file: row.file.to_path_buf(),
                line: row.line,
                image: row.image.clone(),
                reason,
            }),
            None => {
                self.weights.add(out.weights);
                if let Some(mut swap) = out.swap {
                    swap.row = self.rows;
                    w.write_swap(&swap.csv_line())?;
                    self.swaps.push(swap);
                }
                self.rmse.push(out.rmse);
                match out.convergence {
                    Some(Convergence::NotConverged) => self.not_converged += 1,
                    Some(Convergence::FixedIterations) => self.fixed_iterations += 1,
                    _ => {}
                }
            }
        }
        self.rows += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p95_is_the_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = rmse_stats(&mut v);
        assert_eq!(s.p95, Some(95.0));
        assert_eq!(s.mean, Some(50.5));
        assert_eq!(rmse_stats(&mut [7.0]).p95, Some(7.0));
        assert_eq!(rmse_stats(&mut []).mean, None);
    }
}
