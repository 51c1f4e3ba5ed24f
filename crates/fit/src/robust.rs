//! Iteratively reweighted least squares for the robust losses ([`crate::Loss`]), run
//! after the plain `Exact` fit: each round freezes the weights `wᵢ·ρ'(eᵢ)/(2eᵢ)` at the
//! current residual distances and runs the Levenberg–Marquardt refinement on that
//! weighted eq. 8. At a fixed point (weights unchanged) the weighted problem's gradient
//! is the robust objective's, so the refinement's stationary point is the robust one.

use crate::Loss;
use crate::problem::Problem;
use crate::solver::{self, Bufs, Outcome};

/// Most IRLS rounds.
const MAX_ROUNDS: usize = 200;
/// Rounds stop once no weight changes by more than this (weights are in (0, 1]; a change
/// of 1e-10 moves the gradient far less than the refinement's own tolerance).
const WEIGHT_TOL: f64 = 1e-10;

/// Runs IRLS from `start` (coefficients in `b.coef`), with `p`'s weights the landmark
/// weights; leaves them scaled by the final robust weights. Returns the outcome
/// (iterations summed over the rounds, converged if the weights settled and the last
/// refinement converged).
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
    let mut prev = vec![1.0; p.n];
    let mut o = start;
    let mut iterations = start.iterations;
    let mut x = std::mem::take(&mut b.x);
    for round in 0..MAX_ROUNDS {
        p.shape(&b.coef, &mut x);
        let r = &o.pose.r;
        let mut change = 0.0f64;
        for i in 0..p.n {
            let xi = x[i];
            let mut e2 = 0.0;
            for k in 0..2 {
                let q = o.pose.f * (r[k][0] * xi[0] + r[k][1] * xi[1] + r[k][2] * xi[2])
                    + o.pose.t[k]
                    - p.u[i][k];
                e2 += q * q;
            }
            let w = loss.weight(e2.sqrt());
            change = change.max((w - prev[i]).abs());
            prev[i] = w;
            p.w[i] = base[i] * w;
            p.sw[i] = p.w[i].sqrt();
        }
        // Never settled before one weighted refinement.
        if round > 0 && change <= WEIGHT_TOL {
            b.x = x;
            return Outcome {
                iterations,
                converged: o.converged,
                ..o
            };
        }
        b.x = std::mem::take(&mut x);
        o = solver::refine(p, b, &o, max_iter, rel_tol, grad_tol);
        iterations += o.iterations;
        x = std::mem::take(&mut b.x);
    }
    b.x = x;
    Outcome {
        iterations,
        converged: false,
        ..o
    }
}
