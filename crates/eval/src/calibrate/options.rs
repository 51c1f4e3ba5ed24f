//! The options of [`calibrate`](super::calibrate) and their defaults.

use cafm_fit::FitOptions;

use crate::lolo::Normaliser;

/// Default move limit, in vertex spacings (median edge lengths of the mean mesh).
pub const DEFAULT_MAX_MOVE_SPACINGS: f64 = 4.0;

/// Default [`CalibrateOptions::significance`].
pub const DEFAULT_SIGNIFICANCE: f64 = 10.0;

/// Options of [`calibrate`](super::calibrate).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// Fitting options of the leave-one-out fits; `fit.lambda` (or the model's own λ) is
    /// the λ used when `lambdas` is empty.
    pub fit: FitOptions,
    /// The size training errors are divided by (each row's squared error is weighted by
    /// 1/normaliser², so large images do not dominate).
    pub normaliser: Normaliser,
    /// Mirror pairs (and midline points) move as mirror images: a landmark whose
    /// mirror image on the mean shape is another landmark moves with it; one that is its
    /// own mirror image stays symmetric.
    pub symmetric: bool,
    /// How far (model units, on the mean shape) a point may move from where the input
    /// scheme puts it: a candidate triangle has all three corners within this distance.
    /// `None`: [`DEFAULT_MAX_MOVE_SPACINGS`] vertex spacings.
    pub max_move: Option<f64>,
    /// Estimate per-landmark noise σⱼ from the leave-one-out residuals and weigh the fits
    /// by `1/σⱼ²`; kept only if it lowers the training error.
    pub noise: bool,
    /// Candidate λ values; the one with the lowest training leave-one-out error wins.
    /// Empty: only `fit.lambda`.
    pub lambdas: Vec<f64>,
    /// Most alternation sweeps per λ (each: one leave-one-out pass, then every point moved).
    pub max_sweeps: usize,
    /// A point moves only if its training cost falls by more than this many times what
    /// fitting two free parameters to pure noise removes on average (`cost / rows`). The
    /// leave-one-out error is nearly unchanged when *all* points drift together (the
    /// camera absorbs it), so without this test right points wander along with wrong ones.
    pub significance: f64,
    /// Worker threads (`None`: the current rayon pool).
    pub threads: Option<usize>,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            fit: FitOptions::default(),
            normaliser: Normaliser::Auto,
            symmetric: false,
            max_move: None,
            noise: false,
            lambdas: Vec::new(),
            max_sweeps: 10,
            significance: DEFAULT_SIGNIFICANCE,
            threads: None,
        }
    }
}
