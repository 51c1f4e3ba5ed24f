//! A robust estimate of the landmark noise from a dataset's plain fits, and the robust
//! loss scale it implies ([`Fitter::estimate_noise`]).
//!
//! One fit's residuals underestimate the noise: the pose and the shape absorb part of it.
//! For eq. 8 linearised at the fit (Jacobian J of the √w-scaled residuals over
//! `(ω, log f, t, α)`, `Λ = λ·diag(1/σ²)` on the α block), the fitted residuals are
//! `(I − H)·ε` with the hat matrix `H = J(JᵀJ + Λ)⁻¹Jᵀ`, so residual component k has
//! variance `σ_n²(1 − Hₖₖ)`. Each component is studentised, `zₖ = rₖ/√(1 − Hₖₖ)`, and the
//! noise is the median absolute studentised residual over every row (MAD, the residuals
//! having mean 0) times 1.4826, the Gaussian consistency factor. The median ignores the
//! few components an outlier or a wrong annotation makes large.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::dense::{self, Image, Spd};
use crate::error::{FitError, OptionProblem};
use crate::fitter::Fitter;
use crate::landmarks::Landmarks;
use crate::loss::LossKind;
use crate::model_data::{NP, Pose};
use crate::result::FitResult;

/// Residual degrees of freedom `Σₖ (1 − Hₖₖ)` a noise estimate needs (over all rows).
pub const MIN_NOISE_DOF: f64 = 20.0;

/// Components with `1 − Hₖₖ` below this carry almost no information on the noise (the
/// fit absorbs them) and are left out, so that their studentisation does not amplify
/// rounding.
const MIN_FREEDOM: f64 = 0.02;

/// Φ⁻¹(3/4)⁻¹: the MAD of a standard normal variable times this is 1.
const MAD_TO_SD: f64 = 1.482_602_218_505_602;

/// A dataset's landmark noise, estimated from its plain fits ([`Fitter::estimate_noise`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct NoiseEstimate {
    /// The estimated noise σ_n per image coordinate (pixels, for weight-1 landmarks).
    pub sigma: f64,
    /// Residual components used (2 per present landmark, over the rows).
    pub residuals: usize,
    /// Residual degrees of freedom `Σₖ (1 − Hₖₖ)` of those components (what the pose and
    /// the shape did not absorb).
    pub dof: f64,
    /// Rows whose fits entered.
    pub rows: usize,
}

impl NoiseEstimate {
    /// The scale of a `kind` loss for this noise: its default scale per px of noise
    /// ([`LossKind::default_scale`]: 3σ_n for Huber and Cauchy, 5σ_n for Geman–McClure;
    /// the defaults suit 1 px noise, measured in `benches/README.md`; 0 for `Squared`).
    pub fn loss_scale(&self, kind: LossKind) -> f64 {
        kind.default_scale() * self.sigma
    }
}

impl Fitter {
    /// The landmark noise of a dataset from its plain (squared-loss) fits: the MAD of the
    /// studentised residual components (see the module text), over every row. `rows`
    /// pairs each landmark set with its fit by this fitter; robust fits are accepted but
    /// the estimate assumes the residuals of eq. 8's minimiser.
    ///
    /// Errors: [`FitError::TooFewResiduals`] when the rows leave fewer than
    /// [`MIN_NOISE_DOF`] residual degrees of freedom (a dataset too small to estimate
    /// from); [`OptionProblem::ForeignFit`] for a row whose set or fit does not have this
    /// fitter's landmark and component counts.
    pub fn estimate_noise(
        &self,
        rows: &[(&Landmarks, &FitResult)],
    ) -> Result<NoiseEstimate, FitError> {
        let md = self.model_data();
        let d = NP + md.k;
        let mut z: Vec<f64> = Vec::new();
        let mut dof = 0.0;
        let (mut r, mut j) = (Vec::new(), Vec::new());
        let mut m = vec![0.0; d * d];
        let mut g = vec![0.0; d];
        let mut col = vec![0.0; d];
        for (lm, fit) in rows {
            let foreign = lm.points.len() != md.n
                || lm.weights.len() != md.n
                || fit.alpha.len() != md.k
                || fit.residuals.len() != md.n;
            if foreign {
                return Err(FitError::Options {
                    problem: OptionProblem::ForeignFit,
                });
            }
            let weights = self.effective_weights(lm);
            let im = Image::gather(&lm.points, &weights, None);
            let pose = Pose::from_camera(&fit.camera);
            dense::jacobian(md, &im, &pose, &fit.alpha, &mut r, &mut j);
            m.fill(0.0);
            g.fill(0.0);
            dense::accumulate(&j, &r, d, &mut m, &mut g);
            let lambda = fit.lambda;
            for (q, s2) in md.sigma2.iter().enumerate() {
                m[(NP + q) * d + NP + q] += lambda / s2;
            }
            let Some(f) = Spd::factor(&m, d) else {
                continue;
            };
            for (row, &rv) in j.chunks_exact(d).zip(&r) {
                col.copy_from_slice(row);
                f.solve(&mut col);
                let h = crate::linalg::dot(row, &col);
                let free = 1.0 - h;
                if free < MIN_FREEDOM {
                    continue;
                }
                dof += free;
                z.push((rv / free.sqrt()).abs());
            }
        }
        if dof < MIN_NOISE_DOF || z.is_empty() {
            return Err(FitError::TooFewResiduals {
                dof,
                needed: MIN_NOISE_DOF,
            });
        }
        let mid = z.len() / 2;
        let (_, &mut median, _) = z.select_nth_unstable_by(mid, f64::total_cmp);
        let median = if z.len().is_multiple_of(2) {
            let below = z[..mid].iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
            0.5 * (median + below)
        } else {
            median
        };
        Ok(NoiseEstimate {
            sigma: MAD_TO_SD * median,
            residuals: z.len(),
            dof,
            rows: rows.len(),
        })
    }
}
