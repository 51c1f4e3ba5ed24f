use glam::{DMat3, DVec3};

use crate::CameraError;

/// Tolerance of [`Rotation::from_rows`] and [`Rotation::from_glam_checked`]: the largest
/// entry of `RᵀR − I` and `|det R − 1|` may not exceed it.
pub const ROTATION_TOL: f64 = 1e-9;

/// `cos(yaw)` at or below which [`Rotation::to_angles`] treats the rotation as gimbal-locked
/// (|yaw| within about 6e-13° of 90°) and sets roll to 0.
///
/// Expressed through `cos(yaw) = hypot(R00, R10)`, which is accurate near ±90°, rather than
/// through `1 − |R20|`, which cannot resolve angles below ~1e-8 rad from 90°. Forcing roll to
/// 0 moves the reconstructed matrix by at most `2·cos(yaw)`, so the round trip stays within
/// a few 1e-14; above the threshold the general formula is exact to rounding anyway.
pub const GIMBAL_LOCK_COS: f64 = 1e-14;

/// Pitch, yaw and roll in degrees, in the reference's convention
/// `R = Rz(roll)·Ry(yaw)·Rx(pitch)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EulerAngles {
    /// Rotation about x, degrees, applied first; (−180, 180] from [`Rotation::to_angles`].
    pub pitch: f64,
    /// Rotation about y, degrees, in [−90, 90] from [`Rotation::to_angles`].
    pub yaw: f64,
    /// Rotation about z, degrees, applied last; (−180, 180] from [`Rotation::to_angles`].
    pub roll: f64,
}

/// A proper rotation of 3D space (orthonormal, det = +1).
///
/// Every constructor either builds an exact rotation formula or checks/projects its input,
/// so the invariant holds to rounding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation(pub(crate) DMat3);

impl Default for Rotation {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Maps an angle in degrees from atan2's [−180, 180] to (−180, 180].
#[inline]
fn wrap_deg(a: f64) -> f64 {
    if a <= -180.0 { a + 360.0 } else { a }
}

#[inline]
fn from_rows_unchecked(r: [[f64; 3]; 3]) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(r[0][0], r[1][0], r[2][0]),
        DVec3::new(r[0][1], r[1][1], r[2][1]),
        DVec3::new(r[0][2], r[1][2], r[2][2]),
    )
}

/// Largest |entry| of `MᵀM − I` and the determinant.
fn orthogonality(m: DMat3) -> (f64, f64) {
    let e = m.transpose() * m - DMat3::IDENTITY;
    let err = e
        .to_cols_array()
        .iter()
        .fold(0.0f64, |acc, v| acc.max(v.abs()));
    (err, m.determinant())
}

fn check(m: DMat3) -> Result<Rotation, CameraError> {
    if !m.is_finite() {
        return Err(CameraError::NotFinite {
            what: "rotation matrix",
        });
    }
    let (err, det) = orthogonality(m);
    // Negated comparisons so that NaN (from overflow) is rejected too.
    if !(err <= ROTATION_TOL && (det - 1.0).abs() <= ROTATION_TOL) {
        return Err(CameraError::NotARotation {
            orthogonality_error: err,
            determinant: det,
        });
    }
    Ok(Rotation(m))
}

/// Eigenvector of the largest eigenvalue of a symmetric 4×4 matrix, by cyclic Jacobi.
///
/// Jacobi is unconditionally convergent and accurate for symmetric input, which makes
/// [`Rotation::nearest`] robust for any (even rank-deficient) matrix.
fn top_eigenvector(mut a: [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum::<f64>();
    if scale == 0.0 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    // Quadratic convergence: a handful of sweeps reach rounding level; 30 is a safe cap.
    for _sweep in 0..30 {
        let off: f64 = (0..4)
            .flat_map(|p| ((p + 1)..4).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        if off <= 1e-36 * scale {
            break;
        }
        for p in 0..3 {
            for q in (p + 1)..4 {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                // Stable rotation angle (Golub & Van Loan, Alg. 8.4.1 / Numerical Recipes).
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                // θ = ±∞ or θ² overflow give t = 0, the correct limit.
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A ← PᵀAP: columns first, then rows.
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (rp, rq) = (a[p], a[q]);
                a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
                a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let mut best = 0;
    for i in 1..4 {
        if a[i][i] > a[best][best] {
            best = i;
        }
    }
    [v[0][best], v[1][best], v[2][best], v[3][best]]
}

/// Rotation matrix of a (not necessarily unit) quaternion `(w, x, y, z)`.
#[inline]
fn from_quaternion(q: [f64; 4]) -> DMat3 {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    from_rows_unchecked([
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ])
}

/// `exp([ω]×)` by Rodrigues' formula `I + a·[ω]× + b·[ω]×²`.
#[inline]
fn exp_so3(omega: [f64; 3]) -> DMat3 {
    let w = DVec3::from_array(omega);
    let theta2 = w.length_squared();
    let theta = theta2.sqrt();
    // a = sin θ/θ, b = (1 − cos θ)/θ² = ½·(sin(θ/2)/(θ/2))², the half-angle form avoiding the
    // cancellation in 1 − cos θ. Below 1e-4 the Taylor series to θ⁴ is exact in f64
    // (next terms ~θ⁶/5040 < 1e-27) and also covers θ = 0 and underflow of θ².
    let (a, b) = if theta < 1e-4 {
        (
            1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0,
            0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
        )
    } else {
        let h = 0.5 * theta;
        let sinc_h = h.sin() / h;
        (theta.sin() / theta, 0.5 * sinc_h * sinc_h)
    };
    let k = DMat3::from_cols(
        DVec3::new(0.0, w.z, -w.y),
        DVec3::new(-w.z, 0.0, w.x),
        DVec3::new(w.y, -w.x, 0.0),
    );
    DMat3::IDENTITY + k * a + (k * k) * b
}

impl Rotation {
    /// The identity rotation.
    pub const IDENTITY: Rotation = Rotation(DMat3::IDENTITY);

    /// `R = Rz(roll)·Ry(yaw)·Rx(pitch)` with right-handed elementary rotations, e.g.
    /// `Rx(p) = [[1,0,0],[0,cos p,−sin p],[0,sin p,cos p]]`. Any finite angles are accepted.
    #[inline]
    pub fn from_angles(angles: EulerAngles) -> Self {
        let (sp, cp) = angles.pitch.to_radians().sin_cos();
        let (sy, cy) = angles.yaw.to_radians().sin_cos();
        let (sr, cr) = angles.roll.to_radians().sin_cos();
        Rotation(from_rows_unchecked([
            [cr * cy, cr * sy * sp - sr * cp, cr * sy * cp + sr * sp],
            [sr * cy, sr * sy * sp + cr * cp, sr * sy * cp - cr * sp],
            [-sy, cy * sp, cy * cp],
        ]))
    }

    /// The angles of this rotation: yaw in [−90, 90], pitch and roll in (−180, 180].
    ///
    /// Every angle comes from an `atan2` of a well-conditioned pair (M. Day's method): yaw
    /// from `(−R20, hypot(R00, R10))`, pitch from `(R21, R22)`, and roll from the matrix with
    /// the computed pitch removed, so the error in pitch near ±90° yaw is compensated by roll
    /// and `from_angles(to_angles(R))` reproduces `R` to rounding everywhere. At gimbal lock
    /// (`cos yaw ≤` [`GIMBAL_LOCK_COS`]) roll is 0 and pitch absorbs the rest.
    #[inline]
    pub fn to_angles(&self) -> EulerAngles {
        let r = self.rows();
        let cy = r[0][0].hypot(r[1][0]);
        let yaw = (-r[2][0]).atan2(cy);
        if cy <= GIMBAL_LOCK_COS {
            // R ≈ Ry(±90°)·Rx(pitch): R11 = cos p, R12 = −sin p there, whatever the yaw.
            let pitch = (-r[1][2]).atan2(r[1][1]);
            return EulerAngles {
                pitch: wrap_deg(pitch.to_degrees()),
                yaw: yaw.to_degrees(),
                roll: 0.0,
            };
        }
        let pitch = r[2][1].atan2(r[2][2]);
        let (sp, cp) = pitch.sin_cos();
        // Columns of R·Rx(pitch)ᵀ = Rz(roll)·Ry(yaw): entry (0,1) is −sin roll, (1,1) cos roll.
        let roll = (r[0][2] * sp - r[0][1] * cp).atan2(r[1][1] * cp - r[1][2] * sp);
        EulerAngles {
            pitch: wrap_deg(pitch.to_degrees()),
            yaw: yaw.to_degrees(),
            roll: wrap_deg(roll.to_degrees()),
        }
    }

    /// Rows of the matrix, `rows[i][j] = R_ij`.
    #[inline]
    pub fn rows(&self) -> [[f64; 3]; 3] {
        let m = self.0;
        [
            [m.x_axis.x, m.y_axis.x, m.z_axis.x],
            [m.x_axis.y, m.y_axis.y, m.z_axis.y],
            [m.x_axis.z, m.y_axis.z, m.z_axis.z],
        ]
    }

    /// Checks that `rows` is a rotation to within [`ROTATION_TOL`] (`|RᵀR − I|` and
    /// `|det R − 1|`) and keeps it as given.
    pub fn from_rows(rows: [[f64; 3]; 3]) -> Result<Self, CameraError> {
        check(from_rows_unchecked(rows))
    }

    /// Like [`Rotation::from_rows`], from a glam matrix.
    pub fn from_glam_checked(m: DMat3) -> Result<Self, CameraError> {
        check(m)
    }

    /// The proper rotation nearest to `rows` in the Frobenius norm (det +1; the special
    /// orthogonal Procrustes problem).
    ///
    /// Maximises `tr(RᵀM)` as `qᵀKq` over unit quaternions (Horn 1987 / Bar-Itzhack 2000):
    /// the answer is the top eigenvector of a symmetric 4×4 matrix, found by Jacobi. This is
    /// well-defined for every finite input; for rank-deficient input where the nearest
    /// rotation is not unique, one of the minimisers is returned.
    pub fn nearest(rows: [[f64; 3]; 3]) -> Result<Self, CameraError> {
        let m = rows;
        if m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(CameraError::NotFinite { what: "matrix" });
        }
        // The minimiser is scale invariant: normalise so K cannot overflow.
        let mx = m.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
        if mx == 0.0 {
            return Ok(Self::IDENTITY);
        }
        let m = m.map(|row| row.map(|v| v / mx));
        let k = [
            [
                m[0][0] + m[1][1] + m[2][2],
                m[2][1] - m[1][2],
                m[0][2] - m[2][0],
                m[1][0] - m[0][1],
            ],
            [
                m[2][1] - m[1][2],
                m[0][0] - m[1][1] - m[2][2],
                m[0][1] + m[1][0],
                m[0][2] + m[2][0],
            ],
            [
                m[0][2] - m[2][0],
                m[0][1] + m[1][0],
                -m[0][0] + m[1][1] - m[2][2],
                m[1][2] + m[2][1],
            ],
            [
                m[1][0] - m[0][1],
                m[0][2] + m[2][0],
                m[1][2] + m[2][1],
                -m[0][0] - m[1][1] + m[2][2],
            ],
        ];
        Ok(Rotation(from_quaternion(top_eigenvector(k))))
    }

    /// `exp([ω]×)`: the rotation by |ω| radians about ω (Rodrigues' formula).
    #[inline]
    pub fn exp(omega: [f64; 3]) -> Self {
        Rotation(exp_so3(omega))
    }

    /// `R · exp([ω]×)`: a rotation perturbed on the right by the axis-angle vector ω (radians),
    /// i.e. ω is expressed in the model frame. Accurate for tiny ω (series expansion).
    #[inline]
    pub fn perturbed(&self, omega: [f64; 3]) -> Self {
        Rotation(self.0 * exp_so3(omega))
    }

    /// `R · v`.
    #[inline]
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        (self.0 * DVec3::from_array(v)).to_array()
    }

    /// `Rᵀ · v` (the inverse rotation applied to v).
    #[inline]
    pub fn apply_transpose(&self, v: [f64; 3]) -> [f64; 3] {
        (self.0.transpose() * DVec3::from_array(v)).to_array()
    }

    /// `Rᵀ = R⁻¹`.
    #[inline]
    pub fn transpose(&self) -> Self {
        Rotation(self.0.transpose())
    }

    /// The composition `self · rhs` (apply `rhs` first).
    #[inline]
    pub fn mul(&self, rhs: &Rotation) -> Self {
        Rotation(self.0 * rhs.0)
    }

    /// The geodesic angle between two rotations in radians, in [0, π]: the angle of
    /// `selfᵀ·other`, from `atan2(|axis|, cos)`, accurate also for tiny angles.
    pub fn angle_to(&self, other: &Rotation) -> f64 {
        let d = self.0.transpose() * other.0;
        let axis = DVec3::new(
            d.y_axis.z - d.z_axis.y,
            d.z_axis.x - d.x_axis.z,
            d.x_axis.y - d.y_axis.x,
        );
        let cos2 = d.x_axis.x + d.y_axis.y + d.z_axis.z - 1.0; // 2 cos θ
        axis.length().atan2(cos2)
    }

    /// The glam matrix, for users who compose with glam.
    #[inline]
    pub fn to_glam(&self) -> DMat3 {
        self.0
    }
}

impl std::ops::Mul for Rotation {
    type Output = Rotation;
    /// The composition `self · rhs`.
    #[inline]
    fn mul(self, rhs: Rotation) -> Rotation {
        Rotation(self.0 * rhs.0)
    }
}
