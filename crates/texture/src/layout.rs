//! A model's atlas prepared at one texture size: made once, shared by every texture.

use cafm_uv::{LAYOUT_SIZE, PADDING, UvAtlas};

use crate::error::TextureError;
use crate::mirror::mirror_texels;
use crate::rings::Rings;
use crate::texels::TexelMap;

/// The smallest texture side made.
pub const MIN_TEXTURE_SIZE: u32 = 64;
/// The largest texture side made (8192² texels, the rasteriser's picture limit).
pub const MAX_TEXTURE_SIZE: u32 = 8192;

/// An atlas at one texture size: the texel map, each texel's mirror, the dilation width and
/// its rings. Everything here depends on the model and the size only, never on a photo.
#[derive(Debug, Clone)]
pub struct Layout {
    atlas: UvAtlas,
    vertex_count: usize,
    texels: TexelMap,
    mirror: Vec<u32>,
    dilation: u32,
    rings: Rings,
}

impl Layout {
    /// Prepares `atlas` (made from `mean`, the model's mean shape) at `size × size` texels.
    pub fn new(atlas: &UvAtlas, mean: &[[f64; 3]], size: u32) -> Result<Layout, TextureError> {
        if !(MIN_TEXTURE_SIZE..=MAX_TEXTURE_SIZE).contains(&size) {
            return Err(TextureError::Size {
                size,
                min: MIN_TEXTURE_SIZE,
                max: MAX_TEXTURE_SIZE,
            });
        }
        let expected = atlas
            .source
            .iter()
            .map(|&s| s as usize + 1)
            .max()
            .unwrap_or(0);
        if mean.len() < expected {
            return Err(TextureError::VertexCount {
                got: mean.len(),
                expected,
            });
        }
        if !mean.iter().flatten().all(|c| c.is_finite()) {
            return Err(TextureError::NonFinite);
        }
        let texels = TexelMap::new(atlas, size);
        let mirror = mirror_texels(atlas, &texels, mean);
        // Half the space between charts, so two dilated charts never meet.
        let dilation = (PADDING * size / LAYOUT_SIZE).max(1);
        let rings = Rings::new(size as usize, dilation, |i| texels.inside(i));
        Ok(Layout {
            atlas: atlas.clone(),
            vertex_count: mean.len(),
            texels,
            mirror,
            dilation,
            rings,
        })
    }

    /// The texture's side in texels.
    pub fn size(&self) -> u32 {
        self.texels.size()
    }

    /// The atlas.
    pub fn atlas(&self) -> &UvAtlas {
        &self.atlas
    }

    /// The model's vertex count.
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Which surface point each texel shows.
    pub fn texels(&self) -> &TexelMap {
        &self.texels
    }

    /// The texel of each texel's left–right mirror on the mean shape (`u32::MAX` for none).
    pub fn mirror(&self) -> &[u32] {
        &self.mirror
    }

    /// How many texels each chart is dilated by.
    pub fn dilation(&self) -> u32 {
        self.dilation
    }

    /// The dilation's rings.
    pub(crate) fn rings(&self) -> &Rings {
        &self.rings
    }

    /// Bytes a layout of this size holds (texel map, texels by triangle, mirror and the
    /// dilation rings: 28 per texel, the rings' share bounded generously).
    pub fn bytes(size: u32) -> u64 {
        28 * u64::from(size) * u64::from(size)
    }

    /// Bytes one texture in the making holds (accumulator, fill pyramid and the RGBA
    /// picture, 48 per texel): what each worker needs besides the photo.
    pub fn bytes_per_texture(size: u32) -> u64 {
        48 * u64::from(size) * u64::from(size)
    }
}
