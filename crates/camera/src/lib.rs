//! Weak-perspective camera of CAFM (eq. 3), `x = f·Pr·R·X + t2d`, its Euler-angle
//! rotation convention and the mapping between image pixels and the model frame.
//!
//! Conventions (written down once, here, and used by every crate):
//! - Model frame: right-handed, y up, the face looks towards +z, x to the viewer's right.
//! - Elementary rotations are right-handed (counter-clockwise looking down the axis):
//!   `Rx(a) = [[1,0,0],[0,c,−s],[0,s,c]]`, `Ry(a) = [[c,0,s],[0,1,0],[−s,0,c]]`,
//!   `Rz(a) = [[c,−s,0],[s,c,0],[0,0,1]]`.
//! - `R = Rz(roll)·Ry(yaw)·Rx(pitch)` (pitch applied first), angles in degrees, as the
//!   reference writes them. [`Rotation::to_angles`] returns yaw in [−90, 90] and pitch, roll
//!   in (−180, 180]; at gimbal lock (|yaw| = 90°) roll is 0 and pitch carries the rest.
//! - `Pr = [[1,0,0],[0,1,0]]` keeps the first two rows of `R·X`: the camera looks down −z,
//!   image x right, image y up; `f·(R·X)_z` is depth, larger = nearer the viewer.
//! - Rotation perturbations act on the right, `R·exp([ω]×)`, ω in radians in the model frame
//!   ([`Rotation::perturbed`]).
//! - Pixels: origin top-left, y down; `y_model = H − y_pixel` ([`ImageFrame`]).
//!
//! Everything here is allocation-free; the per-point functions are `#[inline]` because
//! fitters call them millions of times.

mod error;
mod frame;
mod rotation;
mod weak_perspective;

pub use error::CameraError;
pub use frame::ImageFrame;
pub use rotation::{EulerAngles, GIMBAL_LOCK_COS, ROTATION_TOL, Rotation};
pub use weak_perspective::WeakPerspective;
