//! What can go wrong making an atlas.

/// Why an atlas could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UvError {
    /// The mesh has no triangle to unwrap.
    #[error("the mesh has no triangles to unwrap")]
    Empty,
    /// A vertex position is not finite (or beyond `f32`), so it cannot be unwrapped.
    #[error("vertex {vertex} has a position that is not a finite f32: {position:?}")]
    NonFinite {
        /// Index of the vertex.
        vertex: usize,
        /// Its position.
        position: [f64; 3],
    },
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} names vertex {index}, but the mesh has {vertices} vertices")]
    TriangleIndex {
        /// Index of the triangle.
        triangle: usize,
        /// The vertex index it names.
        index: u32,
        /// How many vertices the mesh has.
        vertices: usize,
    },
    /// The unwrapper itself failed.
    #[error("the unwrapper failed: {message}")]
    Unwrap {
        /// Its message.
        message: String,
    },
    /// The unwrapper returned a layout this crate cannot use (several pages, a triangle
    /// count changed).
    #[error("the unwrapper returned an unusable layout: {reason}")]
    Layout {
        /// What was wrong.
        reason: &'static str,
    },
}
