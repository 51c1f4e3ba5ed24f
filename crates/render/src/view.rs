//! Orthographic views of a model-frame mesh (y up, face towards +z) and framing in a picture.

use crate::error::RenderError;
use crate::image::{Image, Rgb};
use crate::raster::{Layer, MeshStyle, ScreenMesh};

/// A direction to look at a model-frame mesh from (orthographic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum View {
    /// From +z: the face looks at the viewer.
    Front,
    /// From the face's left (+x seen): the profile, the face looking to the picture's right
    /// (yaw 90°).
    Side,
    /// From +y: the top of the head, the face towards the bottom of the picture (pitch 90°).
    Top,
    /// Yaw 35°, pitch 15°: turned to the picture's right and seen slightly from above.
    ThreeQuarter,
}

impl View {
    /// The view named `front`, `side`, `top` or `three-quarter`.
    pub fn from_name(name: &str) -> Option<View> {
        Some(match name {
            "front" => View::Front,
            "side" => View::Side,
            "top" => View::Top,
            "three-quarter" => View::ThreeQuarter,
            _ => return None,
        })
    }

    /// The view's name, as [`View::from_name`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
            View::ThreeQuarter => "three-quarter",
        }
    }

    /// The rotation (rows) from the model frame to the view frame, `Ry(yaw)·Rx(pitch)`.
    pub fn rotation(self) -> [[f64; 3]; 3] {
        let (yaw, pitch) = match self {
            View::Front => (0.0, 0.0),
            View::Side => (90.0, 0.0),
            View::Top => (0.0, 90.0),
            View::ThreeQuarter => (35.0, 15.0),
        };
        let (sy, cy) = f64::sin_cos(f64::to_radians(yaw));
        let (sp, cp) = f64::sin_cos(f64::to_radians(pitch));
        // Ry(yaw) · Rx(pitch)
        [
            [cy, sy * sp, sy * cp],
            [0.0, cp, -sp],
            [-sy, cy * sp, cy * cp],
        ]
    }

    /// `p` in the view frame (y up, depth towards the viewer).
    pub fn apply(self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotation();
        [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
    }
}

/// Maps view-frame points (y up) to pixels of a picture: a uniform scale and a centring, so
/// several shapes framed with one `Framing` are drawn at the same scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    /// Pixels per model unit.
    pub scale: f64,
    /// The view-frame `(x, y)` drawn at the picture's centre.
    pub center: [f64; 2],
    /// Picture width in pixels.
    pub width: u32,
    /// Picture height in pixels.
    pub height: u32,
}

impl Framing {
    /// The framing that fits the `(x, y)` extent of `points` (view frame) into a
    /// `width × height` picture with `margin` (a fraction of each side, e.g. 0.05) to spare.
    /// With no finite points it frames the unit square.
    pub fn fit(points: &[[f64; 3]], width: u32, height: u32, margin: f64) -> Framing {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if lo[0] > hi[0] {
            lo = [-1.0; 2];
            hi = [1.0; 2];
        }
        let span = [(hi[0] - lo[0]).max(1e-12), (hi[1] - lo[1]).max(1e-12)];
        let m = (1.0 - 2.0 * margin).clamp(0.05, 1.0);
        let scale = (m * width as f64 / span[0]).min(m * height as f64 / span[1]);
        Framing {
            scale,
            center: [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0],
            width,
            height,
        }
    }

    /// A view-frame point in screen coordinates `[x_pixel, y_pixel, depth]` (y down).
    pub fn to_screen(&self, p: [f64; 3]) -> [f64; 3] {
        [
            self.width as f64 / 2.0 + self.scale * (p[0] - self.center[0]),
            self.height as f64 / 2.0 - self.scale * (p[1] - self.center[1]),
            self.scale * p[2],
        ]
    }
}

/// One picture of a model-frame mesh seen from `view`, fitted into `width × height` with a
/// 5 % margin, shaded with `style` over `background`.
pub fn render_mesh(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    view: View,
    width: u32,
    height: u32,
    style: &MeshStyle,
    background: Rgb,
) -> Result<Image, RenderError> {
    let mut img = Image::new(width, height, background)?;
    let screen = framed(positions, view, width, height);
    let mut layer = Layer::new(width, height);
    layer.draw_mesh(
        &ScreenMesh {
            vertices: &screen,
            triangles,
        },
        style,
    )?;
    layer.composite_over(&mut img, 1.0);
    Ok(img)
}

/// A model-frame mesh with one texture coordinate per vertex and its texture, for
/// [`render_textured`].
#[derive(Debug, Clone, Copy)]
pub struct UvMesh<'a> {
    /// Vertex positions, model frame.
    pub positions: &'a [[f64; 3]],
    /// Triangles over the vertices.
    pub triangles: &'a [[u32; 3]],
    /// One texture coordinate per vertex (`(0, 0)` the texture's top-left, v down).
    pub uv: &'a [[f32; 2]],
    /// The texture.
    pub texture: &'a crate::RgbaImage,
}

/// [`render_mesh`] with the texture's colour as the albedo ([`Layer::draw_textured`]).
/// `size` is `[width, height]` in pixels.
pub fn render_textured(
    mesh: &UvMesh<'_>,
    view: View,
    size: [u32; 2],
    style: &MeshStyle,
    background: Rgb,
) -> Result<Image, RenderError> {
    let [width, height] = size;
    let mut img = Image::new(width, height, background)?;
    let screen = framed(mesh.positions, view, width, height);
    let mut layer = Layer::new(width, height);
    layer.draw_textured(
        &crate::TexturedMesh {
            mesh: ScreenMesh {
                vertices: &screen,
                triangles: mesh.triangles,
            },
            uv: mesh.uv,
            texture: mesh.texture,
        },
        style,
    )?;
    layer.composite_over(&mut img, 1.0);
    Ok(img)
}

/// Model-frame positions seen from `view` in screen coordinates, fitted into
/// `width × height` with a 5 % margin.
fn framed(positions: &[[f64; 3]], view: View, width: u32, height: u32) -> Vec<[f64; 3]> {
    let viewed: Vec<[f64; 3]> = positions.iter().map(|&p| view.apply(p)).collect();
    let framing = Framing::fit(&viewed, width, height, 0.05);
    viewed.iter().map(|&p| framing.to_screen(p)).collect()
}
