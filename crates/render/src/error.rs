/// Errors of drawing, decoding and encoding.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A picture of this size cannot be made (zero, or more than [`crate::MAX_PIXELS`]).
    #[error("a {width}×{height} picture cannot be made (at most {limit} pixels, none empty)")]
    Size {
        /// Requested width.
        width: u64,
        /// Requested height.
        height: u64,
        /// The most pixels a picture may have ([`crate::MAX_PIXELS`]).
        limit: u64,
    },
    /// A triangle names a vertex the mesh does not have.
    #[error("triangle {triangle} has vertex index {index}, but the mesh has {vertices} vertices")]
    TriangleIndex {
        /// The triangle's position in the list.
        triangle: usize,
        /// The offending index.
        index: u32,
        /// The mesh's vertex count.
        vertices: usize,
    },
    /// A vertex has a non-finite coordinate.
    #[error("vertex {vertex} has a non-finite coordinate {position:?}")]
    NonFinite {
        /// The vertex.
        vertex: usize,
        /// Its coordinates.
        position: [f64; 3],
    },
    /// A textured mesh has not one texture coordinate per vertex.
    #[error("a textured mesh has {uv} texture coordinates for {vertices} vertices")]
    UvCount {
        /// Texture coordinates given.
        uv: usize,
        /// Vertices of the mesh.
        vertices: usize,
    },
    /// A JPEG ends before its end-of-image marker (cut short in transfer, say): the
    /// decoder would fill the missing scan with grey.
    #[error(
        "not a readable JPEG or PNG picture: truncated JPEG: no end-of-image marker after the last scan"
    )]
    TruncatedJpeg,
    /// The bytes are not a picture this crate decodes (JPEG or PNG), or are corrupt.
    #[error("not a readable JPEG or PNG picture: {message}")]
    Decode {
        /// The decoder's message.
        message: String,
    },
    /// Encoding failed.
    #[error("PNG encoding failed: {message}")]
    Encode {
        /// The encoder's message.
        message: String,
    },
}
