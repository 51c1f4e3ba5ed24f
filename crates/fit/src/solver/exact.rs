//! `Method::Exact`'s minimiser: Newton's method on the pose by variable projection, each
//! trial pose costing one shape step, damped by [`Damping`].

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{backward, cholesky, forward1};
use crate::model_data::NP;
use crate::problem::{Mode, Problem};

use super::damping::{Damping, NEWTON_MU0, PIVOT_FLOOR};
use super::hessian::{linearize, newton_matrix, pose_gradient, scaled_gradient2};
use super::outcome::Outcome;
use super::shape::{Bufs, shape_step};

/// `Exact`'s minimiser: Newton's method on the pose by variable projection.
///
/// The shape enters eq. 8 linearly, so for a pose p the best shape α*(p) is Algorithm 1's
/// ridge step (b) and eq. 8 is a function of the six pose parameters alone (Golub–Pereyra).
/// Each iteration takes the exact Hessian of that reduced objective ([`newton_matrix`]:
/// the pose–α curvature that Gauss–Newton drops), damped Levenberg–Marquardt style
/// (`μ·diag(JpᵀJp)`, for the rare indefinite start), and evaluates a trial pose through one
/// shape step, whose factor the next linearisation reuses. Convergence is quadratic (a
/// joint Gauss–Newton or Levenberg–Marquardt over pose and α, which drops that curvature,
/// converges only linearly: the residuals of a real fit are pixels, not zero).
///
/// `b.coef` and `b.x` must hold α*(start.pose) and its shape, and `b.chol` the factor at
/// that pose, as Algorithm 1's last iterate leaves them (`fresh_start` false); otherwise
/// they are recomputed.
pub(crate) fn newton(
    p: &Problem,
    b: &mut Bufs,
    start: &Outcome,
    fresh_start: bool,
    max_iter: usize,
    rel_tol: f64,
    grad_tol: f64,
) -> Outcome {
    struct K<'a>(
        &'a Problem,
        &'a mut Bufs,
        &'a Outcome,
        bool,
        usize,
        f64,
        f64,
    );
    impl crate::dispatch::SingleKernel for K<'_> {
        type Output = Outcome;
        #[inline(always)]
        fn run<S: pulp::Simd>(self, simd: S) -> Outcome {
            let Self(p, b, start, fresh, max_iter, rel_tol, grad_tol) = self;
            // As in `paper`.
            match (p.n, p.mode) {
                (13, Mode::Dual) => {
                    newton_kernel::<13, S>(simd, p, b, start, fresh, max_iter, rel_tol, grad_tol)
                }
                (9, Mode::Dual) => {
                    newton_kernel::<9, S>(simd, p, b, start, fresh, max_iter, rel_tol, grad_tol)
                }
                _ => newton_kernel::<0, S>(simd, p, b, start, fresh, max_iter, rel_tol, grad_tol),
            }
        }
    }
    crate::dispatch::widest(
        b.isa,
        K(p, b, start, fresh_start, max_iter, rel_tol, grad_tol),
    )
}

/// [`newton`]'s body, compiled into the dispatched copy.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "newton's arguments, plus the instruction set"
)]
fn newton_kernel<const N: usize, S: pulp::Simd>(
    simd: S,
    p: &Problem,
    b: &mut Bufs,
    start: &Outcome,
    fresh_start: bool,
    max_iter: usize,
    rel_tol: f64,
    grad_tol: f64,
) -> Outcome {
    let mut pose = start.pose;
    let mut l = start.objective;
    if fresh_start {
        shape_step::<N, S>(simd, p, b, &pose);
        let mut x = std::mem::take(&mut b.x);
        l = p.objective_n::<N>(&pose, &b.coef, &mut x);
        b.x = x;
    }
    let mut damping = Damping::new(NEWTON_MU0);
    let mut fresh = true;
    let mut diag = [0.0; NP];
    let mut g = [0.0; NP];
    let mut h = [0.0; NP * NP];
    let mut iterations = 0;
    let mut converged = false;
    while iterations < max_iter {
        if fresh {
            linearize::<N>(p, b, &pose);
            (g, diag) = pose_gradient(b);
            let bound = grad_tol * grad_tol * l;
            if l <= 0.0 || scaled_gradient2::<N>(p, b, &pose, &g, &diag, bound) <= bound {
                converged = true;
                break;
            }
            h = newton_matrix::<N>(p, b, &pose, &g);
            fresh = false;
        }
        iterations += 1;
        let step = newton_step(&h, &g, &diag, damping.mu).map(|(dp, q)| (dp, l + q));
        // The Newton decrement: the model's whole remaining decrease.
        if let Some((_, pred)) = step
            && l - pred <= rel_tol * l
        {
            converged = true;
            break;
        }
        // (A `match`, not `Option::map`: a closure would be compiled outside the
        // dispatched copy, and this is half of the work.)
        let trial = match step {
            Some((dp, pred)) => {
                let new_pose = pose.step(&dp);
                std::mem::swap(&mut b.coef, &mut b.coeft);
                shape_step::<N, S>(simd, p, b, &new_pose);
                let mut xt = std::mem::take(&mut b.xt);
                let lt = p.objective_n::<N>(&new_pose, &b.coef, &mut xt);
                b.xt = xt;
                Some((new_pose, lt, pred))
            }
            None => None,
        };
        let accepted = match trial {
            Some((new_pose, lt, pred)) if lt < l => {
                std::mem::swap(&mut b.x, &mut b.xt);
                pose = new_pose;
                let done = damping.accept(l, lt, pred, rel_tol);
                l = lt;
                fresh = true;
                if done {
                    converged = true;
                    break;
                }
                true
            }
            Some(_) => {
                // Rejected: the coefficients at the current pose come back.
                std::mem::swap(&mut b.coef, &mut b.coeft);
                false
            }
            None => false,
        };
        if !accepted && !damping.reject() {
            break;
        }
    }
    Outcome {
        pose,
        objective: l,
        iterations,
        converged,
    }
}

/// The damped Newton step `δp = −(H + μ·diag)⁻¹·g` and the quadratic model's change
/// `2gᵀδp + δpᵀHδp` (of L, so twice that of ½L); None if the damped matrix is not
/// positive definite or δp is not finite.
fn newton_step(
    h: &[f64; NP * NP],
    g: &[f64; NP],
    diag: &[f64; NP],
    mu: f64,
) -> Option<([f64; NP], f64)> {
    let mut s = *h;
    let mut dp = [0.0; NP];
    for a in 0..NP {
        s[a * NP + a] += mu * diag[a] + PIVOT_FLOOR;
        dp[a] = -g[a];
    }
    if !cholesky(&mut s, NP) {
        return None;
    }
    forward1(&s, NP, &mut dp);
    backward(&s, NP, &mut dp);
    if dp.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // 2gᵀδ + δᵀHδ with the undamped H (upper triangle).
    let mut q = 0.0;
    for a in 0..NP {
        let mut hd = 0.0;
        for c in 0..NP {
            let (lo, hi) = if a <= c { (a, c) } else { (c, a) };
            hd += h[lo * NP + hi] * dp[c];
        }
        q += dp[a] * (2.0 * g[a] + hd);
    }
    Some((dp, q))
}
