//! Procedural cat-like head meshes in dense correspondence: the source of the
//! project's own demo model (nothing here is derived from the CAFM release).
//!
//! Every head is the same [`Template`] (a subdivided icosphere: 642 vertices,
//! 1280 triangles, closed, counter-clockwise seen from outside) moved vertex by
//! vertex by smooth deformations whose strengths are the [`HeadParams`]: head
//! width, height and depth, cheek fullness, snout length, chin, eye spacing and
//! socket depth, ear size, splay and placement. Ears are cones pulled out of fixed
//! template regions, not separate meshes, so vertex `i` means the same point of
//! the head on every mesh (dense correspondence, paper §2.1).
//!
//! Frame (as CAFM): y up, the face looks towards +z, x to the viewer's right.
//! "Left" in landmark names is the viewer's (image) left, i.e. −x.

mod geometry;
mod head;
mod template;

pub use head::{HeadParams, head, heads};
pub use template::{CAT9_NAMES, Template};
