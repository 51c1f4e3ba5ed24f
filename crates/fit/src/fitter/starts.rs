//! Warm starts: `Exact`'s Newton steps from given cameras, keeping the lowest minimum
//! ([`Fitter::improve_into`], [`Fitter::fit_with_starts_into`]), and the turned cameras a
//! leave-one-out pass starts from ([`turned_starts`]).

use cafm_camera::{Rotation, WeakPerspective};

use super::{FitWorkspace, Fitter};
use crate::error::FitError;
use crate::landmarks::Landmarks;
use crate::options::{FitOptions, Method};
use crate::result::FitResult;

/// How much lower (relative) a warm start's objective must be for
/// [`Fitter::fit_with_starts_into`] to keep it over the fresh fit's: well above the
/// solver's stopping tolerance, well below any second basin's gap.
pub const START_GAIN: f64 = 1e-9;

/// The turn of [`turned_starts`] about each image axis, in degrees.
pub const START_TURN_DEGREES: f64 = 30.0;

/// `camera`, then `camera` with the head turned by ±[`START_TURN_DEGREES`] about the
/// image's horizontal axis, its vertical axis, or both (`R ← exp([ω]×)·R`, ω in the camera
/// frame; scale, translation and the in-image roll kept): nine starts toward the other
/// basins of eq. 8 that a fit of a subset of a row's points can fall into.
pub fn turned_starts(camera: &WeakPerspective) -> [WeakPerspective; 9] {
    let d = START_TURN_DEGREES.to_radians();
    let mut out = [*camera; 9];
    let mut k = 1;
    for x in [-d, 0.0, d] {
        for y in [-d, 0.0, d] {
            if x == 0.0 && y == 0.0 {
                continue;
            }
            out[k].rotation = Rotation::exp([x, y, 0.0]).mul(&camera.rotation);
            k += 1;
        }
    }
    out
}

impl Fitter {
    /// [`Fitter::fit_into`], then [`Fitter::improve_into`] from `starts`: the lowest
    /// minimum of a fresh fit and warm starts (the fit of more of the row's points, the
    /// previous frame of a video). An error of the fresh fit is returned as it is.
    ///
    /// Eq. 8 is not convex in the pose: a fit of fewer points can stop at a stationary
    /// point of a higher basin (on the CAT annotations, 12 of the 2016 eight-point fits of
    /// the leave-one-landmark-out pass, up to 42 % above the lowest minimum) while the fit
    /// of all the row's points sits in the lowest one's basin.
    pub fn fit_with_starts_into(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        starts: &[WeakPerspective],
        workspace: &mut FitWorkspace,
        out: &mut FitResult,
    ) -> Result<(), FitError> {
        self.fit_mode(landmarks, options, workspace, out, None, None, None)?;
        self.improve_into(landmarks, options, starts, workspace, out);
        Ok(())
    }

    /// Runs `Exact`'s Newton steps (then the loss's reweighting, as [`Fitter::fit_into`]
    /// does) from each camera in `starts`, on `landmarks`, and replaces `out`, a fit of
    /// those landmarks with `options`, by the result with the lowest objective (the
    /// loss's; eq. 8 for the squared loss) when it is lower than `out`'s by more than
    /// [`START_GAIN`] relative, so where both reach one minimum `out`'s bits are kept.
    /// A start whose fit fails is skipped. `Method::Paper` ignores the starts (Algorithm 1
    /// as published). Returns whether `out` was replaced.
    pub fn improve_into(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        starts: &[WeakPerspective],
        workspace: &mut FitWorkspace,
        out: &mut FitResult,
    ) -> bool {
        if options.method != Method::Exact || starts.is_empty() {
            return false;
        }
        let mut spare = workspace
            .spare
            .take()
            .unwrap_or_else(|| Box::new(FitResult::empty()));
        let mut replaced = false;
        for start in starts {
            let warm = self.fit_mode(
                landmarks,
                options,
                workspace,
                &mut spare,
                None,
                None,
                Some(start),
            );
            if warm.is_ok() && spare.loss_objective < out.loss_objective * (1.0 - START_GAIN) {
                std::mem::swap(out, &mut *spare);
                replaced = true;
            }
        }
        workspace.spare = Some(spare);
        replaced
    }

    /// The fits of `landmarks` with each present landmark left out in turn (entry j: the
    /// fit without landmark j, None where j is absent or weighted 0), as a
    /// leave-one-landmark-out evaluation runs them. With [`Method::Exact`] each fit is
    /// guarded against a higher basin of eq. 8: it is also started ([`Fitter::improve_into`])
    /// from the fit of all the points turned ([`turned_starts`]) and from the other
    /// leave-one-out fits' cameras, and keeps the lowest minimum (on the CAT annotations,
    /// the lowest an independent 47-start minimiser finds: `plain_basins` in
    /// `cafm-benches`).
    pub fn leave_one_out(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        workspace: &mut FitWorkspace,
    ) -> Vec<Option<Result<FitResult, FitError>>> {
        let n = landmarks.points.len();
        let mut lm = landmarks.clone();
        let mut fits: Vec<Option<Result<FitResult, FitError>>> = (0..n)
            .map(|j| {
                let w = landmarks.weights.get(j).copied().unwrap_or(0.0);
                let u = landmarks.points[j].filter(|_| w > 0.0)?;
                lm.points[j] = None;
                let mut fit = FitResult::empty();
                let done = self.fit_mode(&lm, options, workspace, &mut fit, None, None, None);
                lm.points[j] = Some(u);
                Some(done.map(|()| fit))
            })
            .collect();
        if options.method != Method::Exact {
            return fits;
        }
        let mut whole = FitResult::empty();
        let mut turned: Vec<WeakPerspective> = Vec::new();
        if self
            .fit_mode(landmarks, options, workspace, &mut whole, None, None, None)
            .is_ok()
        {
            turned.extend(turned_starts(&whole.camera));
        }
        let cameras: Vec<Option<WeakPerspective>> = fits
            .iter()
            .map(|f| f.as_ref().and_then(|r| r.as_ref().ok()).map(|r| r.camera))
            .collect();
        let mut starts = Vec::with_capacity(turned.len() + n);
        for (j, fit) in fits.iter_mut().enumerate() {
            let Some(Ok(fit)) = fit else { continue };
            starts.clear();
            starts.extend_from_slice(&turned);
            starts.extend(
                cameras
                    .iter()
                    .enumerate()
                    .filter_map(|(i, c)| c.filter(|_| i != j)),
            );
            let u = lm.points[j].take();
            self.improve_into(&lm, options, &starts, workspace, fit);
            lm.points[j] = u;
        }
        fits
    }
}
