use crate::Rotation;

/// Weak-perspective (scaled orthographic) camera of eq. 3: `x = f·Pr·R·X + t2d`, where
/// `Pr = [[1,0,0],[0,1,0]]` keeps the first two rows of `R·X`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeakPerspective {
    /// Scale f (pixels per model unit).
    pub scale: f64,
    /// Rotation R from the model frame to the camera frame.
    pub rotation: Rotation,
    /// Translation t2d in the y-up image frame.
    pub translation: [f64; 2],
}

impl Default for WeakPerspective {
    /// The identity camera: f = 1, R = I, t2d = 0.
    fn default() -> Self {
        Self {
            scale: 1.0,
            rotation: Rotation::IDENTITY,
            translation: [0.0; 2],
        }
    }
}

impl WeakPerspective {
    /// Projects a model-frame point into the y-up image frame (eq. 3).
    #[inline]
    pub fn project(&self, point: [f64; 3]) -> [f64; 2] {
        let m = self.rotation.0;
        let f = self.scale;
        let [x, y, z] = point;
        // Only the first two rows of R are needed.
        [
            f * (m.x_axis.x * x + m.y_axis.x * y + m.z_axis.x * z) + self.translation[0],
            f * (m.x_axis.y * x + m.y_axis.y * y + m.z_axis.y * z) + self.translation[1],
        ]
    }

    /// The point in the camera frame, `f·R·X + (t2d, 0)`: `project` is its first two
    /// coordinates, the third is the depth (larger is nearer the viewer, who looks down −z).
    #[inline]
    pub fn posed(&self, point: [f64; 3]) -> [f64; 3] {
        let p = self.rotation.apply(point);
        let f = self.scale;
        [
            f * p[0] + self.translation[0],
            f * p[1] + self.translation[1],
            f * p[2],
        ]
    }
}
