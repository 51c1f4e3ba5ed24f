/// Errors of the camera crate.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CameraError {
    /// A 3×3 matrix given as a rotation is not orthonormal with determinant +1.
    #[error("not a rotation matrix: |RᵀR − I| = {orthogonality_error:.3e}, det = {determinant:.6}")]
    NotARotation {
        /// Largest absolute entry of `RᵀR − I`.
        orthogonality_error: f64,
        /// Determinant of the matrix.
        determinant: f64,
    },
    /// Two rows given as the top of a rotation are not orthonormal to within
    /// [`ROTATION_TOL`](crate::ROTATION_TOL).
    #[error("rows are not orthonormal: largest |rᵢ·rⱼ − δᵢⱼ| = {orthogonality_error:.3e}")]
    NotOrthonormal {
        /// Largest absolute entry of `QQᵀ − I` for the 2×3 matrix Q of the rows.
        orthogonality_error: f64,
    },
    /// A value that must be finite is not.
    #[error("{what} is not finite")]
    NotFinite {
        /// Which value.
        what: &'static str,
    },
}
