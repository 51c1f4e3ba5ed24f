//! Seen texels of one or several photos, blended per texel; the finished texture.

use crate::error::TextureError;
use crate::extract::{PhotoView, ViewStats, extract};
use crate::fill::{Texture, fill};
use crate::layout::Layout;

/// The power of the per-photo weight in the blend: colour `= Σ wᵢᴾ·cᵢ / Σ wᵢᴾ`. A photo at
/// half another's weight contributes 2⁻⁸ of it, so a texel seen well in one photo keeps
/// that photo's colour.
pub const BLEND_POWER: i32 = 8;

/// The running blend of the photos added so far: per texel `Σ wᴾ·c`, `Σ wᴾ` and the best
/// weight.
#[derive(Debug, Clone)]
pub struct Accumulator {
    size: u32,
    sum: Vec<[f32; 3]>,
    weight: Vec<f32>,
    best: Vec<f32>,
}

impl Accumulator {
    /// An empty blend for this layout (every texel unseen).
    pub fn new(layout: &Layout) -> Accumulator {
        let n = layout.size() as usize * layout.size() as usize;
        Accumulator {
            size: layout.size(),
            sum: vec![[0.0; 3]; n],
            weight: vec![0.0; n],
            best: vec![0.0; n],
        }
    }

    /// Adds one fitted photo's seen texels.
    pub fn add(
        &mut self,
        layout: &Layout,
        view: &PhotoView<'_>,
    ) -> Result<ViewStats, TextureError> {
        debug_assert_eq!(layout.size(), self.size);
        extract(layout, view, |i, c, w| {
            let wp = (w as f32).powi(BLEND_POWER).max(f32::MIN_POSITIVE);
            for (s, c) in self.sum[i].iter_mut().zip(c) {
                *s += wp * c as f32;
            }
            self.weight[i] += wp;
            self.best[i] = self.best[i].max(w as f32);
        })
    }

    /// The blended colour of texel `i`, if any photo saw it.
    pub fn colour(&self, i: usize) -> Option<[f32; 3]> {
        let w = self.weight[i];
        (w > 0.0).then(|| self.sum[i].map(|s| s / w))
    }

    /// The best weight any photo gave texel `i` (0 when unseen).
    pub fn best_weight(&self, i: usize) -> f32 {
        self.best[i]
    }

    /// The texture: seen texels, then the mirror fill, pull-push and chart dilation.
    pub fn finish(&self, layout: &Layout) -> Result<Texture, TextureError> {
        fill(layout, |i| self.colour(i))
    }
}
