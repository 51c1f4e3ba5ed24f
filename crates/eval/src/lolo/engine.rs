//! The leave-one-out pass: every annotated landmark of a row left out in turn, the
//! others fitted (eq. 8), the left-out one predicted and its error normalised.

use cafm_camera::{ImageFrame, WeakPerspective};
use cafm_fit::{FitOptions, FitWorkspace, Fitter, Landmarks};
use cafm_model::{LandmarkBasis, LandmarkScheme, MorphableModel};
use rayon::prelude::*;

use super::normaliser::Resolved;
use super::options::EvalOptions;
use super::report::{EvalReport, NotEvaluated, RowEval, Stats};
use super::sample::Sample;
use crate::error::EvalError;

/// The camera and shape of one leave-one-out fit (kept for calibration).
#[derive(Debug, Clone)]
pub(crate) struct LeftOut {
    pub camera: WeakPerspective,
    pub alpha: Vec<f64>,
}

/// Everything a leave-one-out pass needs, prepared once per scheme.
pub(crate) struct Engine<'a> {
    pub scheme: &'a LandmarkScheme,
    fitter: Fitter,
    basis: LandmarkBasis,
    pub norm: Resolved,
    weights: Vec<f64>,
    options: FitOptions,
}

impl<'a> Engine<'a> {
    pub fn new(
        model: &MorphableModel,
        scheme: &'a LandmarkScheme,
        options: &EvalOptions,
    ) -> Result<Self, EvalError> {
        let norm = options.normaliser.resolve(scheme)?;
        let mut fitter = Fitter::new(model, scheme, options.fit)?;
        if let Some(n) = &options.noise {
            n.validate(scheme)?;
            fitter = fitter.with_landmark_noise(n)?;
        }
        let basis = model.landmark_basis(scheme)?;
        let weights = vec![1.0; scheme.len()];
        Ok(Self {
            scheme,
            fitter,
            basis,
            norm,
            weights,
            options: options.fit,
        })
    }

    /// Position of landmark j on `S(α)` (eq. 2 restricted to the landmark).
    fn landmark(&self, j: usize, alpha: &[f64]) -> [f64; 3] {
        let k = self.basis.components;
        let mut x = self.basis.mean[j];
        for (c, xc) in x.iter_mut().enumerate() {
            let row = &self.basis.basis[(3 * j + c) * k..(3 * j + c + 1) * k];
            *xc += row.iter().zip(alpha).map(|(b, a)| b * a).sum::<f64>();
        }
        x
    }

    /// The leave-one-out pass over one row; with `keep`, also each fit's camera and α.
    pub fn row(
        &self,
        s: &Sample,
        ws: &mut FitWorkspace,
        keep: bool,
    ) -> (RowEval, Vec<Option<LeftOut>>) {
        let n = self.scheme.len();
        let mut row = RowEval {
            image: s.image.clone(),
            file: s.file.clone(),
            line: s.line,
            normaliser_px: None,
            reason: None,
            errors: vec![None; n],
            predicted: vec![None; n],
            not_evaluated: Vec::new(),
        };
        let mut kept = vec![None; n];
        let points = match &s.points {
            Ok(p) if p.len() == n => p,
            Ok(p) => {
                row.reason = Some(format!("{} landmarks given, the scheme has {n}", p.len()));
                return (row, kept);
            }
            Err(reason) => {
                row.reason = Some(reason.clone());
                return (row, kept);
            }
        };
        let norm = match self.norm.of(points, self.scheme) {
            Ok(d) => d,
            Err(reason) => {
                row.reason = Some(reason);
                return (row, kept);
            }
        };
        row.normaliser_px = Some(norm);
        let frame = ImageFrame { height: s.height };
        let up: Vec<Option<[f64; 2]>> = points
            .iter()
            .map(|p| p.map(|p| frame.from_pixel(p)))
            .collect();
        let lm = Landmarks {
            points: up.clone(),
            weights: self.weights.clone(),
        };
        // Guarded against the higher basins of eq. 8 that fits of fewer points can fall in
        // (`Fitter::leave_one_out`).
        let fits = self.fitter.leave_one_out(&lm, &self.options, ws);
        for (j, fit) in fits.into_iter().enumerate() {
            let (Some(u), Some(fit)) = (up[j], fit) else {
                continue;
            };
            match fit {
                Ok(fit) => {
                    let q = fit.camera.project(self.landmark(j, &fit.alpha));
                    row.errors[j] = Some((q[0] - u[0]).hypot(q[1] - u[1]) / norm);
                    row.predicted[j] = Some(frame.to_pixel(q));
                    if keep {
                        kept[j] = Some(LeftOut {
                            camera: fit.camera,
                            alpha: fit.alpha,
                        });
                    }
                }
                Err(e) => row.not_evaluated.push(NotEvaluated {
                    landmark: self.scheme.landmarks[j].name.clone(),
                    reason: format!("fit without it failed: {e}"),
                }),
            }
        }
        if row.errors.iter().all(Option::is_none) && row.reason.is_none() {
            row.reason = Some(match row.not_evaluated.first() {
                Some(f) => format!("no landmark could be predicted ({})", f.reason),
                None => "no landmark annotated".to_string(),
            });
        }
        (row, kept)
    }

    /// The pass over many rows, in parallel, results in input order.
    pub fn rows(&self, samples: &[Sample], keep: bool) -> Vec<(RowEval, Vec<Option<LeftOut>>)> {
        samples
            .par_iter()
            .map_init(FitWorkspace::new, |ws, s| self.row(s, ws, keep))
            .collect()
    }

    pub fn report(&self, per_row: Vec<RowEval>) -> EvalReport {
        let n = self.scheme.len();
        let mut all = Vec::new();
        let mut by = vec![Vec::new(); n];
        let mut not_evaluated = 0;
        let mut evaluated_rows = 0;
        for r in &per_row {
            not_evaluated += r.not_evaluated.len();
            if r.errors.iter().any(Option::is_some) {
                evaluated_rows += 1;
            }
            for (j, e) in r.errors.iter().enumerate() {
                if let Some(e) = e {
                    all.push(*e);
                    by[j].push(*e);
                }
            }
        }
        let overall = Stats::of(&all);
        EvalReport {
            scheme: self.scheme.name.clone(),
            rows: per_row.len(),
            evaluated_rows,
            landmarks: self
                .scheme
                .landmarks
                .iter()
                .map(|l| l.name.clone())
                .collect(),
            normaliser: self.norm.describe(self.scheme),
            method: self.options.method.to_string(),
            lambda: self.fitter.lambda(&self.options),
            evaluated: all.len(),
            not_evaluated,
            mean: overall.mean,
            median: overall.median,
            p90: overall.p90,
            per_landmark: self
                .scheme
                .landmarks
                .iter()
                .zip(&by)
                .map(|(l, v)| (l.name.clone(), Stats::of(v)))
                .collect(),
            per_row,
        }
    }
}
