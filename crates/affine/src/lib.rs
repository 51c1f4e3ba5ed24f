//! Gold Standard estimation of an affine camera from 3D↔2D correspondences
//! (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., Alg. 7.2), and its decomposition
//! into the weak-perspective camera of CAFM eq. 3.
//!
//! [`estimate`] minimises the (weighted) image reprojection error
//! `Σᵢ wᵢ‖A·[Xᵢ; 1] − xᵢ‖²` over all 2×4 affine cameras `A`, which for an affine camera is
//! a linear least-squares problem; [`AffineCamera::to_weak_perspective`] then finds the
//! nearest `f·Pr·R` to its 2×3 part. Both are allocation-free and cheap (a few hundred
//! nanoseconds for 13 points), since fitters call them repeatedly.

mod camera;
mod error;
mod estimate;

pub use camera::{AffineCamera, RANK_TOL};
pub use error::AffineError;
pub use estimate::{CLEAR_RATIO, COINCIDENT_TOL, COPLANAR_TOL, MIN_POINTS, estimate};
