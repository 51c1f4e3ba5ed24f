//! What a minimiser run returns: the camera it reached, eq. 8 there, and how it ended
//! (the coefficients stay in the buffers).

use crate::model_data::Pose;

/// Result of a minimiser run (the coefficients stay in `Bufs::coef`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outcome {
    pub pose: Pose,
    pub objective: f64,
    pub iterations: usize,
    pub converged: bool,
}
