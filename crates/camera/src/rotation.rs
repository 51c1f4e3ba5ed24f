use glam::DMat3;

/// Pitch, yaw and roll in degrees, in the reference's convention
/// `R = Rz(roll)·Ry(yaw)·Rx(pitch)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EulerAngles {
    /// Rotation about x, degrees, applied first.
    pub pitch: f64,
    /// Rotation about y, degrees, in [−90, 90].
    pub yaw: f64,
    /// Rotation about z, degrees, applied last.
    pub roll: f64,
}

/// A proper rotation of 3D space (orthonormal, det = +1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation(pub(crate) DMat3);

impl Rotation {
    /// The identity rotation.
    pub const IDENTITY: Rotation = Rotation(DMat3::IDENTITY);

    /// `R = Rz(roll)·Ry(yaw)·Rx(pitch)`.
    pub fn from_angles(angles: EulerAngles) -> Self {
        let _ = angles;
        todo!()
    }

    /// The angles of this rotation; at gimbal lock (|yaw| = 90°) roll is set to 0.
    pub fn to_angles(&self) -> EulerAngles {
        todo!()
    }

    /// Rows of the matrix, `rows[i][j] = R_ij`.
    pub fn rows(&self) -> [[f64; 3]; 3] {
        todo!()
    }

    /// Checks that `rows` is a rotation to within `1e-9`.
    pub fn from_rows(rows: [[f64; 3]; 3]) -> Result<Self, crate::CameraError> {
        let _ = rows;
        todo!()
    }

    /// The rotation nearest to `rows` in the Frobenius norm (polar decomposition, det +1).
    pub fn nearest(rows: [[f64; 3]; 3]) -> Result<Self, crate::CameraError> {
        let _ = rows;
        todo!()
    }

    /// `R · exp([ω]×)`: a rotation perturbed on the right by the axis-angle vector ω (radians).
    pub fn perturbed(&self, omega: [f64; 3]) -> Self {
        let _ = omega;
        todo!()
    }

    /// `R · v`.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        let _ = v;
        todo!()
    }

    /// The glam matrix, for users who compose with glam.
    pub fn to_glam(&self) -> DMat3 {
        self.0
    }
}
