//! Textures of fitted heads, in a model's UV atlas (`cafm-uv`), from photos: pure, no file
//! system (callers decode the photo, `cafm-render`'s [`Photo`](cafm_render::Photo), and write
//! the PNG).
//!
//! 1. [`Layout::new`] prepares a model's atlas at one texture size, once: for every texel
//!    the triangle and barycentric weights of its surface point ([`TexelMap`]), and the
//!    texel of its left–right mirror on the mean shape.
//! 2. [`Accumulator::add`] takes one fitted photo ([`PhotoView`]: the fitted shape, its
//!    weak-perspective camera, the photo). Each texel's surface point is posed and projected
//!    with the camera; it is **seen** when its interpolated normal faces the camera and it
//!    passes the z-buffer test of the posed mesh (drawn with `cafm-render`'s rasteriser at
//!    the photo's resolution). Its colour is the photo sampled **bilinearly on the stored,
//!    sRGB-encoded values** (no linearisation: the texture is in the photo's own encoding,
//!    as glTF's `baseColorTexture` expects sRGB). It is weighted by
//!    `w = cos θ · min(1, d)`, `θ` the angle between normal and view, `d` the sampling
//!    density (photo pixels per texel of its triangle).
//! 3. Several photos of one head are blended per texel with weights `w⁸`
//!    ([`BLEND_POWER`]): a texel seen squarely in one photo keeps that photo's colour (a view
//!    at half its weight contributes `2⁻⁸`), rather than the mean of a good and a grazing
//!    view. One photo is the same sum with one term.
//! 4. [`Accumulator::finish`] fills the rest: a texel not seen takes its mirror texel's
//!    colour where that was seen; the remaining chart texels are filled by pull-push
//!    (Gortler et al. 1996: a pyramid of weighted averages, pulled down and pushed back up
//!    with bilinear interpolation), and each chart is dilated by [`Layout::dilation`] texels
//!    so that bilinear sampling and mipmaps at a seam never see the empty space.
//!
//! **Alpha** says where a colour came from: [`SEEN`] 255, [`MIRRORED`] 192, [`FILLED`] 128
//! (pull-push inside a chart), [`DILATED`] 64 (the margin around the charts), [`EMPTY`] 0
//! (no information: atlas space between charts, or a head no photo saw, which is a
//! neutral grey). Even empty texels hold the pull-push colour, not black.

mod accumulate;
mod error;
mod extract;
mod fill;
mod layout;
mod mirror;
mod paint;
mod rings;
mod texels;

pub use crate::accumulate::{Accumulator, BLEND_POWER};
pub use crate::error::TextureError;
pub use crate::extract::{PhotoView, ViewStats};
pub use crate::fill::{DILATED, EMPTY, FILLED, MIRRORED, SEEN, Texture, TextureStats};
pub use crate::layout::{Layout, MAX_TEXTURE_SIZE, MIN_TEXTURE_SIZE};
pub use crate::paint::{paint_procedural, photograph};
pub use crate::texels::TexelMap;
