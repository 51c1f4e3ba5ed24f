//! Textured meshes: per-pixel texture coordinates interpolated across each triangle (exact
//! for the weak-perspective and orthographic views this crate draws, which have no
//! perspective division) and the texture sampled bilinearly.

use crate::error::RenderError;
use crate::raster::{Layer, MeshStyle, ScreenMesh, check_mesh};
use crate::rgba::RgbaImage;

/// A screen-space mesh with one texture coordinate per vertex (`[u, v]`, `(0, 0)` the
/// texture's top-left corner, glTF's convention) and its texture.
#[derive(Debug, Clone, Copy)]
pub struct TexturedMesh<'a> {
    /// The mesh in screen coordinates (see [`ScreenMesh`]).
    pub mesh: ScreenMesh<'a>,
    /// One texture coordinate per vertex of `mesh`.
    pub uv: &'a [[f32; 2]],
    /// The texture (its alpha is ignored: the surface is opaque).
    pub texture: &'a RgbaImage,
}

impl Layer {
    /// Draws a textured mesh with the z-buffer, as [`Layer::draw_mesh`] does, the texture's
    /// colour taking the albedo's place: `texture · (ambient + (1 − ambient)·max(0, n·l))`,
    /// so `ambient = 1` draws the texture unlit, its colours exactly (what a synthetic photo
    /// of a painted head needs). The wireframe option is ignored.
    pub fn draw_textured(
        &mut self,
        textured: &TexturedMesh<'_>,
        style: &MeshStyle,
    ) -> Result<(), RenderError> {
        let mesh = &textured.mesh;
        check_mesh(mesh)?;
        if textured.uv.len() != mesh.vertices.len() {
            return Err(RenderError::UvCount {
                uv: textured.uv.len(),
                vertices: mesh.vertices.len(),
            });
        }
        // The wireframe's triangles are not kept: the option is ignored here.
        self.fill_mesh(mesh, style, |t, b, shade| {
            let uv = t.map(|i| textured.uv[i as usize].map(f64::from));
            let p = [
                b[0] * uv[0][0] + b[1] * uv[1][0] + b[2] * uv[2][0],
                b[0] * uv[0][1] + b[1] * uv[1][1] + b[2] * uv[2][1],
            ];
            let c = textured.texture.sample(p);
            crate::Rgb(c.map(|a| (a * shade + 0.5).clamp(0.0, 255.0) as u8))
        });
        Ok(())
    }
}
