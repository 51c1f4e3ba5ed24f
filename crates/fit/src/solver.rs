//! The minimisers of eq. 8 on a gathered [`Problem`](crate::problem::Problem): Algorithm 1
//! ([`paper()`]) and `Exact`'s Newton steps on the pose with α eliminated ([`newton`],
//! which the robust losses' reweighting also runs).
//!
//! Both share one linear-algebra core, the shape block with the camera fixed:
//! `Ja = [√wᵢ·f·R₁₂·Bᵢ]` (2n × K) and `Λ = λ·diag(1/σ²)`. Its inverse is never formed:
//!
//! - dual (2n ≤ K): `P = (I + Ja·Λ⁻¹·Jaᵀ)⁻¹` via a Cholesky of the 2n × 2n matrix `I + M`,
//!   `Mᵢⱼ = (f²/λ)·√(wᵢwⱼ)·R₁₂·G₀ᵢⱼ·R₁₂ᵀ` (2 × 2 blocks);
//! - primal: `H = JaᵀJa + Λ` (K × K), `P = I − Ja·H⁻¹·Jaᵀ` (Woodbury: the same P).
//!
//! Algorithm 1's shape step (b) is `α = Λ⁻¹Jaᵀ·P·b̃` (dual) = `H⁻¹Jaᵀb̃` (primal); the
//! Newton matrix of the pose is `JpᵀPJp` plus the residual curvature
//! ([`hessian::newton_matrix`]).
//!
//! The submodules, leaves first: `outcome` (what a run returns), `damping` (`Exact`'s μ
//! and its stopping test), `shape` (step (b) and the buffers), `paper` (Algorithm 1),
//! `hessian` (`Exact`'s Newton system) and `exact` (its loop).

mod damping;
mod exact;
mod hessian;
mod outcome;
mod paper;
mod shape;

pub(crate) use damping::{Damping, MAX_DAMPING, NEWTON_MU0, PIVOT_FLOOR};
pub(crate) use exact::newton;
pub(crate) use outcome::Outcome;
pub(crate) use paper::paper;
pub(crate) use shape::Bufs;

/// `Exact` after Algorithm 1's `a1` start iterations ([`paper()`]'s `(last, best)`): Newton
/// from the best iterate (its coefficients copied from `b.coefb`), reusing the buffers'
/// shape and factor when the run went the full count and ended on its best. Iterations
/// count both stages.
pub(crate) fn exact_after(
    p: &crate::problem::Problem,
    b: &mut Bufs,
    (last, best): (Outcome, Outcome),
    a1: usize,
    options: &crate::options::FitOptions,
) -> Outcome {
    let held = best.iterations == a1 && last.iterations == a1;
    b.coef.copy_from_slice(&b.coefb);
    let mut o = newton(
        p,
        b,
        &best,
        !held,
        options.max_refinement_iterations,
        options.relative_tolerance,
        options.gradient_tolerance,
    );
    o.iterations += best.iterations;
    o
}
