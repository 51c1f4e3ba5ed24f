//! What can go wrong making a texture.

/// Why a texture could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TextureError {
    /// The texture size is outside what this crate makes.
    #[error("texture size {size} is outside {min}..={max}")]
    Size {
        /// The size asked for.
        size: u32,
        /// The smallest size.
        min: u32,
        /// The largest size.
        max: u32,
    },
    /// The shape has not one position per model vertex of the atlas.
    #[error("the shape has {got} vertices, the atlas's model {expected}")]
    VertexCount {
        /// Vertices given.
        got: usize,
        /// Vertices of the model.
        expected: usize,
    },
    /// A position or camera value is not finite.
    #[error("the fitted shape or camera has a value that is not finite")]
    NonFinite,
    /// Drawing the z-buffer failed.
    #[error(transparent)]
    Render(#[from] cafm_render::RenderError),
}
