//! Seeded sampling of shape coefficients.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::{MorphableModel, SigmaMeaning};

/// A per-component standard deviation that gives plausible faces with the released CAFM
/// model: `1/√50 ≈ 0.141`.
///
/// It is the spread each αᵢ would have over the training set if each basis row is a right
/// singular vector of the centred 50-shape data matrix `X = U Σ Vᵀ` times its singular
/// value: the training shapes' coefficients are then the entries of U, whose columns
/// have unit norm over the 50 shapes, i.e. mean square 1/50. The released σ (`shapeEV.npy`, 0.50…0.81) is only eq. 8's
/// regulariser scale; sampling with it breaks faces (see [`Spread::Sigma`]).
pub const CAFM_PLAUSIBLE_SPREAD: f64 = 0.141_421_356_237_309_5;

/// How [`MorphableModel::sample`] draws coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Spread {
    /// `αᵢ ~ N(0, σᵢ²)`: the model's own σ. Plausible for models built by this project;
    /// for the released CAFM model σ is only eq. 8's regulariser scale and samples break.
    Sigma,
    /// `αᵢ ~ N(0, s²)` for every component: `s = 1/√50 ≈ 0.14`
    /// ([`CAFM_PLAUSIBLE_SPREAD`]) gives plausible CAFM faces.
    Isotropic(f64),
}

impl MorphableModel {
    /// The spread under which [`MorphableModel::sample`] gives plausible shapes:
    /// [`Spread::Sigma`] when σ is the data's spread, [`CAFM_PLAUSIBLE_SPREAD`] (isotropic)
    /// when σ is only a regulariser scale.
    pub fn plausible_spread(&self) -> Spread {
        match self.sigma_meaning {
            SigmaMeaning::DataSpread => Spread::Sigma,
            SigmaMeaning::RegulariserScale => Spread::Isotropic(CAFM_PLAUSIBLE_SPREAD),
        }
    }

    /// K coefficients, `αᵢ = sᵢ·zᵢ` with `zᵢ` standard normal drawn from
    /// `ChaCha8Rng::seed_from_u64(seed)` in component order, and `sᵢ` the spread's std:
    /// σᵢ for [`Spread::Sigma`] (breaks released CAFM faces), `|s|` for
    /// [`Spread::Isotropic`] (`s =` [`CAFM_PLAUSIBLE_SPREAD`] looks plausible).
    ///
    /// ChaCha8 is a portable, specified stream, so a seed gives the same α on every
    /// platform for a given `rand_distr` version. A non-finite `s` yields non-finite
    /// coefficients, which [`MorphableModel::shape`] rejects.
    pub fn sample(&self, seed: u64, spread: Spread) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.sigma
            .iter()
            .map(|&sigma| {
                let z: f64 = StandardNormal.sample(&mut rng);
                let s = match spread {
                    Spread::Sigma => sigma,
                    Spread::Isotropic(s) => s.abs(),
                };
                s * z
            })
            .collect()
    }
}
