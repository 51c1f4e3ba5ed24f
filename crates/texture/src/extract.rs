//! One fitted photo's texels: projection, visibility, bilinear sampling, weight.

use cafm_camera::WeakPerspective;
use cafm_render::{Image, Layer, MeshStyle, ScreenMesh};

use crate::error::TextureError;
use crate::layout::Layout;

/// Texels facing the camera at a smaller cosine than this are not sampled (grazing views
/// smear one photo pixel over many texels).
const MIN_COS: f64 = 0.25;

/// One fitted photo: the fitted shape (model frame, one position per model vertex), its
/// camera (eq. 3, in the y-up image frame of the photo, `y_pixel = H − y`) and the photo.
#[derive(Debug, Clone, Copy)]
pub struct PhotoView<'a> {
    /// The fitted shape `S(α)`.
    pub shape: &'a [[f64; 3]],
    /// The fitted camera.
    pub camera: &'a WeakPerspective,
    /// The photo, as its landmarks were annotated on it.
    pub photo: &'a Image,
}

/// What one photo gave.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ViewStats {
    /// Texels seen in the photo.
    pub seen: usize,
    /// Texels inside the charts.
    pub inside: usize,
}

/// Calls `keep(texel, colour, weight)` for every texel the photo sees.
pub(crate) fn extract(
    layout: &Layout,
    view: &PhotoView<'_>,
    mut keep: impl FnMut(usize, [f64; 3], f64),
) -> Result<ViewStats, TextureError> {
    let n = layout.vertex_count();
    if view.shape.len() != n {
        return Err(TextureError::VertexCount {
            got: view.shape.len(),
            expected: n,
        });
    }
    let cam = view.camera;
    if !(cam.scale.is_finite()
        && cam.translation.iter().all(|c| c.is_finite())
        && view.shape.iter().flatten().all(|c| c.is_finite()))
    {
        return Err(TextureError::NonFinite);
    }
    let atlas = layout.atlas();
    let (w, h) = (view.photo.width(), view.photo.height());
    let height = f64::from(h);
    // Screen coordinates: x, y down, depth towards the viewer (cafm-render's convention).
    let screen: Vec<[f64; 3]> = view
        .shape
        .iter()
        .map(|&p| {
            let q = cam.posed(p);
            [q[0], height - q[1], q[2]]
        })
        .collect();
    let triangles: Vec<[u32; 3]> = atlas
        .triangles
        .iter()
        .map(|t| t.map(|i| atlas.source[i as usize]))
        .collect();
    let mut zbuffer = Layer::new(w, h);
    zbuffer.draw_mesh(
        &ScreenMesh {
            vertices: &screen,
            triangles: &triangles,
        },
        // Every triangle, whatever its winding: the nearest surface is what hides another.
        &MeshStyle {
            cull_back_faces: false,
            ..MeshStyle::default()
        },
    )?;
    // Normals in the camera frame (y up, z towards the viewer).
    let mesh = cafm_trimesh::TriMesh {
        positions: view.shape.to_vec(),
        triangles,
    };
    let normals: Vec<[f64; 3]> = cafm_trimesh::vertex_normals(&mesh)
        .into_iter()
        .map(|v| cam.rotation.apply(v))
        .collect();
    let size = f64::from(layout.size());
    let texels = layout.texels();
    let (wf, hf) = (f64::from(w), height);
    let mut stats = ViewStats {
        seen: 0,
        inside: texels.inside_count(),
    };
    for (t, tri) in atlas.triangles.iter().enumerate() {
        let corner = tri.map(|i| atlas.source[i as usize] as usize);
        let s = corner.map(|v| screen[v]);
        let nv = corner.map(|v| normals[v]);
        // Whole triangles no texel of which can be kept: every corner's normal facing away
        // (the interpolated normal then faces away too, its weights being non-negative),
        // or every corner beyond one side of the photo.
        if nv.iter().all(|n| n[2] <= 0.0)
            || s.iter().all(|p| p[0] < 0.0)
            || s.iter().all(|p| p[1] < 0.0)
            || s.iter().all(|p| p[0] >= wf)
            || s.iter().all(|p| p[1] >= hf)
        {
            continue;
        }
        // Sampling density: photo pixels per texel.
        let q = tri.map(|i| atlas.uv[i as usize].map(|c| f64::from(c) * size));
        let a_screen = area2(s.map(|p| [p[0], p[1]]));
        let a_uv = area2(q);
        let density = if a_uv > 0.0 { a_screen / a_uv } else { 0.0 };
        for (i, b) in texels.of_triangle(t) {
            let p = interpolate(b, &s);
            let nv = interpolate(b, &nv);
            let len = (nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]).sqrt();
            if len <= 0.0 {
                continue;
            }
            let cos = nv[2] / len;
            if cos < MIN_COS || p[0] < 0.0 || p[1] < 0.0 || p[0] >= wf || p[1] >= hf {
                continue;
            }
            // The surface's depth changes by tan θ per pixel: allow one pixel and a half of it.
            let tol = 1.0 + 1.5 * (1.0 - cos * cos).sqrt() / cos;
            // The four pixels the bilinear sample reads must show this surface: not another
            // surface in front, not the background beside the silhouette.
            let (bx, by) = ((p[0] - 0.5).floor(), (p[1] - 0.5).floor());
            let visible =
                [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                    .iter()
                    .all(|(dx, dy)| {
                        let (x, y) = (
                            (bx + dx).clamp(0.0, wf - 1.0),
                            (by + dy).clamp(0.0, hf - 1.0),
                        );
                        zbuffer
                            .get(x as u32, y as u32)
                            .is_some_and(|(_, z)| p[2] >= z - tol)
                    });
            if !visible {
                continue;
            }
            stats.seen += 1;
            let colour = view.photo.sample([p[0], p[1]]);
            keep(i, colour, cos * density.min(1.0));
        }
    }
    Ok(stats)
}

/// The point with barycentric weights `w` of a triangle with corner values `v` (the same
/// sums, in the same order, as [`crate::TexelMap::interpolate`]).
#[inline]
fn interpolate(w: [f32; 3], v: &[[f64; 3]; 3]) -> [f64; 3] {
    let mut p = [0.0; 3];
    for k in 0..3 {
        for c in 0..3 {
            p[c] += f64::from(w[k]) * v[k][c];
        }
    }
    p
}

/// Twice the unsigned area of a 2D triangle.
fn area2(p: [[f64; 2]; 3]) -> f64 {
    ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1])).abs()
}
