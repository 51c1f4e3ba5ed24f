//! [`crate::RunOptions::auto_loss_scale`]: a first pass of plain fits over the input, the
//! landmark noise their residuals give ([`Fitter::estimate_noise`]: the MAD of the
//! studentised residuals, so that the degrees of freedom the pose and shape absorb are
//! accounted for) and the robust loss scale it implies (3σ̂; 5σ̂ for Geman–McClure).

use std::path::Path;

use cafm_fit::{BatchWorkspace, FitError, FitOptions, FitResult, Fitter, Landmarks, Loss};
use rayon::prelude::*;

use crate::error::DatasetError;
use crate::input::LandmarkReader;

/// Rows the first pass of `auto_loss_scale` fits at most (the input's first rows): the
/// estimate is a median over two residual components per landmark, so 100,000 rows pin it
/// far below any scale that matters, and the pass holds every row's fit at once.
pub const NOISE_MAX_ROWS: usize = 100_000;

/// Rows per lane-batched fit call of the first pass.
const LANE_ROWS: usize = 64;

/// A robust weight below this counts as a point the robust fit let go
/// ([`RobustWeights::below`]).
pub const LOW_WEIGHT: f64 = 0.1;

/// The noise estimate of an `auto_loss_scale` run, as `summary.json` records it
/// (`noise_estimate`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct NoiseRecord {
    /// σ̂: the estimated landmark noise per image coordinate, pixels.
    pub sigma: f64,
    /// Residual components that entered (two per present landmark of the fitted rows).
    pub residuals: usize,
    /// Their residual degrees of freedom (what the pose and the shape did not absorb).
    pub dof: f64,
    /// Rows whose plain fits entered.
    pub rows: usize,
    /// The loss scale chosen: the loss's default scale per px of noise times σ̂
    /// ([`cafm_fit::NoiseEstimate::loss_scale`]: 3σ̂, 5σ̂ for Geman–McClure).
    pub loss_scale: f64,
}

/// How many present landmarks of a robust run's fitted rows ended with an IRLS weight below
/// [`LOW_WEIGHT`] (`summary.json`'s `robust_weights`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct RobustWeights {
    /// Present landmarks of the fitted rows.
    pub points: u64,
    /// Those weighted below [`LOW_WEIGHT`].
    pub below: u64,
}

impl RobustWeights {
    /// The share of points weighted below [`LOW_WEIGHT`] (0 when there are none).
    pub fn share_below(&self) -> f64 {
        if self.points == 0 {
            0.0
        } else {
            self.below as f64 / self.points as f64
        }
    }

    /// Counts one fit's weights (`None`: a missing landmark).
    pub(crate) fn count(weights: &[Option<f64>]) -> Self {
        let present = weights.iter().flatten();
        Self {
            points: present.clone().count() as u64,
            below: present.filter(|&&w| w < LOW_WEIGHT).count() as u64,
        }
    }

    pub(crate) fn add(&mut self, other: Self) {
        self.points += other.points;
        self.below += other.below;
    }
}

/// The first pass: fits up to [`NOISE_MAX_ROWS`] rows of `reader` with the squared loss
/// (otherwise `options`) on `pool`, estimates the noise from their residuals and returns
/// the record with the robust scale. Rows that do not parse or fit are left out.
///
/// Errors: the reader's, and [`DatasetError::TooFewResiduals`] when the fits leave fewer
/// than [`cafm_fit::MIN_NOISE_DOF`] residual degrees of freedom.
pub(crate) fn first_pass(
    pool: &rayon::ThreadPool,
    fitter: &Fitter,
    options: &FitOptions,
    reader: LandmarkReader,
    path: &Path,
) -> Result<NoiseRecord, DatasetError> {
    let mut observed = Vec::new();
    for row in reader.take(NOISE_MAX_ROWS) {
        if let Some(lm) = row?.observed() {
            observed.push(lm);
        }
    }
    let plain = FitOptions {
        loss: Loss::Squared,
        ..*options
    };
    let fits: Vec<Result<FitResult, FitError>> = pool.install(|| {
        observed
            .par_chunks(LANE_ROWS)
            .map_init(BatchWorkspace::new, |ws, part| {
                let mut fits = Vec::with_capacity(part.len());
                fitter.fit_many_into(part, &plain, ws, &mut fits);
                fits
            })
            .flatten_iter()
            .collect()
    });
    let rows: Vec<(&Landmarks, &FitResult)> = observed
        .iter()
        .zip(&fits)
        .filter_map(|(lm, fit)| Some((lm, fit.as_ref().ok()?)))
        .filter(|(_, fit)| fit.objective.is_finite() && fit.camera.scale > 0.0)
        .collect();
    match fitter.estimate_noise(&rows) {
        Ok(e) => Ok(NoiseRecord {
            sigma: e.sigma,
            residuals: e.residuals,
            dof: e.dof,
            rows: e.rows,
            loss_scale: e.loss_scale(options.loss.kind()),
        }),
        Err(FitError::TooFewResiduals { dof, needed }) => Err(DatasetError::TooFewResiduals {
            path: path.to_path_buf(),
            rows: rows.len(),
            dof,
            needed,
        }),
        Err(e) => Err(e.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_count_present_points_below_a_tenth() {
        let w = RobustWeights::count(&[Some(1.0), None, Some(0.05), Some(0.1), Some(0.0)]);
        assert_eq!(
            w,
            RobustWeights {
                points: 4,
                below: 2
            }
        );
        assert_eq!(w.share_below(), 0.5);
        assert_eq!(RobustWeights::default().share_below(), 0.0);
    }
}
