/// The relation between image pixels (origin top-left, y down) and the model's y-up
/// image frame: `y_model = H − y_pixel`, x unchanged, as the reference does.
///
/// The map is an involution, so [`ImageFrame::from_pixel`] and [`ImageFrame::to_pixel`]
/// are the same formula.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImageFrame {
    /// Image height H in pixels; `None` flips y about 0 (`y_model = −y_pixel`).
    pub height: Option<f64>,
}

impl ImageFrame {
    /// Pixel → y-up frame.
    #[inline]
    pub fn from_pixel(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0], self.height.unwrap_or(0.0) - p[1]]
    }
    /// y-up frame → pixel.
    #[inline]
    pub fn to_pixel(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0], self.height.unwrap_or(0.0) - p[1]]
    }
}
