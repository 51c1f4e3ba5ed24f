//! The label-swap check of a dataset ([`check_swaps`]): every row fitted as annotated and
//! under each mirror hypothesis of the scheme's [`Symmetry`] (eyes swapped, ears swapped,
//! the whole face mirrored, [`cafm_fit::Fitter::check_swaps`]); rows far better swapped
//! are reported with the swap named, never refitted in place.

use cafm_camera::ImageFrame;
use cafm_fit::{FitResult, FitWorkspace, Fitter, Landmarks, SWAP_RATIO};
use cafm_model::{LandmarkScheme, MorphableModel, Symmetry};
use rayon::prelude::*;

use crate::error::EvalError;
use crate::lolo::{EvalOptions, Sample, with_threads};

/// A row whose fit is far better with a label swap.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct SwapFlag {
    /// Image name.
    pub image: String,
    /// 1-based line of the row in its file.
    pub line: u64,
    /// The swap: a part of the scheme's [`Symmetry`] (`eyes`, `ears`) or `mirror`.
    pub swap: String,
    /// The objective minimised (eq. 8 for the squared loss) as annotated.
    pub objective: f64,
    /// The same with the labels swapped.
    pub swapped_objective: f64,
    /// Landmark RMSE (pixels) as annotated.
    pub rmse: f64,
    /// Landmark RMSE (pixels) with the labels swapped.
    pub swapped_rmse: f64,
}

/// Fits every well-formed row of `samples` (all its annotated landmarks) and each label
/// swap of `symmetry`; returns the rows whose best swap's objective is below
/// [`SWAP_RATIO`] times the row's own, in input order. Rows that cannot be fitted are
/// skipped (the leave-one-out pass reports them). Errors: a model or scheme the fitter
/// rejects, or bad thread options.
pub fn check_swaps(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    symmetry: &Symmetry,
    samples: &[Sample],
    options: &EvalOptions,
) -> Result<Vec<SwapFlag>, EvalError> {
    let mut fitter = Fitter::new(model, scheme, options.fit)?;
    if let Some(n) = &options.noise {
        n.validate(scheme)?;
        fitter = fitter.with_landmark_noise(n)?;
    }
    let n = scheme.len();
    let one = |s: &Sample, ws: &mut FitWorkspace, out: &mut FitResult| -> Option<SwapFlag> {
        let points = s.points.as_ref().ok().filter(|p| p.len() == n)?;
        let frame = ImageFrame { height: s.height };
        let lm = Landmarks::new(
            points
                .iter()
                .map(|p| p.map(|p| frame.from_pixel(p)))
                .collect(),
        );
        fitter.fit_into(&lm, &options.fit, ws, out).ok()?;
        let check = fitter.check_swaps(&lm, out, symmetry, &options.fit).ok()?;
        let best = check.flagged_at(SWAP_RATIO)?;
        Some(SwapFlag {
            image: s.image.clone(),
            line: s.line,
            swap: best.name.clone(),
            objective: check.objective,
            swapped_objective: best.objective,
            rmse: out.rmse,
            swapped_rmse: best.rmse,
        })
    };
    with_threads(options.threads, || {
        samples
            .par_iter()
            .map_init(
                || (FitWorkspace::new(), FitResult::empty()),
                |(ws, out), s| one(s, ws, out),
            )
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .collect()
    })
}

/// The flags as CSV text: `image,line,swap,objective,swapped_objective,rmse,swapped_rmse`
/// (RFC 4180 quoting for names with commas, quotes or line breaks; shortest round-trip
/// floats).
pub fn swaps_csv(flags: &[SwapFlag]) -> String {
    let mut out = String::from("image,line,swap,objective,swapped_objective,rmse,swapped_rmse\n");
    for f in flags {
        let image = if f.image.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", f.image.replace('"', "\"\""))
        } else {
            f.image.clone()
        };
        out += &format!(
            "{image},{},{},{:?},{:?},{:?},{:?}\n",
            f.line, f.swap, f.objective, f.swapped_objective, f.rmse, f.swapped_rmse
        );
    }
    out
}
