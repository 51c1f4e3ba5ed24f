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

/// Default scale of the Huber and Cauchy losses, in pixels: a few times the 1 px landmark
/// noise the defaults assume, so clean points keep a weight near 1 and a point 30 px off
/// gets ≈ 1 % (Cauchy). [`LossKind::default_scale`] gives each loss's.
pub const DEFAULT_LOSS_SCALE: f64 = 3.0;

/// Default scale of the Geman–McClure loss, in pixels (5 px per px of landmark noise): its
/// weights fall as the square of Cauchy's, so the same inlier weights need a larger c
/// (at e = 1.25 px, Cauchy 3 px gives 0.85 and Geman–McClure 5 px 0.89). Chosen on the
/// released model's synthetic sets (`benches/README.md`, `robust_scale_sweep`): 4 px
/// costs clean fits at λ = 3000 1.5 %, 5 px 0.6 %.
pub const DEFAULT_GEMAN_MCCLURE_SCALE: f64 = 5.0;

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
    /// Geman–McClure: ρ(e) = c²·e²/(c² + e²) (bounded: a point let go costs at most c²;
    /// not convex). Where a weak prior lets the shape bend towards a far outlier, Cauchy's
    /// cost of letting it go, growing as 2c²·ln(e/c), can exceed the prior's cost of
    /// bending; Geman–McClure's stays below c².
    GemanMcClure {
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
    /// [`Loss::GemanMcClure`].
    GemanMcClure,
}

impl LossKind {
    /// Every kind, in the order of [`LossKind::NAMES`].
    pub const ALL: [LossKind; 4] = [
        LossKind::Squared,
        LossKind::Huber,
        LossKind::Cauchy,
        LossKind::GemanMcClure,
    ];
    /// The names of [`LossKind::ALL`]: the one list the command line and Python use.
    pub const NAMES: [&'static str; 4] = [
        LossKind::Squared.name(),
        LossKind::Huber.name(),
        LossKind::Cauchy.name(),
        LossKind::GemanMcClure.name(),
    ];

    /// `squared`, `huber`, `cauchy` or `geman-mcclure`.
    pub const fn name(self) -> &'static str {
        match self {
            LossKind::Squared => "squared",
            LossKind::Huber => "huber",
            LossKind::Cauchy => "cauchy",
            LossKind::GemanMcClure => "geman-mcclure",
        }
    }

    /// The default scale c in pixels for 1 px landmark noise, and the multiple of the
    /// estimated noise σ̂ that `--loss-scale auto` uses: [`DEFAULT_LOSS_SCALE`] for Huber
    /// and Cauchy, [`DEFAULT_GEMAN_MCCLURE_SCALE`] for Geman–McClure (0 for `Squared`,
    /// which has no scale).
    pub const fn default_scale(self) -> f64 {
        match self {
            LossKind::Squared => 0.0,
            LossKind::Huber | LossKind::Cauchy => DEFAULT_LOSS_SCALE,
            LossKind::GemanMcClure => DEFAULT_GEMAN_MCCLURE_SCALE,
        }
    }

    /// The loss of this kind with scale `c` pixels (ignored for `Squared`).
    pub const fn with_scale(self, c: f64) -> Loss {
        match self {
            LossKind::Squared => Loss::Squared,
            LossKind::Huber => Loss::Huber { scale: c },
            LossKind::Cauchy => Loss::Cauchy { scale: c },
            LossKind::GemanMcClure => Loss::GemanMcClure { scale: c },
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
            Loss::GemanMcClure { .. } => LossKind::GemanMcClure,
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
    /// Geman–McClure with [`DEFAULT_GEMAN_MCCLURE_SCALE`].
    pub const GEMAN_MCCLURE: Loss = Loss::GemanMcClure {
        scale: DEFAULT_GEMAN_MCCLURE_SCALE,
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
            Loss::GemanMcClure { scale: c } => {
                let e2 = e * e;
                c * c * e2 / (c * c + e2)
            }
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
            Loss::GemanMcClure { scale: c } => {
                let q = 1.0 + e * e / (c * c);
                1.0 / (q * q)
            }
        }
    }

    /// The scale c (None for `Squared`).
    pub fn scale(self) -> Option<f64> {
        match self {
            Loss::Squared => None,
            Loss::Huber { scale } | Loss::Cauchy { scale } | Loss::GemanMcClure { scale } => {
                Some(scale)
            }
        }
    }

    /// Whether ρ redescends (Cauchy, Geman–McClure): a far point's influence goes to 0, so
    /// the objective has a basin where each point is let go, which the fit looks for with
    /// graduated non-convexity and leave-one-out starts (`robust.rs`).
    pub fn redescends(self) -> bool {
        matches!(self, Loss::Cauchy { .. } | Loss::GemanMcClure { .. })
    }

    /// Whether this is plain least squares.
    pub fn is_squared(self) -> bool {
        self == Loss::Squared
    }
}
