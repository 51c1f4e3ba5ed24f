//! Iteratively reweighted least squares for the robust losses ([`crate::Loss`]), run
//! after the plain `Exact` fit ([`fit`]), in two stages.
//!
//! 1. [`irls`]: a few rounds that freeze the weights `wᵢ·ρ'(eᵢ)/(2eᵢ)` at the current
//!    residual distances and run `Exact`'s Newton steps ([`solver::newton`]) on that
//!    weighted eq. 8. At a fixed point the weighted problem's gradient is the robust objective's,
//!    but plain IRLS converges only linearly, slowly when a point sits where its weight
//!    changes fast (hundreds of rounds for a Cauchy loss at 10 px on a 50 px outlier).
//! 2. [`polish`]: the reweighted Gauss–Newton step with the second-order correction of
//!    Triggs et al. (*Bundle adjustment — a modern synthesis*, 2000): with `sᵢ = eᵢ²` and
//!    `φ(s) = ρ(√s)`, landmark i contributes `Jᵢᵀ(φ'·I + 2φ''·rᵢrᵢᵀ)Jᵢ` to the Hessian,
//!    the exact Hessian of the robust term for the linearised residuals. It is indefinite
//!    where the loss is concave (a Cauchy point beyond c); LM's damping `μ·|diag H|`
//!    restores a positive definite system away from the minimum, and at a minimum the
//!    full matrix is positive definite, so the steps become Newton steps (clamping the
//!    concave curvature at 0 instead, as Ceres' `Corrector` does, measured linear
//!    convergence: > 100 trials on the same sets). Dense LM over `(ω, log f, t, α)` with
//!    the stopping rules of `Exact`.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::dense::{self, Image, Spd};
use crate::loss::Loss;
use crate::model_data::{ModelData, NP, Pose};
use crate::options::FitOptions;
use crate::problem::Problem;
use crate::solver::{self, Bufs, MAX_DAMPING, Outcome};

/// IRLS rounds before the corrected Newton polish (each round is cheap; they bring the
/// outliers' weights down from the plain fit's in the fast solver).
const MAX_ROUNDS: usize = 3;
/// IRLS rounds at each intermediate scale of the redescending losses' schedule.
const ROUNDS_PER_SCALE: usize = 2;
/// Most halvings of a redescending loss's scale (2⁸ = 256× the final scale).
const MAX_STAGES: usize = 8;

/// Runs IRLS from `start` (coefficients in `b.coef`), with `p`'s weights the landmark
/// weights; leaves them scaled by the last robust weights. A redescending loss (Cauchy,
/// Geman–McClure) is approached by graduated non-convexity: the scale starts near the
/// plain fit's largest residual distance (where the loss is nearly the squared loss) and
/// halves down to the one asked for, [`ROUNDS_PER_SCALE`] rounds each, so the outliers are let go gradually instead of
/// the non-convex loss locking onto the plain fit's compromise (measured on the released
/// model: 1 in 10 sets with a moved point ended in such a compromise without it).
/// Returns the outcome (iterations summed over the rounds).
pub(crate) fn irls(
    p: &mut Problem,
    b: &mut Bufs,
    start: Outcome,
    loss: Loss,
    max_iter: usize,
    rel_tol: f64,
    grad_tol: f64,
) -> Outcome {
    let base = p.w.clone();
    let mut o = start;
    let mut iterations = start.iterations;
    let mut x = std::mem::take(&mut b.x);
    let mut e = vec![0.0; p.n];
    let distances = |p: &Problem, o: &Outcome, x: &mut [[f64; 3]], coef: &[f64], e: &mut [f64]| {
        p.shape(coef, x);
        let r = &o.pose.r;
        for i in 0..p.n {
            let xi = x[i];
            let mut e2 = 0.0;
            for k in 0..2 {
                let q = o.pose.f * (r[k][0] * xi[0] + r[k][1] * xi[1] + r[k][2] * xi[2])
                    + o.pose.t[k]
                    - p.u[i][k];
                e2 += q * q;
            }
            e[i] = e2.sqrt();
        }
    };
    distances(p, &o, &mut x, &b.coef, &mut e);
    let mut schedule = Vec::new();
    if let (true, Some(scale)) = (loss.redescends(), loss.scale()) {
        let emax = e.iter().fold(0.0f64, |m, &v| m.max(v));
        let mut c = scale;
        while c < emax && schedule.len() < MAX_STAGES {
            c *= 2.0;
            schedule.push(loss.kind().with_scale(c));
        }
        schedule.reverse();
    }
    schedule.push(loss);
    for (stage, &l) in schedule.iter().enumerate() {
        let rounds = if stage + 1 == schedule.len() {
            MAX_ROUNDS
        } else {
            ROUNDS_PER_SCALE
        };
        for _ in 0..rounds {
            for i in 0..p.n {
                p.w[i] = base[i] * l.weight(e[i]);
                p.sw[i] = p.w[i].sqrt();
            }
            b.x = std::mem::take(&mut x);
            o = solver::newton(p, b, &o, true, max_iter, rel_tol, grad_tol);
            iterations += o.iterations;
            x = std::mem::take(&mut b.x);
            distances(p, &o, &mut x, &b.coef, &mut e);
        }
    }
    b.x = x;
    Outcome { iterations, ..o }
}

/// A leave-one-out start: the fresh fit's outcome and its α.
pub(crate) type Candidate = Option<(Outcome, Vec<f64>)>;

/// Candidates polished by [`polish`] (the lowest robust objectives among the starts).
const POLISHED: usize = 2;

/// The robust stage after the plain `Exact` outcome `plain` (coefficients in `b.coef`).
/// Candidate starts: the plain fit, IRLS from it ([`irls`]), and (the redescending losses,
/// [`Loss::redescends`]) the plain fit refitted without each landmark in turn (its weight times 10⁻⁶; the fast solver, from the plain
/// fit). Leave-one-out starts because with a flexible shape (a weak prior, λ = 50 on the
/// released model) a moved mouth, chin or ear base is explained by the shape: IRLS from
/// the plain fit then stays in that basin, whose robust minimum is above the one where the
/// point is let go. Measured on the released model, 200 sets with one point moved 30–80 px
/// (`crates/fit/tests/robust.rs`): Cauchy 3 px at λ = 50 went from 1.46× to 1.26× the
/// plain fit's error on the uncorrupted sets; polishing every start instead of the best
/// [`POLISHED`] gained nothing more at 7× the cost. The [`POLISHED`] starts of lowest
/// robust objective are polished ([`polish`]) and the lower result kept: a stationary
/// point of the robust objective, never above the plain fit's robust objective. Writes α
/// into `alpha`.
///
/// `loo`: the leave-one-out fits already made (element i: the fresh fit without landmark
/// i, as [`fresh_fit`] makes it, or None where it failed), as [`crate::Fitter::fit_many`]
/// computes them for many rows at once in the lanes; None: computed here.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit(
    md: &ModelData,
    p: &mut Problem,
    b: &mut Bufs,
    points: &[Option<[f64; 2]>],
    weights: &[f64],
    options: &FitOptions,
    lambda: f64,
    plain: Outcome,
    loo: Option<&[Candidate]>,
    alpha: &mut Vec<f64>,
) -> Outcome {
    let loss = options.loss;
    let im = Image::gather(points, weights, None);
    let (mi, rel, grad) = (
        options.max_refinement_iterations,
        options.relative_tolerance,
        options.gradient_tolerance,
    );
    let mut iterations = plain.iterations;
    let mut cands: Vec<(Pose, Vec<f64>)> = Vec::with_capacity(2 + im.idx.len());
    let mut a = Vec::new();
    p.alpha(md, &b.coef, &mut a);
    cands.push((plain.pose, a.clone()));
    let o = irls(p, b, plain, loss, mi, rel, grad);
    iterations += o.iterations - plain.iterations;
    p.alpha(md, &b.coef, &mut a);
    cands.push((o.pose, a.clone()));
    // Huber never lets a point go (its influence stays linear), so the basin the
    // leave-one-out starts escape is a redescending loss's: for Huber they tripled the cost
    // and moved the λ = 50 error only from 2.96× to 2.85× the uncorrupted plain fit's.
    if loss.redescends() {
        let mut left = weights.to_vec();
        for i in 0..weights.len() {
            if weights[i] == 0.0 || points[i].is_none() {
                continue;
            }
            let fresh = match loo {
                Some(given) => given.get(i).cloned().flatten(),
                None => {
                    left[i] = 0.0;
                    let fresh = fresh_fit(md, p, b, points, &left, lambda, options);
                    left[i] = weights[i];
                    fresh.map(|o| {
                        p.alpha(md, &b.coef, &mut a);
                        (o, a.clone())
                    })
                }
            };
            if let Some((o, a)) = fresh {
                iterations += o.iterations;
                cands.push((o.pose, a));
            }
        }
    }
    let mut ranked: Vec<(f64, Pose, Vec<f64>)> = cands
        .into_iter()
        .map(|(pose, a)| (robust_objective(md, &im, &pose, &a, loss, lambda), pose, a))
        .collect();
    ranked.sort_by(|x, y| x.0.total_cmp(&y.0));
    ranked.truncate(POLISHED);
    let mut best: Option<(Outcome, Vec<f64>)> = None;
    for (_, pose, mut a) in ranked {
        let o = polish(md, &im, options, lambda, Outcome { pose, ..plain }, &mut a);
        iterations += o.iterations;
        if best.as_ref().is_none_or(|(b, _)| o.objective < b.objective) {
            best = Some((o, a));
        }
    }
    let (mut o, a) = best.expect("at least the plain candidate");
    *alpha = a;
    o.iterations = iterations;
    o
}

/// A fresh `Exact` fit of `points` with `weights` (one landmark's weight 0): Algorithm 1's
/// first [`FitOptions::start_iterations`] iterates on the remaining points, then
/// `Exact`'s Newton steps, exactly as a plain fit of those points would run (coefficients
/// left in `b.coef`). None when Algorithm 1 fails on them (fewer than four usable points,
/// a degenerate configuration): that candidate is then skipped.
pub(crate) fn fresh_fit(
    md: &ModelData,
    p: &mut Problem,
    b: &mut Bufs,
    points: &[Option<[f64; 2]>],
    weights: &[f64],
    lambda: f64,
    options: &FitOptions,
) -> Option<Outcome> {
    let usable = points
        .iter()
        .zip(weights)
        .filter(|(u, w)| u.is_some() && **w > 0.0)
        .count();
    if usable < cafm_affine::MIN_POINTS {
        return None;
    }
    p.setup(md, points, weights, lambda, None);
    b.resize(p);
    let a1 = options.start_iterations;
    let runs = solver::paper(p, b, a1, options.relative_tolerance).ok()?;
    Some(solver::exact_after(p, b, runs, a1, options))
}

/// `(φ'(s), φ''(s))` of `φ(s) = ρ(√s)`.
fn phi_derivatives(loss: Loss, s: f64) -> (f64, f64) {
    match loss {
        Loss::Squared => (1.0, 0.0),
        Loss::Huber { scale: c } => {
            if s <= c * c {
                (1.0, 0.0)
            } else {
                let e = s.sqrt();
                (c / e, -c / (2.0 * s * e))
            }
        }
        Loss::Cauchy { scale: c } => {
            let q = 1.0 + s / (c * c);
            (1.0 / q, -1.0 / (c * c * q * q))
        }
        Loss::GemanMcClure { scale: c } => {
            let q = 1.0 + s / (c * c);
            (1.0 / (q * q), -2.0 / (c * c * q * q * q))
        }
    }
}

/// The robust objective `Σ wᵢ·ρ(eᵢ) + λ Σ (αⱼ/σⱼ)²`.
fn robust_objective(
    md: &ModelData,
    im: &Image,
    pose: &Pose,
    alpha: &[f64],
    loss: Loss,
    lambda: f64,
) -> f64 {
    let mut l = dense::prior(md, lambda, alpha);
    for (j, &i) in im.idx.iter().enumerate() {
        let x = dense::landmark(md, i, alpha);
        let mut s = 0.0;
        for k in 0..2 {
            let rk = pose.r[k];
            let d = pose.f * (rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2]) + pose.t[k] - im.u[j][k];
            s += d * d;
        }
        l += im.w[j] * loss.rho(s.sqrt());
    }
    l
}

const MU0: f64 = 1e-3;

/// Corrected Gauss–Newton LM on the robust objective from (`start.pose`, `alpha`); updates
/// `alpha` and returns the outcome (iterations are this stage's trials).
pub(crate) fn polish(
    md: &ModelData,
    im: &Image,
    options: &FitOptions,
    lambda: f64,
    start: Outcome,
    alpha: &mut Vec<f64>,
) -> Outcome {
    let loss = options.loss;
    let d = NP + md.k;
    let mut pose = start.pose;
    let mut l = robust_objective(md, im, &pose, alpha, loss, lambda);
    let (mut r, mut j) = (Vec::new(), Vec::new());
    let mut h = vec![0.0; d * d];
    let mut g = vec![0.0; d];
    let (mut mu, mut nu) = (MU0, 2.0);
    let mut fresh = true;
    let mut iterations = 0;
    let mut converged = false;
    let mut a = vec![0.0; d * d];
    while iterations < options.max_refinement_iterations {
        if fresh {
            // Half the Hessian and gradient of L (the scale of the plain solver's tests).
            dense::jacobian(md, im, &pose, alpha, &mut r, &mut j);
            h.fill(0.0);
            g.fill(0.0);
            let mut row = vec![0.0; d];
            for (l_i, w) in im.w.iter().enumerate() {
                let (r0, r1) = (r[2 * l_i], r[2 * l_i + 1]);
                // r, J are scaled by √w; s is the unweighted squared distance.
                let s = (r0 * r0 + r1 * r1) / w;
                let (p1, p2) = phi_derivatives(loss, s);
                let (j0, j1) = (
                    &j[2 * l_i * d..(2 * l_i + 1) * d],
                    &j[(2 * l_i + 1) * d..(2 * l_i + 2) * d],
                );
                for q in 0..d {
                    g[q] += p1 * (j0[q] * r0 + j1[q] * r1);
                }
                // φ'·JᵀJ …
                for p in 0..d {
                    let (a0, a1) = (p1 * j0[p], p1 * j1[p]);
                    if a0 == 0.0 && a1 == 0.0 {
                        continue;
                    }
                    let dst = &mut h[p * d..(p + 1) * d];
                    for q in 0..d {
                        dst[q] += a0 * j0[q] + a1 * j1[q];
                    }
                }
                // … + c·(Jᵀr̂)(Jᵀr̂)ᵀ along the unit residual r̂, c = max(φ' + 2sφ'', 0) − φ'.
                if s > 0.0 && p2 != 0.0 {
                    let c = 2.0 * s * p2;
                    let n = (r0 * r0 + r1 * r1).sqrt();
                    for q in 0..d {
                        row[q] = (j0[q] * r0 + j1[q] * r1) / n;
                    }
                    for p in 0..d {
                        let cp = c * row[p];
                        let dst = &mut h[p * d..(p + 1) * d];
                        for q in 0..d {
                            dst[q] += cp * row[q];
                        }
                    }
                }
            }
            for (q, s2) in md.sigma2.iter().enumerate() {
                let lq = lambda / s2;
                g[NP + q] += lq * alpha[q];
                h[(NP + q) * d + NP + q] += lq;
            }
            let scaled: f64 = (0..d)
                .filter(|&q| h[q * d + q] != 0.0)
                .map(|q| g[q] * g[q] / h[q * d + q].abs())
                .sum();
            let tol = options.gradient_tolerance;
            if l <= 0.0 || scaled <= tol * tol * l {
                converged = true;
                break;
            }
            fresh = false;
        }
        iterations += 1;
        a.copy_from_slice(&h);
        for q in 0..d {
            a[q * d + q] += mu * h[q * d + q].abs() + 1e-300;
        }
        let step = Spd::factor(&a, d).map(|f| {
            let mut x: Vec<f64> = g.iter().map(|v| -v).collect();
            f.solve(&mut x);
            x
        });
        let Some(delta) = step.filter(|x| x.iter().all(|v| v.is_finite())) else {
            mu *= nu;
            nu *= 2.0;
            if mu >= MAX_DAMPING {
                break;
            }
            continue;
        };
        let mut dp = [0.0; NP];
        dp.copy_from_slice(&delta[..NP]);
        let new_pose = pose.step(&dp);
        let new_alpha: Vec<f64> = alpha.iter().zip(&delta[NP..]).map(|(a, d)| a + d).collect();
        let lt = robust_objective(md, im, &new_pose, &new_alpha, loss, lambda);
        // Model decrease of L: −2(gᵀδ + ½δᵀHδ), H undamped.
        let mut quad = 0.0;
        for p in 0..d {
            quad += delta[p] * crate::linalg::dot(&h[p * d..(p + 1) * d], &delta);
        }
        let pred = -2.0 * (crate::linalg::dot(&g, &delta) + 0.5 * quad);
        if lt < l {
            let rel = (l - lt) / l;
            pose = new_pose;
            *alpha = new_alpha;
            l = lt;
            mu = (mu / 3.0).max(1e-15);
            nu = 2.0;
            fresh = true;
            if rel <= options.relative_tolerance {
                converged = true;
                break;
            }
        } else {
            if pred <= options.relative_tolerance * l {
                converged = true;
                break;
            }
            mu *= nu;
            nu *= 2.0;
            if mu >= MAX_DAMPING {
                break;
            }
        }
    }
    Outcome {
        pose,
        objective: l,
        iterations,
        converged,
    }
}
