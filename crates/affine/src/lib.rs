//! Gold Standard estimation of an affine camera from 3D↔2D correspondences
//! (Hartley & Zisserman, *Multiple View Geometry*, Alg. 7.2), and its decomposition
//! into the weak-perspective camera of CAFM eq. 3.

use cafm_camera::WeakPerspective;

/// Errors of the affine solver.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum AffineError {
    /// Fewer than [`MIN_POINTS`] usable (finite, positive-weight) correspondences.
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
    /// A coordinate or weight is NaN or infinite.
    #[error("point {index} has a non-finite coordinate or weight")]
    NotFinite {
        /// Index of the offending correspondence.
        index: usize,
    },
    /// The 3D points are (nearly) coplanar or collinear, so the camera is not determined.
    #[error("3D points are degenerate (coplanar or collinear): rank {rank} < 3")]
    Degenerate3d {
        /// Numerical rank of the centred 3D points.
        rank: usize,
    },
    /// The 2D points all coincide, so no scale or rotation can be recovered.
    #[error("2D points are degenerate (coincident or collinear)")]
    Degenerate2d,
}

/// Smallest number of correspondences the solver accepts.
pub const MIN_POINTS: usize = 4;

/// A general affine camera `x = A·[X; 1]`, a 2×4 matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineCamera {
    /// Row-major 2×4 matrix.
    pub rows: [[f64; 4]; 2],
}

impl AffineCamera {
    /// Projects a 3D point.
    pub fn project(&self, x: [f64; 3]) -> [f64; 2] {
        let r = &self.rows;
        [
            r[0][0] * x[0] + r[0][1] * x[1] + r[0][2] * x[2] + r[0][3],
            r[1][0] * x[0] + r[1][1] * x[1] + r[1][2] * x[2] + r[1][3],
        ]
    }

    /// Decomposes into scale, nearest proper rotation and translation.
    pub fn to_weak_perspective(&self) -> Result<WeakPerspective, AffineError> {
        todo!()
    }
}

/// Gold Standard affine camera from `points3[i] ↦ points2[i]`, optional non-negative weights
/// (a weight of 0 drops the point).
pub fn estimate(
    points3: &[[f64; 3]],
    points2: &[[f64; 2]],
    weights: Option<&[f64]>,
) -> Result<AffineCamera, AffineError> {
    let _ = (points3, points2, weights);
    todo!()
}
