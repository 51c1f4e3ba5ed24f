//! The Laplace posterior at a fit ([`crate::Posterior`]): the dense Gauss–Newton Hessian
//! over `(ω, log f, t, α)`, formed only when asked for, so plain fits pay nothing.

use crate::dense::{self, Image, Spd};
use crate::error::{FitError, OptionProblem};
use crate::fitter::Fitter;
use crate::group::GroupFit;
use crate::landmarks::Landmarks;
use crate::model_data::{NP, Pose};
use crate::options::FitOptions;
use crate::posterior::{Covariance, LandmarkNoise, NoiseSource, Posterior};
use crate::result::FitResult;

/// The Laplace posterior of a group fit ([`Fitter::group_posterior`]): one shared α and a
/// camera per image.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupPosterior {
    pub(crate) noise: f64,
    pub(crate) source: NoiseSource,
    pub(crate) alpha: Covariance,
    pub(crate) images: Vec<Posterior>,
}

impl GroupPosterior {
    /// σ_n (pixels) the covariance is scaled by.
    pub fn noise_sigma(&self) -> f64 {
        self.noise
    }

    /// Where σ_n came from (estimated: with `Σ_g (2n_g − 6)` degrees of freedom).
    pub fn noise_source(&self) -> NoiseSource {
        self.source
    }

    /// Covariance of the shared α (K × K), every camera marginalised.
    pub fn alpha_covariance(&self) -> &Covariance {
        &self.alpha
    }

    /// One [`Posterior`] per image, in input order: the joint marginal of that image's
    /// camera `(ω, log f, t)` and the shared α (the other cameras marginalised), so its
    /// vertex covariances, `vertex_rms_sd` and `camera_sd` are those of the group fit.
    pub fn images(&self) -> &[Posterior] {
        &self.images
    }
}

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
                problem: OptionProblem::ForeignFit,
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
                    problem: OptionProblem::NoiseSigma { sigma: s },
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

impl Fitter {
    /// The Laplace posterior at a group fit (`fit` from [`Fitter::fit_group`] on `sets`):
    /// `σ_n²·H⁻¹` with H the block-arrow Gauss–Newton matrix of the summed eq. 8 over every
    /// camera and the shared α (λ once). Inverted blockwise: with `A_g` camera g's 6 × 6
    /// block, `C_g` its coupling to α and `S = Σ_g D_g + Λ − Σ_g C_gᵀA_g⁻¹C_g` the α Schur
    /// complement, `Σ_αα = S⁻¹`, `Σ_gα = −A_g⁻¹C_g·S⁻¹` and
    /// `Σ_gg = A_g⁻¹ + A_g⁻¹C_g·S⁻¹·C_gᵀA_g⁻¹`; linear in the number of images. A group of
    /// one gives [`Fitter::posterior`]'s covariance (to rounding).
    pub fn group_posterior(
        &self,
        sets: &[Landmarks],
        fit: &GroupFit,
        noise: LandmarkNoise,
    ) -> Result<GroupPosterior, FitError> {
        let md = self.model_data();
        let (k, d) = (md.k, NP + md.k);
        if sets.is_empty() {
            return Err(FitError::EmptyGroup);
        }
        if fit.alpha.len() != k
            || fit.images.len() != sets.len()
            || sets.iter().any(|s| s.points.len() != md.n)
        {
            return Err(FitError::Options {
                problem: OptionProblem::ForeignGroupFit,
            });
        }
        let (mut r, mut j) = (Vec::new(), Vec::new());
        let mut s = vec![0.0; k * k];
        for (a, s2) in md.sigma2.iter().enumerate() {
            s[a * k + a] += fit.lambda / s2;
        }
        let mut rss = 0.0;
        let mut dof = 0usize;
        // Per image: A_g⁻¹ (6 × 6) and X_g = A_g⁻¹C_g (6 × K).
        let mut blocks = Vec::with_capacity(sets.len());
        for (lm, image) in sets.iter().zip(&fit.images) {
            let weights = self.effective_weights(lm);
            let im = Image::gather(&lm.points, &weights, None);
            let pose = Pose::from_camera(&image.camera);
            dense::jacobian(md, &im, &pose, &fit.alpha, &mut r, &mut j);
            let mut h = vec![0.0; d * d];
            let mut g = vec![0.0; d];
            dense::accumulate(&j, &r, d, &mut h, &mut g);
            rss += r.iter().map(|v| v * v).sum::<f64>();
            dof += (2 * im.idx.len()).saturating_sub(NP);
            let mut a = vec![0.0; NP * NP];
            for p in 0..NP {
                a[p * NP..(p + 1) * NP].copy_from_slice(&h[p * d..p * d + NP]);
            }
            let fac = Spd::factor(&a, NP).ok_or(FitError::NotFinite)?;
            let mut x = vec![0.0; NP * k];
            let mut col = [0.0; NP];
            for c in 0..k {
                for p in 0..NP {
                    col[p] = h[p * d + NP + c];
                }
                fac.solve(&mut col);
                for p in 0..NP {
                    x[p * k + c] = col[p];
                }
            }
            for a_ in 0..k {
                for b in 0..k {
                    let mut acc = h[(NP + a_) * d + NP + b];
                    for p in 0..NP {
                        acc -= h[p * d + NP + a_] * x[p * k + b];
                    }
                    s[a_ * k + b] += acc;
                }
            }
            blocks.push((fac.inverse(), x));
        }
        let (sigma, source) = match noise {
            LandmarkNoise::Fixed(v) if v.is_finite() && v > 0.0 => (v, NoiseSource::Given),
            LandmarkNoise::Fixed(v) => {
                return Err(FitError::Options {
                    problem: OptionProblem::NoiseSigma { sigma: v },
                });
            }
            LandmarkNoise::Estimated => {
                if dof == 0 {
                    return Err(FitError::TooFewLandmarks {
                        got: 0,
                        needed: NP / 2 + 1,
                    });
                }
                let l = rss + dense::prior(md, fit.lambda, &fit.alpha);
                (
                    (l / dof as f64).sqrt(),
                    NoiseSource::Estimated {
                        degrees_of_freedom: dof,
                    },
                )
            }
        };
        let s2 = sigma * sigma;
        let sinv = Spd::factor(&s, k).ok_or(FitError::NotFinite)?.inverse();
        let mut images = Vec::with_capacity(sets.len());
        for ((ainv, x), image) in blocks.iter().zip(&fit.images) {
            // Σ_gα = −X·S⁻¹ (6 × K).
            let mut cross = vec![0.0; NP * k];
            for p in 0..NP {
                for c in 0..k {
                    cross[p * k + c] = -(0..k).map(|q| x[p * k + q] * sinv[q * k + c]).sum::<f64>();
                }
            }
            let mut cov = vec![0.0; d * d];
            for p in 0..NP {
                for q in 0..NP {
                    // Σ_gg = A⁻¹ + X·S⁻¹·Xᵀ = A⁻¹ − Σ_gα·Xᵀ.
                    let xs: f64 = (0..k).map(|c| cross[p * k + c] * x[q * k + c]).sum();
                    cov[p * d + q] = s2 * (ainv[p * NP + q] - xs);
                }
                for c in 0..k {
                    cov[p * d + NP + c] = s2 * cross[p * k + c];
                    cov[(NP + c) * d + p] = s2 * cross[p * k + c];
                }
            }
            for a in 0..k {
                for b in 0..k {
                    cov[(NP + a) * d + NP + b] = s2 * sinv[a * k + b];
                }
            }
            images.push(Posterior {
                noise: sigma,
                source,
                covariance: Covariance::from_parts(d, cov),
                camera: image.camera,
                alpha: fit.alpha.clone(),
            });
        }
        Ok(GroupPosterior {
            noise: sigma,
            source,
            alpha: Covariance::from_parts(k, sinv.into_iter().map(|v| v * s2).collect()),
            images,
        })
    }
}
