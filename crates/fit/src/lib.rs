//! Fitting a morphable model to 2D landmarks (CAFM §2.3): minimise eq. 8,
//! `L(p) = Σᵢ wᵢ‖f·Pr·R·Xᵢ(α) + t2d − uᵢ‖² + λ Σⱼ (αⱼ/σⱼ)²`, `Xᵢ(α) = mᵢ + Bᵢα`,
//! over the weak-perspective camera (f, R, t2d) and the shape coefficients α, summing over
//! the present landmarks (`Some` point, weight > 0).
//!
//! [`Method::Paper`] is Algorithm 1 as published; [`Method::Exact`] (the default) reaches
//! a stationary point of eq. 8, which Algorithm 1 does not.
//!
//! # `Method::Paper` (Algorithm 1)
//! α = 0, then `iterations` times: (a) the Gold Standard affine camera
//! ([`cafm_affine::estimate`], weighted) from the current 3D landmarks `Xᵢ(α)` to `uᵢ`,
//! decomposed into f, the nearest *proper* rotation R and t; (b) with that camera fixed,
//! the ridge solve `min ‖Aα − b‖²_W + λ‖α/σ‖²`, `A = [f·R₁₂·Bᵢ]`, `bᵢ = uᵢ − t − f·R₁₂·mᵢ`.
//! The result is the last iterate. Differences from the released reference script:
//! - the reference decomposes the affine matrix face3d-style, so its "R" is not a rotation
//!   (|RᵀR − I| up to 0.6 on real data); here R is always proper (|RᵀR − I|, |det R − 1|
//!   at rounding level), which also makes the reported angles meaningful;
//! - the reference reshapes the basis with `PCA.reshape(-1, 3, 49)` (scrambling it) and
//!   subtracts 1 from the landmark indices; those are model/scheme issues handled by
//!   `cafm-model`: the fitter uses the correct per-landmark basis rows
//!   ([`cafm_model::LandmarkBasis`]) of whatever scheme it is given.
//!
//! Step (b) never inverts a matrix and never touches K inside the loop. With the rows
//! scaled by √wᵢ (so zero weights are simply absent), `Λ = λ·diag(1/σ²)` and
//! `G₀ = B·diag(σ²)·Bᵀ` precomputed per [`Fitter`] (3N × 3N), the solution is
//! `α = Λ⁻¹Ãᵀ(I + ÃΛ⁻¹Ãᵀ)⁻¹b̃`, whose 2n × 2n matrix has the 2 × 2 blocks
//! `(f²/λ)·√(wᵢwⱼ)·R₁₂·G₀ᵢⱼ·R₁₂ᵀ` (26 × 26 for 13 landmarks, one Cholesky). Every α
//! produced has the form `diag(σ²)·Bᵀ·c`, so the iterations carry the 3n-vector c:
//! `X = m + G₀c` and `λΣ(α/σ)² = λ·cᵀ(X − m)`; α itself is formed once at the end. When
//! 2n > K (many landmarks) the equivalent primal K × K system is solved instead.
//!
//! # `Method::Exact`
//! Newton's method by variable projection (Golub–Pereyra). α enters eq. 8 linearly, so for a
//! pose p = (R, f, t) the best shape α*(p) is exactly Algorithm 1's step (b), and eq. 8
//! becomes a function of the six pose parameters alone, `(ω, log f, t)` with
//! `R ← R·exp([ω]×)` ([`cafm_camera::Rotation::perturbed`], so R stays proper). Starting
//! from [`FitOptions::start_iterations`] Algorithm 1 steps (default one: its camera from the
//! mean shape and the ridge shape for it), each iteration takes the exact Hessian of that
//! reduced objective: the Gauss–Newton Schur complement `JpᵀPJp` (P through the same
//! 2n × 2n dual factor as step (b), or the K × K primal one) plus the pose–α and pose–pose
//! curvature of the residuals, which Gauss–Newton drops (without it a joint
//! Levenberg–Marquardt converges only linearly: the residuals of a real fit are pixels, not
//! zero). Steps are damped by `μ·diag(JpᵀJp)`, μ following Nielsen's gain-ratio rule with
//! Marquardt's factors of ten, for the starts whose first steps overshoot; a trial pose
//! costs one shape step, whose factor the next Hessian reuses. A step is accepted only if
//! L decreases, so `Exact`'s objective is never above its start's. It stops,
//! `converged = true`, when an accepted step decreases L by less than
//! `relative_tolerance·L` (or, once successive decreases shrink by a ratio ρ ≤ 0.1, when
//! the remaining decrease they extrapolate to, `rel·ρ/(1−ρ)`, is below a third of that),
//! when the Newton decrement (the model's whole predicted decrease) is below
//! `relative_tolerance·L`, or when the scaled gradient `(Σₖ gₖ²/Hₖₖ)^½` (H the
//! Gauss–Newton diagonal for pose, Λ for α) is below `gradient_tolerance·√L`;
//! `iterations` counts Algorithm 1 steps plus Newton trials. On the released model it
//! takes 4–6 trials from one Algorithm 1 step, and in the
//! tests it is never above `Paper`'s ten iterations (a property test over random models;
//! 0 of 5,000 synthetic sets and of the 224 CAT annotations), though a local method from
//! another start cannot promise that.
//! For `Paper`, which runs a fixed number of iterations and has no convergence test,
//! [`FitResult::convergence`] is [`Convergence::FixedIterations`]; its result is the last
//! iterate, or the best one when a later iteration fails (a degenerate camera, a
//! non-finite objective).
//!
//! λ: [`FitOptions::default`] leaves it unset, and a [`Fitter`] then uses the model's own
//! ([`FitOptions::model_lambda`]: the paper's 3000 for the CAFM release, 1 for models whose
//! σ is the data's spread); [`FitResult::lambda`] records the value used.
//!
//! # Uncertainty, robust losses, several photos
//! - [`Fitter::fit_with_uncertainty`] / [`Fitter::posterior`]: the Laplace posterior at the
//!   `Exact` optimum ([`Posterior`]): eq. 8 is `2σ_n²` times the negative log posterior of
//!   landmark noise σ_n² and the prior `αⱼ ~ N(0, σⱼ²σ_n²/λ)`, and the inverse Gauss–Newton
//!   Hessian over `(ω, log f, t, α)` (the minimiser's own parametrisation) is its
//!   covariance. σ_n is given or estimated with 2n − 6 degrees of freedom
//!   ([`LandmarkNoise`]). It gives α's and the camera's covariances, sd of f and the angles
//!   (delta method), and each vertex's 3 × 3 (model frame) and 2 × 2 (image) covariance.
//!   Plain fits never form it.
//! - [`FitOptions::loss`]: [`Loss::Huber`], [`Loss::Cauchy`] or [`Loss::GemanMcClure`] on
//!   each landmark's residual distance, minimised after the plain `Exact` fit by IRLS and a
//!   corrected Gauss–Newton polish to a stationary point of `Σ wᵢρ(eᵢ) + λΣ(αⱼ/σⱼ)²`
//!   ([`FitResult::loss_objective`]); the final per-landmark weights are
//!   [`FitResult::robust_weights`]. `Paper` refuses a robust loss.
//! - [`Fitter::fit_group`]: one α and a camera per image, eq. 8 summed over the images
//!   with λ once, by a block-arrow Levenberg–Marquardt (cameras eliminated onto the α
//!   block); a group of one is [`Fitter::fit_with`] ([`GroupFit`]). Its Laplace posterior,
//!   [`Fitter::group_posterior`] ([`GroupPosterior`]), inverts the block-arrow Hessian by
//!   the same elimination: the shared α's covariance and, per image, a [`Posterior`] of
//!   that camera and α.
//!
//! # Speed: lanes and instruction sets
//! [`Fitter::fit_many`] fits rows that share a landmark mask eight at a time, one per
//! SIMD lane (`Exact` refilling a lane as soon as its row ends), and single fits run in a
//! copy compiled for the widest [`InstructionSet`] the CPU has; neither fuses a multiply
//! and an add, so lanes, single fits and every set give the same bits
//! ([`BatchWorkspace::with_instruction_set`] and [`FitWorkspace::with_instruction_set`]
//! force a set, for tests and benches). The kernels are also compiled for 13 landmarks
//! (cafm13 with every point present) and, most of them, for 9 (cat9) as constants, which
//! removes loop bookkeeping and changes no bit. Their hot loops are written on the
//! instruction set's own vectors (pulp's `f64x4` under AVX2), which the compiler's
//! auto-vectorisers leave as they are.
//!
//! Reported values are recomputed from α and the camera: `objective` is eq. 8,
//! `residuals` is `projected − observed` for every observed landmark (weight 0 included),
//! `rmse` is their root mean square (unweighted) over the observed landmarks.

mod dense;
mod dispatch;
mod error;
mod fitter;
mod group;
mod landmarks;
mod lanes;
mod linalg;
mod loss;
mod model_data;
mod options;
mod posterior;
mod problem;
mod result;
mod robust;
mod scale;
mod solver;
mod swap;
mod uncertainty;

pub use dispatch::InstructionSet;
pub use error::{FitError, GroupFailure, LandmarkProblem, OptionProblem};
pub use fitter::BatchWorkspace;
pub use fitter::{
    FitWorkspace, Fitter, MIN_LANDMARKS, START_GAIN, START_TURN_DEGREES, turned_starts,
};
pub use group::GroupFit;
pub use landmarks::Landmarks;
pub use loss::{DEFAULT_GEMAN_MCCLURE_SCALE, DEFAULT_LOSS_SCALE, Loss, LossKind};
pub use options::{
    DATA_SPREAD_LAMBDA, FitOptions, MAX_LAMBDA, MIN_LAMBDA, Method, PAPER_LAMBDA, check_lambda,
};
pub use posterior::{CameraSd, Covariance, LandmarkNoise, NoiseSource, Posterior};
pub use result::{Convergence, FitResult};
pub use scale::{MIN_NOISE_DOF, NoiseEstimate};
pub use swap::{SWAP_RATIO, SwapCheck, SwapFit};
pub use uncertainty::GroupPosterior;
