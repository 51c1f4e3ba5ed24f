//! Pictures of CAFM models and fits, drawn in software: no GPU, no window, no file system
//! (callers read and write the bytes; this crate decodes and encodes them).
//!
//! - [`Layer::draw_mesh`]: a z-buffered triangle rasteriser in fixed point (1/256 px) with the
//!   top-left fill rule, so two triangles sharing an edge never both draw one of its pixels
//!   and never leave a crack between them ([`scan_triangle`] is the bare scan converter).
//!   Back faces are culled; surfaces are Lambert-shaded under a head-on light from per-pixel
//!   interpolated vertex normals; an optional wireframe is drawn on the visible surface.
//!   [`Layer::composite_over`] blends the layer over a background with an opacity.
//! - 2D marks on an [`Image`]: [`fill_disc`], [`ring`], [`line()`] and [`draw_landmarks`]
//!   (input points as rings, fitted points as discs, the residual between them as a segment).
//! - Text: [`draw_text`] and [`draw_caption`] with an embedded DejaVu Sans Mono (its licence
//!   is `fonts/LICENSE-DejaVu.txt` beside the font).
//! - Textures: [`RgbaImage`] (bilinear sampling, RGBA PNG) and [`Layer::draw_textured`]
//!   (per-pixel texture coordinates, bilinear texture sampling); [`Photo::decode`] decodes a
//!   photo to texture from, saying what it found (greyscale, 16-bit, CMYK, EXIF rotation).
//! - Views of a model-frame mesh ([`View`], [`Framing`]) and [`render_mesh`] for one picture.
//!
//! Screen coordinates are image pixels (x right, y down, origin at the top-left corner of
//! the top-left pixel, pixel centres at `i + 0.5`) plus a depth z that grows towards the
//! viewer, as in `cafm-camera`'s posed frame (`f·R·X + t2d`, whose third coordinate is the
//! depth). Colours are 8-bit RGB without gamma: a Lambert-shaded pixel's value is
//! proportional to `cos θ`.
//!
//! ```
//! use cafm_render::{Image, Layer, MeshStyle, Rgb, ScreenMesh};
//! // One front-facing triangle: counter-clockwise as the picture is seen.
//! let vertices = [[2.0, 2.0, 0.0], [2.0, 30.0, 0.0], [30.0, 2.0, 0.0]];
//! let mut layer = Layer::new(32, 32);
//! layer.draw_mesh(&ScreenMesh { vertices: &vertices, triangles: &[[0, 1, 2]] }, &MeshStyle::default())?;
//! let mut picture = Image::new(32, 32, Rgb::BLACK)?;
//! layer.composite_over(&mut picture, 1.0);
//! assert_ne!(picture.pixel(5, 5), Rgb::BLACK);
//! let png = picture.encode_png()?;
//! assert_eq!(&png[1..4], b"PNG");
//! # Ok::<(), cafm_render::RenderError>(())
//! ```

mod draw;
mod error;
mod image;
mod photo;
mod raster;
mod rgba;
mod text;
mod textured;
mod view;

pub use crate::draw::{LandmarkStyle, draw_landmarks, fill_disc, line, ring};
pub use crate::error::RenderError;
pub use crate::image::{Image, MAX_PIXELS, Rgb};
pub use crate::photo::{Photo, PhotoNote};
pub use crate::raster::{Layer, MeshStyle, ScreenMesh, scan_triangle};
pub use crate::rgba::RgbaImage;
pub use crate::text::{draw_caption, draw_text, text_width};
pub use crate::textured::TexturedMesh;
pub use crate::view::{Framing, UvMesh, View, render_mesh, render_textured};
