//! Reading a folder of meshes and checking dense correspondence.

use std::path::{Path, PathBuf};

use cafm_mesh::{MAX_ABS_COORDINATE, TriMesh};

use crate::error::BuildError;

/// Meshes in dense correspondence: one vertex list per mesh, the shared triangles,
/// and where each mesh came from.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSet {
    /// The file (or in-memory name) of each mesh, in order.
    pub paths: Vec<PathBuf>,
    /// Vertex positions of each mesh; all the same length.
    pub shapes: Vec<Vec<[f64; 3]>>,
    /// The triangles every mesh shares.
    pub triangles: Vec<[u32; 3]>,
}

/// Extensions [`MeshSet::read_dir`] picks up (compared case-insensitively).
const MESH_EXTENSIONS: [&str; 4] = ["obj", "ply", "gltf", "glb"];

impl MeshSet {
    /// Reads every OBJ, PLY, glTF and GLB file directly in `dir` (not recursively),
    /// sorted by file name, and checks dense correspondence (see [`MeshSet::new`]).
    /// Other files are ignored.
    pub fn read_dir(dir: &Path) -> Result<Self, BuildError> {
        let io = |source| BuildError::Io {
            path: dir.to_owned(),
            source,
        };
        let mut paths = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(io)? {
            let path = entry.map_err(io)?.path();
            let is_mesh = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| MESH_EXTENSIONS.iter().any(|m| e.eq_ignore_ascii_case(m)));
            if is_mesh && path.is_file() {
                paths.push(path);
            }
        }
        paths.sort();
        let meshes = paths
            .into_iter()
            .map(|p| cafm_mesh::read(&p).map(|m| (p, m)))
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(meshes).map_err(|e| match e {
            BuildError::TooFewMeshes { found, needed, .. } => BuildError::TooFewMeshes {
                source_name: dir.display().to_string(),
                found,
                needed,
            },
            e => e,
        })
    }

    /// A set from meshes in memory, checking dense correspondence: every mesh has
    /// the first one's vertex count and exactly its triangles (same indices, same
    /// order), and finite vertices no larger than [`MAX_ABS_COORDINATE`] in magnitude (the
    /// range of the model's shapes too), refused at read time naming the file and the
    /// vertex. At least two meshes are needed for a model.
    pub fn new(meshes: Vec<(PathBuf, TriMesh)>) -> Result<Self, BuildError> {
        if meshes.len() < 2 {
            return Err(BuildError::TooFewMeshes {
                source_name: "meshes".into(),
                found: meshes.len(),
                needed: 2,
            });
        }
        let (ref_path, ref_mesh) = &meshes[0];
        for (path, mesh) in &meshes {
            if let Some(vertex) = mesh
                .positions
                .iter()
                .position(|p| p.iter().any(|x| !x.is_finite()))
            {
                return Err(BuildError::NotFinite {
                    path: path.clone(),
                    vertex,
                });
            }
            if let Some((vertex, p)) = mesh
                .positions
                .iter()
                .enumerate()
                .find(|(_, p)| p.iter().any(|x| x.abs() > MAX_ABS_COORDINATE))
            {
                return Err(BuildError::CoordinateTooLarge {
                    path: path.clone(),
                    vertex,
                    position: *p,
                    limit: MAX_ABS_COORDINATE,
                });
            }
            if mesh.positions.len() != ref_mesh.positions.len() {
                return Err(BuildError::VertexCount {
                    path: path.clone(),
                    found: mesh.positions.len(),
                    reference: ref_path.clone(),
                    expected: ref_mesh.positions.len(),
                });
            }
            if mesh.triangles.len() != ref_mesh.triangles.len() {
                return Err(BuildError::TriangleCount {
                    path: path.clone(),
                    found: mesh.triangles.len(),
                    reference: ref_path.clone(),
                    expected: ref_mesh.triangles.len(),
                });
            }
            if let Some(index) = mesh
                .triangles
                .iter()
                .zip(&ref_mesh.triangles)
                .position(|(a, b)| a != b)
            {
                return Err(BuildError::Triangle {
                    path: path.clone(),
                    index,
                    found: mesh.triangles[index],
                    reference: ref_path.clone(),
                    expected: ref_mesh.triangles[index],
                });
            }
        }
        let triangles = ref_mesh.triangles.clone();
        let (paths, shapes) = meshes.into_iter().map(|(p, m)| (p, m.positions)).unzip();
        Ok(Self {
            paths,
            shapes,
            triangles,
        })
    }

    /// Number of meshes m.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// True if the set holds no mesh (never, for a set made by [`MeshSet::new`]).
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Number of vertices n per mesh.
    pub fn vertex_count(&self) -> usize {
        self.shapes.first().map_or(0, Vec::len)
    }

    /// The mesh names as strings (for error messages).
    pub(crate) fn names(&self) -> Vec<String> {
        self.paths.iter().map(|p| p.display().to_string()).collect()
    }

    /// The set without mesh `i` (for leave-one-out).
    pub(crate) fn without(&self, i: usize) -> Self {
        let mut s = self.clone();
        s.paths.remove(i);
        s.shapes.remove(i);
        s
    }
}
