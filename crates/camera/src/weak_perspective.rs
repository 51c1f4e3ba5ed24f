use crate::Rotation;

/// Weak-perspective (scaled orthographic) camera of eq. 3: `x = f·Pr·R·X + t2d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeakPerspective {
    /// Scale f (pixels per model unit).
    pub scale: f64,
    /// Rotation R from the model frame to the camera frame.
    pub rotation: Rotation,
    /// Translation t2d in the y-up image frame.
    pub translation: [f64; 2],
}

impl WeakPerspective {
    /// Projects a model-frame point into the y-up image frame (eq. 3).
    pub fn project(&self, point: [f64; 3]) -> [f64; 2] {
        let _ = point;
        todo!()
    }

    /// The point in the camera frame, `f·R·X + (t2d, 0)`: `project` is its first two coordinates.
    pub fn posed(&self, point: [f64; 3]) -> [f64; 3] {
        let _ = point;
        todo!()
    }
}
