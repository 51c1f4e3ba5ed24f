//! The atlas: the mean shape unwrapped once.

use cafm_trimesh::TriMesh;

use crate::error::UvError;

/// Width of the page the charts are packed on, in texels: the padding between charts is
/// measured on it, and a texture of another size scales it.
pub const LAYOUT_SIZE: u32 = 1024;
/// Empty texels kept around each chart on a [`LAYOUT_SIZE`] page (charts are at least twice
/// this apart): room for dilating each chart by a few texels against seam bleeding.
pub const PADDING: u32 = 8;

/// A model's texture layout (see the crate docs): atlas vertices, each a copy of a model
/// vertex with one texture coordinate, and the model's triangles over them.
#[derive(Debug, Clone, PartialEq)]
pub struct UvAtlas {
    /// For each atlas vertex, the model vertex it copies.
    pub source: Vec<u32>,
    /// For each atlas vertex, its texture coordinate `[u, v]` in `[0, 1]²`, `v` down.
    pub uv: Vec<[f32; 2]>,
    /// For each atlas vertex, its chart.
    pub chart: Vec<u32>,
    /// The model's triangles (same count, same order, same corner order) over atlas
    /// vertices.
    pub triangles: Vec<[u32; 3]>,
    /// How many charts the layout has.
    pub chart_count: u32,
}

impl UvAtlas {
    /// Unwraps a mesh (a model's mean shape) into one square page: deterministic, the same
    /// bits for the same positions and triangles on every run and thread count.
    pub fn unwrap(mesh: &TriMesh) -> Result<UvAtlas, UvError> {
        if mesh.triangles.is_empty() {
            return Err(UvError::Empty);
        }
        let n = mesh.positions.len();
        let mut positions = Vec::with_capacity(n);
        for (vertex, p) in mesh.positions.iter().enumerate() {
            let q = p.map(|c| c as f32);
            if !q.iter().all(|c| c.is_finite()) {
                return Err(UvError::NonFinite {
                    vertex,
                    position: *p,
                });
            }
            positions.push(q);
        }
        let mut indices = Vec::with_capacity(mesh.triangles.len() * 3);
        for (triangle, t) in mesh.triangles.iter().enumerate() {
            if let Some(&index) = t.iter().find(|&&i| i as usize >= n) {
                return Err(UvError::TriangleIndex {
                    triangle,
                    index,
                    vertices: n,
                });
            }
            indices.extend_from_slice(t);
        }
        let options = uvunwrap::Options {
            density: uvunwrap::Density::Auto {
                page_size: LAYOUT_SIZE,
            },
            padding: PADDING,
            // Wide normal cones: fewer, larger charts (the face of the demo model is one).
            max_chart_angle: 89.0,
            ..uvunwrap::Options::default()
        };
        let input = uvunwrap::MeshInput::new(&positions, &indices);
        let atlas = uvunwrap::generate(&[input], &options).map_err(|e| UvError::Unwrap {
            message: e.to_string(),
        })?;
        if atlas.page_count != 1 || atlas.meshes.len() != 1 {
            return Err(UvError::Layout {
                reason: "more than one page",
            });
        }
        let out = &atlas.meshes[0];
        if out.indices.len() != indices.len() {
            return Err(UvError::Layout {
                reason: "the triangle count changed",
            });
        }
        // Square the page: the shorter side grows, texel density is kept.
        let side = atlas.width.max(atlas.height) as f32;
        let (su, sv) = (atlas.width as f32 / side, atlas.height as f32 / side);
        let mut source = Vec::with_capacity(out.vertices.len());
        let mut uv = Vec::with_capacity(out.vertices.len());
        let mut chart = Vec::with_capacity(out.vertices.len());
        for v in &out.vertices {
            source.push(v.xref);
            uv.push([v.uv[0] * su, v.uv[1] * sv]);
            chart.push(v.chart.unwrap_or(u32::MAX));
        }
        let triangles = out
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        Ok(UvAtlas {
            source,
            uv,
            chart,
            triangles,
            chart_count: atlas.chart_count,
        })
    }

    /// How many atlas vertices there are (model vertices plus the seam copies).
    pub fn vertex_count(&self) -> usize {
        self.source.len()
    }

    /// Model-vertex data copied onto the atlas vertices (positions, normals, colours), in
    /// atlas-vertex order.
    pub fn split<T: Copy>(&self, per_model_vertex: &[T]) -> Vec<T> {
        self.source
            .iter()
            .map(|&s| per_model_vertex[s as usize])
            .collect()
    }
}
