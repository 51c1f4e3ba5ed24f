//! A scheme and the fitter prepared for it, shared by every fit of that scheme.

use cafm::fit::Fitter;
use cafm::model::LandmarkScheme;

/// A scheme and the fitter prepared for it (its landmark basis and `G₀`), built once per
/// scheme and model and shared by every later fit.
pub struct Prepared {
    /// The landmark scheme.
    pub scheme: LandmarkScheme,
    /// The fitter for it.
    pub fitter: Fitter,
}
