//! The fitter's view of the model and of the camera, shared by the problem set-up and the
//! minimisers: the landmark part of the model ([`ModelData`]) and the camera being
//! optimised ([`Pose`]). Nothing here depends on the other modules of the crate but
//! `linalg`, so they form a chain: `model_data` ← `problem` ← `solver` ← `lanes` ← `fitter`.

use cafm_camera::{Rotation, WeakPerspective};

use crate::linalg;

/// Number of pose parameters: ω (3), log f, t (2).
pub(crate) const NP: usize = 6;
/// Rotation and log f: the pose parameters whose second derivatives couple with α.
pub(crate) const NC: usize = 4;

/// `G₀ = B·diag(σ²)·Bᵀ` precomputed for the dual solve.
#[derive(Debug, Clone)]
pub(crate) struct ModelData {
    /// Landmarks N in the scheme.
    pub n: usize,
    /// Components K.
    pub k: usize,
    pub mean: Vec<[f64; 3]>,
    /// Row-major 3N × K.
    pub basis: Vec<f64>,
    pub sigma: Vec<f64>,
    pub sigma2: Vec<f64>,
    /// Row-major 3N × 3N; only for schemes small enough for the dual (N ≤ 2K).
    pub g0: Option<Vec<f64>>,
}

impl ModelData {
    pub(crate) fn new(lb: cafm_model::LandmarkBasis) -> Self {
        let n = lb.mean.len();
        let k = lb.components;
        let sigma2: Vec<f64> = lb.sigma.iter().map(|s| s * s).collect();
        let g0 = (n <= 2 * k).then(|| {
            let n3 = 3 * n;
            let scaled: Vec<f64> = lb
                .basis
                .chunks_exact(k)
                .flat_map(|row| row.iter().zip(&sigma2).map(|(b, s2)| b * s2))
                .collect();
            let mut g = vec![0.0; n3 * n3];
            for r in 0..n3 {
                for c in 0..=r {
                    let v = linalg::dot(&scaled[r * k..(r + 1) * k], &lb.basis[c * k..(c + 1) * k]);
                    g[r * n3 + c] = v;
                    g[c * n3 + r] = v;
                }
            }
            g
        });
        Self {
            n,
            k,
            mean: lb.mean,
            basis: lb.basis,
            sigma: lb.sigma,
            sigma2,
            g0,
        }
    }
}

/// The second derivatives `∂²/∂ωⱼ∂ωₗ` of `r·exp([ω]×)·x` at ω = 0, for a row r of R in the
/// perturbation of [`Pose::step`]: `r·½([eⱼ]×[eₗ]× + [eₗ]×[eⱼ]×)·x` for j ≤ l (zero below).
/// Weighted by the residuals, the rotation block of the residual curvature of
/// `solver::curvature` and `dense::add_curvature` (the lanes repeat it per lane).
#[inline(always)]
pub(crate) fn rotation_second_derivatives(r: &[f64; 3], x: &[f64; 3]) -> [[f64; 3]; 3] {
    let rx = r[0] * x[0] + r[1] * x[1] + r[2] * x[2];
    let mut d = [[0.0; 3]; 3];
    for j in 0..3 {
        for l in j..3 {
            d[j][l] = 0.5 * (r[l] * x[j] + r[j] * x[l]);
            if j == l {
                d[j][l] -= rx;
            }
        }
    }
    d
}

/// Camera parameters during the iterations, with the rotation's rows cached.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pose {
    pub f: f64,
    pub rot: Rotation,
    pub r: [[f64; 3]; 3],
    pub t: [f64; 2],
}

impl Pose {
    pub fn from_camera(c: &WeakPerspective) -> Self {
        Self {
            f: c.scale,
            rot: c.rotation,
            r: c.rotation.rows(),
            t: c.translation,
        }
    }

    pub fn camera(&self) -> WeakPerspective {
        WeakPerspective {
            scale: self.f,
            rotation: self.rot,
            translation: self.t,
        }
    }

    /// `R ← R·exp([ω]×)`, `f ← f·exp(δ log f)`, `t ← t + δt`.
    pub(crate) fn step(&self, d: &[f64; NP]) -> Self {
        let rot = self.rot.perturbed([d[0], d[1], d[2]]);
        Self {
            f: self.f * d[3].exp(),
            rot,
            r: rot.rows(),
            t: [self.t[0] + d[4], self.t[1] + d[5]],
        }
    }
}
