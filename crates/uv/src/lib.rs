//! The UV atlas of a CAFM model: one texture layout per model, shared by every texture of
//! that model, so textures of one model can be compared, averaged and painted texel by
//! texel.
//!
//! [`UvAtlas::unwrap`] flattens the model's **mean shape** with [uvunwrap] (chart
//! segmentation by normal cones, Least Squares Conformal Maps refined by as-rigid-as-possible
//! iterations, shape packing). Chart boundaries are seams: a vertex on a seam is split into
//! one atlas vertex per chart ([`UvAtlas::source`] names the model vertex each copies), while
//! the triangles stay the model's triangles, the same count in the same order
//! ([`UvAtlas::triangles`] indexes the atlas vertices).
//!
//! **Where the atlas lives.** It is not stored in the `.cafm` file (the released model has
//! none either): it is computed from the mean shape when first asked for, and callers keep
//! it in memory for the model's life (`cafm-dataset` computes it once per run, the Python
//! `Model.uv` once per model object). It is a pure function of the mean shape's positions
//! (rounded to `f32`) and triangles: uvunwrap is used without its `direct-solver` feature,
//! so its output depends only on IEEE-754 arithmetic, the same bits for any thread count
//! and on every platform (`tests/atlas.rs` checks 1 and 2 threads bit for bit).
//!
//! **Coordinates.** `uv = [u, v]` in `[0, 1]²`, `(0, 0)` the top-left corner of the
//! texture image, `v` growing downwards: glTF's convention (`TEXCOORD_0`); OBJ's `vt` is
//! `(u, 1 − v)`. The packed page is made square (the shorter side is padded), so a square
//! texture of any size holds it; charts are at least `2·PADDING` texels of a
//! [`LAYOUT_SIZE`] texture apart, room for dilating each chart by a few texels.
//!
//! **Quality.** [`UvAtlas::stretch`] gives the area-weighted L² and worst L∞ stretch of
//! Sander et al. 2001 (1 is an isometry up to one global scale).

mod atlas;
mod error;
mod stretch;

pub use crate::atlas::{LAYOUT_SIZE, PADDING, UvAtlas};
pub use crate::error::UvError;
pub use crate::stretch::Stretch;
