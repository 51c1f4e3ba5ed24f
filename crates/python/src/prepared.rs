//! A scheme and the fitter prepared for it, shared by every fit of that scheme.

use std::sync::Arc;

use cafm::fit::Fitter;
use cafm::model::LandmarkScheme;

use crate::texture::TextureCache;

/// A scheme and the fitter prepared for it (its landmark basis and `G₀`), built once per
/// scheme and model and shared by every later fit.
pub struct Prepared {
    /// The landmark scheme.
    pub scheme: LandmarkScheme,
    /// The fitter for it.
    pub fitter: Fitter,
    /// The model's UV atlas and texture layouts (one per model, shared by its schemes).
    pub textures: Arc<TextureCache>,
}
