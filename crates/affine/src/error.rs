/// Errors of the affine solver and of its weak-perspective decomposition.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum AffineError {
    /// Fewer than [`MIN_POINTS`](crate::MIN_POINTS) usable (positive-weight) correspondences.
    #[error("need at least {needed} correspondences, got {got}")]
    TooFewPoints {
        /// Minimum number of points.
        needed: usize,
        /// Points given (with positive weight).
        got: usize,
    },
    /// The two point slices (or the weights) have different lengths.
    #[error("length mismatch: {points3} 3D points, {points2} 2D points, {weights} weights")]
    LengthMismatch {
        /// Number of 3D points.
        points3: usize,
        /// Number of 2D points.
        points2: usize,
        /// Number of weights.
        weights: usize,
    },
    /// A coordinate of a positive-weight correspondence, or a weight, is NaN or infinite.
    #[error("point {index} has a non-finite coordinate or weight")]
    NotFinite {
        /// Index of the offending correspondence.
        index: usize,
    },
    /// A weight is negative.
    #[error("point {index} has negative weight {weight}")]
    NegativeWeight {
        /// Index of the offending correspondence.
        index: usize,
        /// The weight.
        weight: f64,
    },
    /// The 3D points are (nearly) coincident, collinear or coplanar, so the camera is not
    /// determined (see [`COPLANAR_TOL`](crate::COPLANAR_TOL)).
    #[error("3D points are degenerate (coincident, collinear or coplanar): rank {rank} < 3")]
    Degenerate3d {
        /// Numerical rank of the centred 3D points (0 when they coincide).
        rank: usize,
    },
    /// The 2D points all coincide (see [`COINCIDENT_TOL`](crate::COINCIDENT_TOL)), so no
    /// scale or rotation can be recovered.
    #[error("2D points are degenerate (coincident)")]
    Degenerate2d,
    /// Intermediate sums overflowed f64 (coordinates or weights near f64::MAX).
    #[error("numerical overflow; rescale the input coordinates")]
    Overflow,
    /// An [`AffineCamera`](crate::AffineCamera) entry is NaN or infinite.
    #[error("affine camera entry ({row}, {col}) is not finite")]
    NotFiniteCamera {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
    },
    /// The 2×3 part M of the affine camera has (numerical) rank < 2, so it has no
    /// weak-perspective rotation (see [`RANK_TOL`](crate::RANK_TOL)).
    #[error("affine camera is rank deficient: singular values {singular_values:?}")]
    RankDeficient {
        /// Singular values σ1 ≥ σ2 of M.
        singular_values: [f64; 2],
    },
}
