//! Weak-perspective camera of CAFM (eq. 3), `x = f·Pr·R·X + t2d`, its Euler-angle
//! rotation convention and the mapping between image pixels and the model frame.
//!
//! Conventions (written down once, here, and used by every crate):
//! - Model frame: y up, the face looks towards +z, x to the viewer's right.
//! - `R = Rz(roll)·Ry(yaw)·Rx(pitch)`, angles in degrees, right-handed rotations.
//! - `Pr` keeps the first two rows: the camera looks down −z, image y is up.
//! - Pixels: origin top-left, y down; `y_model = H − y_pixel` ([`ImageFrame`]).

mod error;
mod frame;
mod rotation;
mod weak_perspective;

pub use error::CameraError;
pub use frame::ImageFrame;
pub use rotation::{EulerAngles, Rotation};
pub use weak_perspective::WeakPerspective;
