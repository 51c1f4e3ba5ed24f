//! The options of an evaluation.

use cafm_fit::FitOptions;
use cafm_model::LandmarkNoise;

use super::normaliser::Normaliser;

/// Options of an evaluation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvalOptions {
    /// Fitting options (method, λ, …) of every leave-one-out fit.
    pub fit: FitOptions,
    /// The size errors are divided by.
    pub normaliser: Normaliser,
    /// Per-landmark noise: landmark j gets fit weight `1/σⱼ²` (see [`LandmarkNoise`]).
    pub noise: Option<LandmarkNoise>,
    /// Worker threads (`None`: the current rayon pool).
    pub threads: Option<usize>,
}
