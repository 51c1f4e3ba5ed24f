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
