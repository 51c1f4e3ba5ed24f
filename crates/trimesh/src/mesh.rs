//! The mesh type and its validation.

use std::path::{Path, PathBuf};

/// Largest coordinate magnitude of a mesh cafm makes or learns from: shapes of the model
/// (`cafm-model`'s `MorphableModel::shape`) and training meshes (`cafm-learn`) beyond it are
/// refused. Procrustes squares and sums coordinates, which overflow to infinity near
/// 1e154 and lose all precision long before; no real mesh, in any unit, comes near 1e12,
/// so a coordinate beyond it comes from a corrupt file or absurd coefficients.
pub const MAX_ABS_COORDINATE: f64 = 1e12;

/// A triangle mesh: vertex positions and counter-clockwise triangles (0-based).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriMesh {
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as 0-based vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Checks that every position is finite and every triangle index is below the
    /// vertex count, reporting the first problem; every writer calls this before
    /// touching its output.
    pub fn validate(&self) -> Result<(), InvalidMesh> {
        let n = self.positions.len();
        if let Some((vertex, p)) = self
            .positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(InvalidMeshKind::NonFiniteVertex {
                vertex,
                position: *p,
            }
            .into());
        }
        for (triangle, tri) in self.triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(InvalidMeshKind::IndexOutOfRange {
                    triangle,
                    corners: *tri,
                    index,
                    vertices: n,
                }
                .into());
            }
        }
        Ok(())
    }
}

/// A mesh that [`TriMesh::validate`] rejects, and the file it was to be read from or
/// written to, once the caller names it with [`InvalidMesh::at`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}invalid mesh: {kind}", prefix(.path.as_deref()))]
pub struct InvalidMesh {
    /// The file involved, if any.
    pub path: Option<PathBuf>,
    /// What is wrong.
    pub kind: InvalidMeshKind,
}

impl InvalidMesh {
    /// The same error, naming `path`.
    pub fn at(self, path: &Path) -> Self {
        Self {
            path: Some(path.to_path_buf()),
            ..self
        }
    }
}

impl From<InvalidMeshKind> for InvalidMesh {
    fn from(kind: InvalidMeshKind) -> Self {
        Self { path: None, kind }
    }
}

/// What is wrong with an invalid mesh, naming the vertex or triangle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InvalidMeshKind {
    /// A vertex has a NaN or infinite coordinate.
    #[error("vertex {vertex} has a non-finite coordinate {position:?}")]
    NonFiniteVertex {
        /// The vertex (0-based).
        vertex: usize,
        /// Its position.
        position: [f64; 3],
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} {corners:?} has vertex index {index}, but the mesh has {vertices} vertices"
    )]
    IndexOutOfRange {
        /// The triangle (0-based).
        triangle: usize,
        /// Its three vertex indices.
        corners: [u32; 3],
        /// The first index out of range.
        index: u32,
        /// The mesh's vertex count.
        vertices: usize,
    },
}

/// `"path: "` for an error message, or nothing.
fn prefix(path: Option<&Path>) -> String {
    path.map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle() -> TriMesh {
        TriMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
        }
    }

    #[test]
    fn validate_names_the_vertex_or_triangle_and_the_file() {
        let mut m = triangle();
        assert_eq!(m.validate(), Ok(()));
        m.triangles.push([2, 1, 3]);
        let e = m.validate().unwrap_err();
        assert_eq!(
            e.kind,
            InvalidMeshKind::IndexOutOfRange {
                triangle: 1,
                corners: [2, 1, 3],
                index: 3,
                vertices: 3
            }
        );
        assert_eq!(
            e.clone().at(Path::new("m.obj")).to_string(),
            "m.obj: invalid mesh: triangle 1 [2, 1, 3] has vertex index 3, but the mesh has 3 vertices"
        );
        // A non-finite vertex is reported before any triangle.
        m.positions[1][2] = f64::INFINITY;
        assert!(matches!(
            m.validate().unwrap_err().kind,
            InvalidMeshKind::NonFiniteVertex { vertex: 1, .. }
        ));
    }
}
