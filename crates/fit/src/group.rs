//! One shape from several photos: eq. 8 summed over the images with one α and a camera
//! each, `Σ_g Σᵢ w_gi‖f_g·Pr·R_g·Xᵢ(α) + t_g − u_gi‖² + λ Σⱼ (αⱼ/σⱼ)²` (λ counted once).
//!
//! Damped Newton over `(ω_g, log f_g, t_g)` for every image g and the shared α. The Hessian
//! is block-arrow: each camera's 6 × 6 block `A_g` couples only to the α block (through
//! `C_g = J_pgᵀJ_αg` plus the residual curvature, as in the single fit's Newton steps), so
//! the cameras are eliminated one by one onto the K × K α system
//! `D + (1+μ)Λ − Σ_g C_gᵀA_g'⁻¹C_g` (Schur complement), and each camera step follows by
//! back-substitution: cost linear in the number of images. Damping: `μ·diag` of each camera
//! block's Gauss–Newton part, `μ·Λ` on α; a system that is not positive definite (an
//! indefinite Hessian far from the minimum) raises μ like a rejected step.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::dense::{self, Image, Spd};
use crate::error::{FitError, OptionProblem};
use crate::fitter::Fitter;
use crate::landmarks::Landmarks;
use crate::model_data::{NP, Pose};
use crate::options::{FitOptions, Method};
use crate::result::{Convergence, FitResult};
use crate::solver::{MAX_DAMPING, Outcome, PIVOT_FLOOR};

/// The result of [`Fitter::fit_group`]: one shape, a camera per image.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupFit {
    /// The shared shape coefficients α (length K).
    pub alpha: Vec<f64>,
    /// One result per image, in input order, each with the shared α and its own camera;
    /// each one's `objective` is eq. 8 of that image alone (its data term + λ·prior).
    pub images: Vec<FitResult>,
    /// The group objective: the data terms of all images plus λ Σ (αⱼ/σⱼ)² once.
    pub objective: f64,
    /// The λ used.
    pub lambda: f64,
    /// Joint refinement iterations (trials), after the single fits that start it.
    pub iterations: usize,
    /// How the joint refinement stopped.
    pub convergence: Convergence,
}

const MU0: f64 = 1e-2;

impl Fitter {
    /// Fits one shape to several landmark sets of the same object (photos, video frames),
    /// with the options given to [`Fitter::new`]; see [`Fitter::fit_group_with`].
    pub fn fit_group(&self, sets: &[Landmarks]) -> Result<GroupFit, FitError> {
        self.fit_group_with(sets, self.options())
    }

    /// Fits one α and a camera per set, minimising eq. 8 summed over the sets with λ
    /// counted once. Starts from the single fits (each image alone) and the best of
    /// their α's and their mean as the shared α, so the group objective is never above
    /// any of those feasible points. A group of one is exactly [`Fitter::fit_with`].
    /// Needs `Method::Exact` and the squared loss.
    pub fn fit_group_with(
        &self,
        sets: &[Landmarks],
        options: &FitOptions,
    ) -> Result<GroupFit, FitError> {
        if sets.is_empty() {
            return Err(FitError::EmptyGroup);
        }
        if options.method != Method::Exact || !options.loss.is_squared() {
            return Err(FitError::Options {
                problem: OptionProblem::GroupMethod,
            });
        }
        let singles = sets
            .iter()
            .enumerate()
            .map(|(image, lm)| {
                self.fit_with(lm, options)
                    .map_err(|e| FitError::GroupImage {
                        image,
                        source: Box::new(e),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let lambda = self.lambda(options);
        if singles.len() == 1 {
            let r = singles.into_iter().next().expect("one");
            return Ok(GroupFit {
                alpha: r.alpha.clone(),
                objective: r.objective,
                lambda,
                iterations: 0,
                convergence: r.convergence,
                images: vec![r],
            });
        }
        let md = self.model_data();
        let k = md.k;
        let images: Vec<Image> = sets
            .iter()
            .map(|s| Image::gather(&s.points, &self.effective_weights(s), None))
            .collect();
        let mut poses: Vec<Pose> = singles
            .iter()
            .map(|r| Pose::from_camera(&r.camera))
            .collect();
        let total = |poses: &[Pose], alpha: &[f64]| {
            images
                .iter()
                .zip(poses)
                .map(|(im, p)| dense::data_term(md, im, p, alpha))
                .sum::<f64>()
                + dense::prior(md, lambda, alpha)
        };
        // Start: the best shared α among the single fits' and their mean.
        let mut mean = vec![0.0; k];
        for r in &singles {
            for (m, a) in mean.iter_mut().zip(&r.alpha) {
                *m += a / singles.len() as f64;
            }
        }
        let mut alpha = mean;
        let mut l = total(&poses, &alpha);
        for r in &singles {
            let lr = total(&poses, &r.alpha);
            if lr < l {
                l = lr;
                alpha.clone_from(&r.alpha);
            }
        }
        let (iterations, converged) = refine_group(
            self, &images, &mut poses, &mut alpha, &mut l, lambda, options,
        );
        let mut out = Vec::with_capacity(sets.len());
        for (lm, pose) in sets.iter().zip(&poses) {
            let mut r = FitResult::empty();
            r.alpha.clone_from(&alpha);
            let o = Outcome {
                pose: *pose,
                objective: 0.0,
                iterations,
                converged,
            };
            self.finish(
                lm,
                &self.effective_weights(lm),
                options,
                &o,
                &mut r,
                None,
                None,
            )?;
            out.push(r);
        }
        let objective = out.iter().map(|r| r.objective).sum::<f64>()
            - (out.len() - 1) as f64 * dense::prior(md, lambda, &alpha);
        Ok(GroupFit {
            alpha,
            images: out,
            objective,
            lambda,
            iterations,
            convergence: if converged {
                Convergence::Converged
            } else {
                Convergence::NotConverged
            },
        })
    }
}

/// Block-arrow damped Newton from (poses, alpha) with objective `l`; returns
/// (trials, converged).
fn refine_group(
    fitter: &Fitter,
    images: &[Image],
    poses: &mut [Pose],
    alpha: &mut Vec<f64>,
    l: &mut f64,
    lambda: f64,
    options: &FitOptions,
) -> (usize, bool) {
    let md = fitter.model_data();
    let k = md.k;
    let d = NP + k;
    let ng = images.len();
    let lam: Vec<f64> = md.sigma2.iter().map(|s2| lambda / s2).collect();
    let total = |poses: &[Pose], alpha: &[f64]| {
        images
            .iter()
            .zip(poses)
            .map(|(im, p)| dense::data_term(md, im, p, alpha))
            .sum::<f64>()
            + dense::prior(md, lambda, alpha)
    };
    let (mut r, mut j) = (Vec::new(), Vec::new());
    let mut hs = vec![vec![0.0; d * d]; ng];
    let mut gs = vec![vec![0.0; d]; ng];
    let mut ga = vec![0.0; k];
    // Each camera block's Gauss–Newton diagonal, for the damping and the gradient test.
    let mut damp = vec![[0.0; NP]; ng];
    let mut dmat = vec![0.0; k * k];
    let (mut mu, mut nu) = (MU0, 2.0);
    let mut fresh = true;
    let mut iterations = 0;
    while iterations < options.max_refinement_iterations {
        if fresh {
            ga.iter_mut()
                .zip(alpha.iter())
                .zip(&lam)
                .for_each(|((g, a), lj)| *g = lj * a);
            dmat.fill(0.0);
            let mut scaled = 0.0;
            for g in 0..ng {
                dense::jacobian(md, &images[g], &poses[g], alpha, &mut r, &mut j);
                hs[g].fill(0.0);
                gs[g].fill(0.0);
                dense::accumulate(&j, &r, d, &mut hs[g], &mut gs[g]);
                for a in 0..NP {
                    let h = hs[g][a * d + a];
                    damp[g][a] = h;
                    if h > 0.0 {
                        scaled += gs[g][a] * gs[g][a] / h;
                    }
                }
                // Newton: the image's residual curvature (GN alone converged linearly,
                // slowly where the images disagree, e.g. different heads).
                dense::add_curvature(md, &images[g], &poses[g], alpha, &r, &gs[g], &mut hs[g]);
                for a in 0..k {
                    ga[a] += gs[g][NP + a];
                    for b in 0..k {
                        dmat[a * k + b] += hs[g][(NP + a) * d + NP + b];
                    }
                }
            }
            scaled += ga.iter().zip(&lam).map(|(g, lj)| g * g / lj).sum::<f64>();
            let tol = options.gradient_tolerance;
            if *l <= 0.0 || scaled <= tol * tol * *l {
                return (iterations, true);
            }
            fresh = false;
        }
        iterations += 1;
        let Some((dps, da)) = step(&hs, &damp, &gs, &ga, &dmat, &lam, mu, k) else {
            mu *= nu;
            nu *= 2.0;
            if mu >= MAX_DAMPING {
                return (iterations, false);
            }
            continue;
        };
        let new_alpha: Vec<f64> = alpha.iter().zip(&da).map(|(a, d)| a + d).collect();
        let new_poses: Vec<Pose> = poses.iter().zip(&dps).map(|(p, dp)| p.step(dp)).collect();
        let lt = total(&new_poses, &new_alpha);
        // The quadratic model's decrease −(2gᵀδ + δᵀHδ), H undamped.
        let mut pred = 0.0;
        let mut full = vec![0.0; d];
        for g in 0..ng {
            full[..NP].copy_from_slice(&dps[g]);
            full[NP..].copy_from_slice(&da);
            for a in 0..NP {
                pred -= 2.0 * gs[g][a] * dps[g][a];
            }
            for a in 0..d {
                pred -= full[a] * crate::linalg::dot(&hs[g][a * d..(a + 1) * d], &full);
            }
        }
        for a in 0..k {
            pred -= 2.0 * ga[a] * da[a] + lam[a] * da[a] * da[a];
        }
        if lt < *l {
            let rel = (*l - lt) / *l;
            *alpha = new_alpha;
            poses.copy_from_slice(&new_poses);
            *l = lt;
            mu = (mu / 3.0).max(1e-12);
            nu = 2.0;
            fresh = true;
            if rel <= options.relative_tolerance {
                return (iterations, true);
            }
        } else {
            if pred <= options.relative_tolerance * *l {
                return (iterations, true);
            }
            mu *= nu;
            nu *= 2.0;
            if mu >= MAX_DAMPING {
                return (iterations, false);
            }
        }
    }
    (iterations, false)
}

/// The damped block-arrow step: (δp per image, δα), or None if a system is singular.
#[allow(clippy::type_complexity)]
#[allow(
    clippy::too_many_arguments,
    reason = "the blocks of the system, the damping and its scale"
)]
fn step(
    hs: &[Vec<f64>],
    damp: &[[f64; NP]],
    gs: &[Vec<f64>],
    ga: &[f64],
    dmat: &[f64],
    lam: &[f64],
    mu: f64,
    k: usize,
) -> Option<(Vec<[f64; NP]>, Vec<f64>)> {
    let d = NP + k;
    let mut s = dmat.to_vec();
    for a in 0..k {
        s[a * k + a] += (1.0 + mu) * lam[a];
    }
    let mut rhs: Vec<f64> = ga.iter().map(|g| -g).collect();
    let mut xs = Vec::with_capacity(hs.len());
    let mut ys = Vec::with_capacity(hs.len());
    for ((h, g), dg) in hs.iter().zip(gs).zip(damp) {
        let mut a = [0.0; NP * NP];
        for p in 0..NP {
            for q in 0..NP {
                a[p * NP + q] = h[p * d + q];
            }
            a[p * NP + p] += mu * dg[p] + PIVOT_FLOOR;
        }
        let fac = Spd::factor(&a, NP)?;
        // X = A'⁻¹C (6 × K), column by column; y = A'⁻¹g_p.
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
        let mut y = [0.0; NP];
        y.copy_from_slice(&g[..NP]);
        fac.solve(&mut y);
        for a in 0..k {
            for b in 0..k {
                let mut acc = 0.0;
                for p in 0..NP {
                    acc += h[p * d + NP + a] * x[p * k + b];
                }
                s[a * k + b] -= acc;
            }
            let mut acc = 0.0;
            for p in 0..NP {
                acc += h[p * d + NP + a] * y[p];
            }
            rhs[a] += acc;
        }
        xs.push(x);
        ys.push(y);
    }
    let sf = Spd::factor(&s, k)?;
    let mut da = rhs;
    sf.solve(&mut da);
    let mut dps = Vec::with_capacity(hs.len());
    for (x, y) in xs.iter().zip(&ys) {
        let mut dp = [0.0; NP];
        for p in 0..NP {
            dp[p] = -y[p] - crate::linalg::dot(&x[p * k..(p + 1) * k], &da);
        }
        dps.push(dp);
    }
    if da
        .iter()
        .chain(dps.iter().flatten())
        .any(|v| !v.is_finite())
    {
        return None;
    }
    Some((dps, da))
}
