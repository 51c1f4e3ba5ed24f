//! Label-swap hypotheses ([`Fitter::check_swaps`]): is a row's fit far better with a
//! mirror pair of its labels exchanged (the eyes, the ears, the whole face mirrored)?
//!
//! An annotator who exchanges the two eye labels of a cat lying on its side produces a
//! row whose best fit is a wrong pose with a large objective; the same points with the
//! eye labels swapped back fit well. The check refits the row under each hypothesis of the
//! scheme's [`Symmetry`] and reports the objectives. It never replaces the row's fit: a
//! flagged row is for a person to look at.

use cafm_model::Symmetry;

use crate::error::FitError;
use crate::fitter::{FitWorkspace, Fitter};
use crate::landmarks::Landmarks;
use crate::options::FitOptions;
use crate::result::FitResult;

/// A hypothesis is flagged when its fit's objective is below this fraction of the row's
/// own ([`SwapCheck::flagged`]). Measured on synthetic rows (`crates/fit/tests/swap.rs`,
/// `benches/README.md`): planted swaps end far below it, clean rows rarely below 0.9.
pub const SWAP_RATIO: f64 = 0.5;

/// One label-swap hypothesis refitted.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SwapFit {
    /// The hypothesis: a part of the scheme's [`Symmetry`] (`eyes`, `ears`) or
    /// [`cafm_model::MIRROR`].
    pub name: String,
    /// The objective minimised (`loss_objective`) with the labels swapped.
    pub objective: f64,
    /// Its landmark RMSE (pixels).
    pub rmse: f64,
}

/// The row's own objective and every hypothesis's ([`Fitter::check_swaps`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SwapCheck {
    /// The row's fit's `loss_objective`, as given.
    pub objective: f64,
    /// The hypotheses in [`Symmetry::hypotheses`]' order (those whose fit failed left out).
    pub hypotheses: Vec<SwapFit>,
}

impl SwapCheck {
    /// The hypothesis of lowest objective, when it is below `ratio` times the row's own
    /// (the swap to look at), else None.
    pub fn flagged_at(&self, ratio: f64) -> Option<&SwapFit> {
        self.hypotheses
            .iter()
            .min_by(|a, b| a.objective.total_cmp(&b.objective))
            .filter(|h| h.objective < ratio * self.objective)
    }

    /// [`SwapCheck::flagged_at`] at [`SWAP_RATIO`].
    pub fn flagged(&self) -> Option<&SwapFit> {
        self.flagged_at(SWAP_RATIO)
    }
}

impl Fitter {
    /// Refits `landmarks` under each label-swap hypothesis of `symmetry` with `options`
    /// (the options `fit` was made with) and compares with `fit`'s objective. The swapped
    /// row exchanges the points and the row weights of each pair; the scheme's noise
    /// weights stay with the landmark. A hypothesis whose fit fails (too few points after
    /// the swap cannot happen; a degenerate camera can) is left out.
    ///
    /// Errors: the row's own problems ([`Fitter::fit_with`]'s), or
    /// [`crate::OptionProblem::ForeignFit`] when `fit` is not of this scheme's size.
    pub fn check_swaps(
        &self,
        landmarks: &Landmarks,
        fit: &FitResult,
        symmetry: &Symmetry,
        options: &FitOptions,
    ) -> Result<SwapCheck, FitError> {
        let n = self.landmark_count();
        if fit.residuals.len() != n || landmarks.points.len() != n {
            return Err(FitError::Options {
                problem: crate::OptionProblem::ForeignFit,
            });
        }
        let mut ws = FitWorkspace::new();
        let mut out = FitResult::empty();
        let mut hypotheses = Vec::new();
        for (name, pi) in symmetry.hypotheses(n) {
            let swapped = Landmarks {
                points: pi.iter().map(|&j| landmarks.points[j]).collect(),
                weights: pi.iter().map(|&j| landmarks.weights[j]).collect(),
            };
            match self.fit_into(&swapped, options, &mut ws, &mut out) {
                Ok(()) => hypotheses.push(SwapFit {
                    name,
                    objective: out.loss_objective,
                    rmse: out.rmse,
                }),
                Err(FitError::NotFinite | FitError::Camera(_)) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(SwapCheck {
            objective: fit.loss_objective,
            hypotheses,
        })
    }
}
