//! The observations a fit takes: 2D landmark positions and their weights.

/// 2D observations of a scheme's landmarks in the y-up image frame, with weights.
/// A missing landmark is `None`.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    /// One entry per scheme landmark.
    pub points: Vec<Option<[f64; 2]>>,
    /// Per-landmark weights wᵢ (default 1).
    pub weights: Vec<f64>,
}

impl Landmarks {
    /// All weights 1.
    pub fn new(points: Vec<Option<[f64; 2]>>) -> Self {
        let weights = vec![1.0; points.len()];
        Self { points, weights }
    }
}
