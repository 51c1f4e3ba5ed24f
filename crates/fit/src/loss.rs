//! Robust losses for the data term of eq. 8, minimised by iteratively reweighted least
//! squares inside `Exact`.
//!
//! With `eᵢ = ‖f·Pr·R·Xᵢ + t2d − uᵢ‖` (pixels) the robust objective is
//! `Σᵢ wᵢ·ρ(eᵢ) + λ Σⱼ (αⱼ/σⱼ)²`, ρ(e) = e² for [`Loss::Squared`] (plain eq. 8). Every ρ
//! here is scaled so that ρ(e) ≈ e² for small e, and its IRLS weight `ρ'(e)/(2e)` is 1 at
//! e = 0: a weighted least-squares problem with the weights `wᵢ·ρ'(eᵢ)/(2eᵢ)` frozen has
//! the same gradient as the robust objective at that point, so a fixed point of IRLS is a
//! stationary point of the robust objective.

/// Default scale of the robust losses, in pixels: a few times the 1 px landmark noise the
/// defaults assume, so clean points keep a weight near 1 and a point 30 px off gets ≈ 1 %.
pub const DEFAULT_LOSS_SCALE: f64 = 3.0;

/// The loss applied to each landmark's residual distance (pixels).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub enum Loss {
    /// ρ(e) = e²: eq. 8 as written.
    #[default]
    Squared,
    /// Huber: ρ(e) = e² for e ≤ c, 2c·e − c² beyond (linear tails; convex).
    Huber {
        /// c, pixels.
        scale: f64,
    },
    /// Cauchy (Lorentzian): ρ(e) = c²·ln(1 + e²/c²) (bounded influence; not convex).
    Cauchy {
        /// c, pixels.
        scale: f64,
    },
}

impl Loss {
    /// Huber with [`DEFAULT_LOSS_SCALE`].
    pub const HUBER: Loss = Loss::Huber {
        scale: DEFAULT_LOSS_SCALE,
    };
    /// Cauchy with [`DEFAULT_LOSS_SCALE`].
    pub const CAUCHY: Loss = Loss::Cauchy {
        scale: DEFAULT_LOSS_SCALE,
    };

    /// ρ(e) for a residual distance `e ≥ 0`.
    pub fn rho(self, e: f64) -> f64 {
        match self {
            Loss::Squared => e * e,
            Loss::Huber { scale: c } => {
                if e <= c {
                    e * e
                } else {
                    2.0 * c * e - c * c
                }
            }
            Loss::Cauchy { scale: c } => c * c * (e * e / (c * c)).ln_1p(),
        }
    }

    /// The IRLS weight `ρ'(e)/(2e)` (1 at e = 0).
    pub fn weight(self, e: f64) -> f64 {
        match self {
            Loss::Squared => 1.0,
            Loss::Huber { scale: c } => {
                if e <= c {
                    1.0
                } else {
                    c / e
                }
            }
            Loss::Cauchy { scale: c } => 1.0 / (1.0 + e * e / (c * c)),
        }
    }

    /// The scale c (None for `Squared`).
    pub fn scale(self) -> Option<f64> {
        match self {
            Loss::Squared => None,
            Loss::Huber { scale } | Loss::Cauchy { scale } => Some(scale),
        }
    }

    /// Whether this is plain least squares.
    pub fn is_squared(self) -> bool {
        self == Loss::Squared
    }
}
