//! [`Fitter::fit_many`] with a redescending loss (Cauchy, Geman–McClure): the fresh
//! leave-one-out fits of every row ([`crate::robust`]'s starts) run through the lanes. The fits that leave out the same
//! landmark of rows with the same mask share a mask, so they batch like plain rows; each
//! row's plain fit, IRLS, ranking and polish then run one by one as in
//! [`Fitter::fit_into`], given those fits, with the same bits.

use super::Fitter;
use super::batch::BatchWorkspace;
use crate::error::FitError;
use crate::landmarks::Landmarks;
use crate::loss::Loss;
use crate::model_data::Pose;
use crate::options::FitOptions;
use crate::result::{Convergence, FitResult};
use crate::robust::Candidate;
use crate::solver::Outcome;

impl Fitter {
    /// Fits every row of `rows` with `options` (a redescending loss, `Exact`, options valid)
    /// into `out`; `solver_rows` are the rows with the noise weights applied.
    pub(super) fn fit_many_redescending(
        &self,
        rows: &[Landmarks],
        solver_rows: &[Landmarks],
        options: &FitOptions,
        ws: &mut BatchWorkspace,
        out: &mut [Result<FitResult, FitError>],
    ) {
        let n_all = self.data.n;
        let plain = FitOptions {
            loss: Loss::Squared,
            ..*options
        };
        // The leave-one-out rows (as the user would give them: the noise weights are
        // applied again by the plain batch), and which (row, landmark) each is.
        let mut jobs: Vec<(usize, usize)> = Vec::new();
        let mut left_out: Vec<Landmarks> = Vec::new();
        let mut given: Vec<Option<Vec<Candidate>>> = vec![None; rows.len()];
        for (r, lm) in rows.iter().enumerate() {
            if self.data.g0.is_none() || self.validate_landmarks(lm).is_err() {
                continue;
            }
            let sw = &solver_rows[r].weights;
            let present: Vec<usize> = (0..n_all)
                .filter(|&i| lm.points[i].is_some() && sw[i] > 0.0)
                .collect();
            // Rows whose leave-one-out fits are not all on the dual path the lanes run
            // compute them one by one.
            if present.is_empty() || 2 * (present.len() - 1) > self.data.k {
                continue;
            }
            given[r] = Some(vec![None; n_all]);
            // Too few points for Algorithm 1: `robust::fresh_fit` skips every candidate.
            if present.len() - 1 < cafm_affine::MIN_POINTS {
                continue;
            }
            for &i in &present {
                let mut l = lm.clone();
                l.weights[i] = 0.0;
                jobs.push((r, i));
                left_out.push(l);
            }
        }
        let mut fits = Vec::new();
        self.fit_many_into(&left_out, &plain, ws, &mut fits);
        for (&(r, i), fit) in jobs.iter().zip(fits) {
            let (Some(g), Ok(fit)) = (given[r].as_mut(), fit) else {
                continue;
            };
            let o = Outcome {
                pose: Pose::from_camera(&fit.camera),
                objective: fit.objective,
                iterations: fit.iterations,
                converged: fit.convergence == Convergence::Converged,
            };
            g[i] = Some((o, fit.alpha));
        }
        for (r, lm) in rows.iter().enumerate() {
            let mut res = match std::mem::replace(&mut out[r], Err(FitError::NotFinite)) {
                Ok(res) => res,
                Err(_) => FitResult::empty(),
            };
            out[r] = self
                .fit_mode(
                    lm,
                    options,
                    &mut ws.scalar,
                    &mut res,
                    None,
                    given[r].as_deref(),
                    None,
                )
                .map(|()| res);
        }
    }
}
