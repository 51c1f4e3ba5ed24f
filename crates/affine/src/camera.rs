use cafm_camera::{Rotation, WeakPerspective};

use crate::AffineError;

/// Rank threshold of [`AffineCamera::to_weak_perspective`]: M is rejected as rank deficient
/// when `σ1σ2/(σ1² + σ2²) ≤ RANK_TOL` (≈ σ2/σ1 when small).
///
/// The rotation's sensitivity to rounding in M grows like σ1/σ2, so at the threshold it is
/// still accurate to ~1e-8; a sensible weak-perspective camera has σ2/σ1 near 1.
pub const RANK_TOL: f64 = 1e-8;

/// A general affine camera `x = A·[X; 1]`, a 2×4 matrix `[M | t]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineCamera {
    /// Row-major 2×4 matrix.
    pub rows: [[f64; 4]; 2],
}

impl From<&WeakPerspective> for AffineCamera {
    /// The affine camera `[f·Pr·R | t2d]` of a weak-perspective camera (eq. 3).
    fn from(cam: &WeakPerspective) -> Self {
        let r = cam.rotation.rows();
        let f = cam.scale;
        let t = cam.translation;
        AffineCamera {
            rows: [
                [f * r[0][0], f * r[0][1], f * r[0][2], t[0]],
                [f * r[1][0], f * r[1][1], f * r[1][2], t[1]],
            ],
        }
    }
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn normalised(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    a.map(|v| v / n)
}

impl AffineCamera {
    /// Projects a 3D point.
    #[inline]
    pub fn project(&self, x: [f64; 3]) -> [f64; 2] {
        let r = &self.rows;
        [
            r[0][0] * x[0] + r[0][1] * x[1] + r[0][2] * x[2] + r[0][3],
            r[1][0] * x[0] + r[1][1] * x[1] + r[1][2] * x[2] + r[1][3],
        ]
    }

    /// Decomposes into the weak-perspective camera (eq. 3) nearest in the Frobenius norm:
    /// `M ≈ f·[r1; r2]`, `t2d` = the 4th column.
    ///
    /// `[r1; r2]` is the orthonormal polar factor `(MMᵀ)^(−1/2)·M` of the 2×3 part M, in
    /// closed form: with `P = MMᵀ`, `s = √det P = σ1σ2 = |m1 × m2|` (the cross product avoids
    /// the cancellation in `det P` for nearly parallel rows) and `τ = σ1 + σ2 =
    /// √(tr P + 2s)`, `P^(−1/2) = adj(P + sI)/(τ·s)`. The scale is `f = (σ1 + σ2)/2`: for
    /// fixed Q with orthonormal rows `‖M − f·Q‖²_F = ‖M‖² − 2f·tr(QMᵀ) + 2f²` is minimised by
    /// `f = tr(QMᵀ)/2`, which for the polar factor is `tr(P^(1/2))/2 = (σ1 + σ2)/2`; the pair
    /// (f, Q) then minimises the distance jointly. `r3 = r1 × r2`, so det R = +1.
    ///
    /// Errors: [`AffineError::NotFiniteCamera`], [`AffineError::RankDeficient`] (see
    /// [`RANK_TOL`]).
    pub fn to_weak_perspective(&self) -> Result<WeakPerspective, AffineError> {
        for (row, values) in self.rows.iter().enumerate() {
            if let Some(col) = values.iter().position(|v| !v.is_finite()) {
                return Err(AffineError::NotFiniteCamera { row, col });
            }
        }
        let [r0, r1] = self.rows;
        // Scale M to max-norm 1 so that P cannot overflow or underflow; Q is invariant.
        let mu = r0[..3]
            .iter()
            .chain(&r1[..3])
            .fold(0.0f64, |a, v| a.max(v.abs()));
        if mu == 0.0 {
            return Err(AffineError::RankDeficient {
                singular_values: [0.0, 0.0],
            });
        }
        let m1 = [r0[0] / mu, r0[1] / mu, r0[2] / mu];
        let m2 = [r1[0] / mu, r1[1] / mu, r1[2] / mu];
        let (a, b, c) = (dot(m1, m1), dot(m1, m2), dot(m2, m2));
        let s = dot(cross(m1, m2), cross(m1, m2)).sqrt();
        let tau = (a + c + 2.0 * s).sqrt();
        if s <= RANK_TOL * (a + c) {
            let diff = (a + c - 2.0 * s).max(0.0).sqrt(); // σ1 − σ2
            let sigma1 = 0.5 * (tau + diff);
            let sigma2 = if sigma1 > 0.0 { s / sigma1 } else { 0.0 };
            return Err(AffineError::RankDeficient {
                singular_values: [mu * sigma1, mu * sigma2],
            });
        }
        let k = 1.0 / (tau * s);
        let q1: [f64; 3] = std::array::from_fn(|j| k * ((c + s) * m1[j] - b * m2[j]));
        let q2: [f64; 3] = std::array::from_fn(|j| k * ((a + s) * m2[j] - b * m1[j]));
        // Rounding leaves |q1·q2| ~ ε·σ1/σ2; one symmetric correction step (first order in
        // the error, so the rows stay the polar factor to that order) and normalisation make
        // the rows orthonormal to rounding.
        let e = 0.5 * dot(q1, q2);
        let q1c = normalised(std::array::from_fn(|j| q1[j] - e * q2[j]));
        let q2c = normalised(std::array::from_fn(|j| q2[j] - e * q1[j]));
        let q3 = normalised(cross(q1c, q2c));
        let rotation = Rotation::from_rows([q1c, q2c, q3]).map_err(|_| {
            // Unreachable for finite input above the rank threshold; kept as an error.
            AffineError::RankDeficient {
                singular_values: [mu * 0.5 * tau, f64::NAN],
            }
        })?;
        Ok(WeakPerspective {
            scale: mu * 0.5 * tau,
            rotation,
            translation: [r0[3], r1[3]],
        })
    }
}
