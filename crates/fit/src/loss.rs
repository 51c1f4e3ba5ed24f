//! Robust losses for the data term of eq. 8, minimised by iteratively reweighted least
//! squares inside `Exact`.
//!
//! With `eᵢ = ‖f·Pr·R·Xᵢ + t2d − uᵢ‖` (pixels) the robust objective is
//! `Σᵢ wᵢ·ρ(eᵢ) + λ Σⱼ (αⱼ/σⱼ)²`, ρ(e) = e² for [`Loss::Squared`] (plain eq. 8). Every ρ
//! here is scaled so that ρ(e) ≈ e² for small e, and its IRLS weight `ρ'(e)/(2e)` is 1 at
//! e = 0: a weighted least-squares problem with the weights `wᵢ·ρ'(eᵢ)/(2eᵢ)` frozen has
//! the same gradient as the robust objective at that point, so a fixed point of IRLS is a
//! stationary point of the robust objective.

use std::fmt;
use std::str::FromStr;

use crate::error::FitError;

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

/// Which loss, without its scale: the name a user picks (`--loss`, Python's `loss=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum LossKind {
    /// [`Loss::Squared`].
    #[default]
    Squared,
    /// [`Loss::Huber`].
    Huber,
    /// [`Loss::Cauchy`].
    Cauchy,
}

impl LossKind {
    /// Every kind, in the order of [`LossKind::NAMES`].
    pub const ALL: [LossKind; 3] = [LossKind::Squared, LossKind::Huber, LossKind::Cauchy];
    /// The names of [`LossKind::ALL`]: the one list the command line and Python use.
    pub const NAMES: [&'static str; 3] = [
        LossKind::Squared.name(),
        LossKind::Huber.name(),
        LossKind::Cauchy.name(),
    ];

    /// `squared`, `huber` or `cauchy`.
    pub const fn name(self) -> &'static str {
        match self {
            LossKind::Squared => "squared",
            LossKind::Huber => "huber",
            LossKind::Cauchy => "cauchy",
        }
    }

    /// The loss of this kind with scale `c` pixels (ignored for `Squared`).
    pub const fn with_scale(self, c: f64) -> Loss {
        match self {
            LossKind::Squared => Loss::Squared,
            LossKind::Huber => Loss::Huber { scale: c },
            LossKind::Cauchy => Loss::Cauchy { scale: c },
        }
    }
}

impl fmt::Display for LossKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LossKind {
    type Err = FitError;
    /// One of [`LossKind::NAMES`]; anything else is [`FitError::UnknownName`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::error::parse_name("loss", s, &Self::ALL, Self::name)
    }
}

impl fmt::Display for Loss {
    /// The kind's name, and the scale for a robust loss: `squared`, `cauchy (3 px)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.scale() {
            None => f.write_str(self.kind().name()),
            Some(c) => write!(f, "{} ({c} px)", self.kind().name()),
        }
    }
}

impl Loss {
    /// Which loss this is, without its scale.
    pub const fn kind(self) -> LossKind {
        match self {
            Loss::Squared => LossKind::Squared,
            Loss::Huber { .. } => LossKind::Huber,
            Loss::Cauchy { .. } => LossKind::Cauchy,
        }
    }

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
