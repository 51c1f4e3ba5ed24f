//! The triangle mesh of CAFM, [`TriMesh`], and its pure geometry: [`TriMesh::validate`]
//! and area-weighted [`vertex_normals`].
//!
//! It lives apart from the file formats (`cafm-mesh`, which re-exports it) so that pure
//! crates (the model, the fitter, the procedural heads) can speak of meshes without
//! compiling glTF, PLY or temporary-file code. Charter: the mesh type and geometry that
//! needs nothing but the mesh; nothing that reads or writes bytes.
//!
//! ```
//! use cafm_trimesh::{TriMesh, vertex_normals};
//!
//! let mesh = TriMesh {
//!     positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
//!     triangles: vec![[0, 1, 2]],
//! };
//! mesh.validate()?;
//! assert_eq!(vertex_normals(&mesh)[0], [0.0, 0.0, 1.0]); // counter-clockwise: +z
//! # Ok::<(), cafm_trimesh::InvalidMesh>(())
//! ```

mod mesh;
mod normals;

pub use mesh::{InvalidMesh, InvalidMeshKind, MAX_ABS_COORDINATE, TriMesh};
pub use normals::vertex_normals;
