//! A procedural texture painted in the atlas: a known colour for every surface point, for
//! synthetic truth tests and the README's demo picture.

use cafm_camera::WeakPerspective;
use cafm_render::{Image, Layer, MeshStyle, Rgb, RgbaImage, ScreenMesh, TexturedMesh};

use crate::error::TextureError;
use crate::layout::Layout;

/// Paints the atlas from the mean shape's surface (every chart texel, dilated margin
/// included): smooth bands of colour that change over a fifth of the head (wavelength ≈
/// `extent / 5` along x, y and z with different phases), a darker stripe pattern and a
/// pale muzzle towards +z. Alpha is 255 in the charts and the margin, 0 elsewhere. The
/// colour is a function of the 3D point, so the same point painted in two charts (a seam)
/// has the same colour on both sides.
pub fn paint_procedural(layout: &Layout, mean: &[[f64; 3]]) -> Result<RgbaImage, TextureError> {
    let size = layout.size() as usize;
    let atlas = layout.atlas();
    let texels = layout.texels();
    let (lo, hi) = mean
        .iter()
        .fold(([f64::MAX; 3], [f64::MIN; 3]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        });
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max).max(1e-12);
    let k = 2.0 * std::f64::consts::PI * 5.0 / extent;
    let mut image = RgbaImage::new(size as u32, size as u32, [0; 4])?;
    let pixels = image.pixels_mut();
    for (i, px) in pixels.iter_mut().enumerate() {
        if let Some(p) = texels.interpolate(atlas, i, mean) {
            *px = colour_at(p, k, lo, hi);
        }
    }
    // The margin: nearest chart colour, so bilinear sampling at seams stays on the pattern.
    for _ in 0..layout.dilation() {
        let snapshot = image.pixels().to_vec();
        let pixels = image.pixels_mut();
        for y in 0..size {
            for x in 0..size {
                let i = y * size + x;
                if snapshot[i][3] != 0 {
                    continue;
                }
                for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx >= 0 && ny >= 0 && (nx as usize) < size && (ny as usize) < size {
                        let j = ny as usize * size + nx as usize;
                        if snapshot[j][3] != 0 {
                            pixels[i] = snapshot[j];
                            break;
                        }
                    }
                }
            }
        }
    }
    Ok(image)
}

fn colour_at(p: [f64; 3], k: f64, lo: [f64; 3], hi: [f64; 3]) -> [u8; 4] {
    let band = |a: f64| 0.5 + 0.5 * a.sin();
    let r = band(k * p[0] + 0.3 * k * p[2]);
    let g = band(k * p[1] + 1.7);
    let b = band(k * 0.8 * p[2] + 0.5 * k * p[0] + 3.1);
    // A stripe across the top of the head, darker.
    let stripe = 0.75 + 0.25 * band(1.5 * k * p[0]);
    // A pale muzzle towards the front.
    let front = ((p[2] - lo[2]) / (hi[2] - lo[2]).max(1e-12)).clamp(0.0, 1.0);
    let pale = front.powi(4);
    let mix = |c: f64| {
        let v = (40.0 + 190.0 * c) * stripe;
        v * (1.0 - pale) + 235.0 * pale
    };
    [mix(r) as u8, mix(g) as u8, mix(b) as u8, 255]
}

/// A synthetic photo of a painted head: `shape` (one position per model vertex) posed by
/// `camera` (eq. 3, y-up frame, `y_pixel = H − y`) and drawn unlit with `painted` (a texture
/// in the layout's atlas) into a `size[0] × size[1]` picture over `background`, so that
/// every pixel of the head has exactly the painted colour of the surface point it shows.
pub fn photograph(
    layout: &Layout,
    shape: &[[f64; 3]],
    camera: &WeakPerspective,
    painted: &RgbaImage,
    size: [u32; 2],
    background: Rgb,
) -> Result<Image, TextureError> {
    let atlas = layout.atlas();
    if shape.len() != layout.vertex_count() {
        return Err(TextureError::VertexCount {
            got: shape.len(),
            expected: layout.vertex_count(),
        });
    }
    let h = f64::from(size[1]);
    let screen: Vec<[f64; 3]> = atlas
        .split(shape)
        .iter()
        .map(|&p| {
            let q = camera.posed(p);
            [q[0], h - q[1], q[2]]
        })
        .collect();
    let mut layer = Layer::new(size[0], size[1]);
    layer.draw_textured(
        &TexturedMesh {
            mesh: ScreenMesh {
                vertices: &screen,
                triangles: &atlas.triangles,
            },
            uv: &atlas.uv,
            texture: painted,
        },
        &MeshStyle {
            ambient: 1.0,
            ..MeshStyle::default()
        },
    )?;
    let mut img = Image::new(size[0], size[1], background)?;
    layer.composite_over(&mut img, 1.0);
    Ok(img)
}
