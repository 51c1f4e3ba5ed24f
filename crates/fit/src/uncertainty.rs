//! The Laplace posterior at a fit ([`crate::Posterior`]): the dense Gauss–Newton Hessian
//! over `(ω, log f, t, α)`, formed only when asked for, so plain fits pay nothing.

use crate::dense::{self, Image, NP, Spd};
use crate::model_data::Pose;
use crate::posterior::{Covariance, LandmarkNoise, NoiseSource, Posterior};
use crate::{FitError, FitOptions, FitResult, Fitter, Landmarks};

impl Fitter {
    /// Fits as [`Fitter::fit_with`] and returns the Laplace posterior at the result
    /// ([`Fitter::posterior`]). Meaningful for `Method::Exact`, whose result is a
    /// stationary point of eq. 8.
    pub fn fit_with_uncertainty(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        noise: LandmarkNoise,
    ) -> Result<(FitResult, Posterior), FitError> {
        let fit = self.fit_with(landmarks, options)?;
        let post = self.posterior(landmarks, &fit, noise)?;
        Ok((fit, post))
    }

    /// The Laplace posterior at `fit` (a fit of `landmarks` by this fitter):
    /// `σ_n²·(JᵀJ + diag(0, Λ))⁻¹` with J the Jacobian of the weighted residuals over
    /// `(ω, log f, t, α)`. With a robust loss the final IRLS weights
    /// ([`FitResult::robust_weights`]) are taken as fixed landmark weights.
    pub fn posterior(
        &self,
        landmarks: &Landmarks,
        fit: &FitResult,
        noise: LandmarkNoise,
    ) -> Result<Posterior, FitError> {
        let md = self.model_data();
        let (k, d) = (md.k, NP + md.k);
        if fit.alpha.len() != k || landmarks.points.len() != md.n {
            return Err(FitError::Options {
                message: "the fit result does not belong to these landmarks and this fitter".into(),
            });
        }
        let robust: Vec<f64> = fit
            .robust_weights
            .iter()
            .map(|w| w.unwrap_or(1.0))
            .chain(std::iter::repeat(1.0))
            .take(md.n)
            .collect();
        let weights = self.effective_weights(landmarks);
        let im = Image::gather(&landmarks.points, &weights, Some(&robust));
        let pose = Pose::from_camera(&fit.camera);
        let (mut r, mut j) = (Vec::new(), Vec::new());
        dense::jacobian(md, &im, &pose, &fit.alpha, &mut r, &mut j);
        let mut h = vec![0.0; d * d];
        let mut g = vec![0.0; d];
        dense::accumulate(&j, &r, d, &mut h, &mut g);
        for (a, s2) in md.sigma2.iter().enumerate() {
            h[(NP + a) * d + NP + a] += fit.lambda / s2;
        }
        let (sigma, source) = match noise {
            LandmarkNoise::Fixed(s) if s.is_finite() && s > 0.0 => (s, NoiseSource::Given),
            LandmarkNoise::Fixed(s) => {
                return Err(FitError::Options {
                    message: format!("landmark noise σ_n = {s} must be finite and positive"),
                });
            }
            LandmarkNoise::Estimated => {
                let n = im.idx.len();
                let dof = (2 * n).saturating_sub(NP);
                if dof == 0 {
                    return Err(FitError::TooFewLandmarks {
                        got: n,
                        needed: NP / 2 + 1,
                    });
                }
                let l =
                    r.iter().map(|v| v * v).sum::<f64>() + dense::prior(md, fit.lambda, &fit.alpha);
                (
                    (l / dof as f64).sqrt(),
                    NoiseSource::Estimated {
                        degrees_of_freedom: dof,
                    },
                )
            }
        };
        let inv = Spd::factor(&h, d).ok_or(FitError::NotFinite)?.inverse();
        let s2 = sigma * sigma;
        let values = inv.into_iter().map(|v| v * s2).collect();
        Ok(Posterior {
            noise: sigma,
            source,
            covariance: Covariance::from_parts(d, values),
            camera: fit.camera,
            alpha: fit.alpha.clone(),
        })
    }
}
