//! The Laplace posterior of a fit: eq. 8 is, up to a constant, `2σ_n²` times the negative
//! log posterior of a Gaussian model — landmark i observed with noise of variance
//! `σ_n²/wᵢ` per coordinate, prior `αⱼ ~ N(0, σⱼ²·σ_n²/λ)`, flat in the camera. At the
//! `Exact` optimum the inverse Gauss–Newton Hessian, `σ_n²·(JᵀJ + diag(0, Λ))⁻¹` over
//! `(ω, log f, t, α)` with `R = R̂·exp([ω]×)` (the parametrisation of the minimiser), is
//! the Laplace approximation of the posterior covariance.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use cafm_camera::{EulerAngles, WeakPerspective};
use cafm_model::MorphableModel;

use crate::error::{FitError, OptionProblem};
use crate::model_data::NP;

/// The landmark noise σ_n a posterior is scaled by.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum LandmarkNoise {
    /// A known standard deviation per coordinate, pixels (weight-1 landmarks).
    Fixed(f64),
    /// Estimated from the fit: `σ̂_n² = L/(2n − 6)` with L the objective at the optimum and
    /// n the landmarks used. For the linearised model L is a generalised least-squares
    /// residual (α integrated out against its prior) with 2n − 6 degrees of freedom: the
    /// 6 camera parameters are free, the prior-weighted α cost none.
    Estimated,
}

impl Default for LandmarkNoise {
    /// 1 px.
    fn default() -> Self {
        LandmarkNoise::Fixed(1.0)
    }
}

/// Where a posterior's σ_n came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum NoiseSource {
    /// Given ([`LandmarkNoise::Fixed`]).
    Given,
    /// Estimated from the residuals ([`LandmarkNoise::Estimated`]).
    Estimated {
        /// The degrees of freedom it divides by, 2n − 6.
        degrees_of_freedom: usize,
    },
}

impl NoiseSource {
    /// `given` or `estimated`, as written to output files.
    pub fn as_str(self) -> &'static str {
        match self {
            NoiseSource::Given => "given",
            NoiseSource::Estimated { .. } => "estimated",
        }
    }
}

/// A symmetric covariance matrix (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Covariance {
    dim: usize,
    values: Vec<f64>,
}

impl Covariance {
    pub(crate) fn from_parts(dim: usize, values: Vec<f64>) -> Self {
        debug_assert_eq!(values.len(), dim * dim);
        Self { dim, values }
    }

    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Entry (i, j).
    ///
    /// # Panics
    /// If i or j ≥ `dim()` (a programming error, like slice indexing).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        assert!(i < self.dim && j < self.dim, "index out of range");
        self.values[i * self.dim + j]
    }

    /// Standard deviation of variable i.
    pub fn sd(&self, i: usize) -> f64 {
        self.get(i, i).max(0.0).sqrt()
    }

    /// All standard deviations.
    pub fn sds(&self) -> Vec<f64> {
        (0..self.dim).map(|i| self.sd(i)).collect()
    }

    /// The matrix, row-major `dim × dim`.
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }
}

/// Posterior standard deviations of the camera, by the delta method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSd {
    /// Of the scale f (same units as f).
    pub scale: f64,
    /// Of pitch, yaw and roll, degrees.
    pub angles: EulerAngles,
    /// Of t2d, pixels.
    pub translation: [f64; 2],
}

/// The Laplace posterior of one fit ([`crate::Fitter::fit_with_uncertainty`]).
///
/// Variables, in order: ω (3, radians, `R = R̂·exp([ω]×)`), log f, t2d (2), α (K).
#[derive(Debug, Clone, PartialEq)]
pub struct Posterior {
    pub(crate) noise: f64,
    pub(crate) source: NoiseSource,
    pub(crate) covariance: Covariance,
    pub(crate) camera: WeakPerspective,
    pub(crate) alpha: Vec<f64>,
}

impl Posterior {
    /// σ_n (pixels) the covariance is scaled by.
    pub fn noise_sigma(&self) -> f64 {
        self.noise
    }

    /// Where σ_n came from.
    pub fn noise_source(&self) -> NoiseSource {
        self.source
    }

    /// The joint covariance over `(ω, log f, t, α)`, 6 + K variables.
    pub fn covariance(&self) -> &Covariance {
        &self.covariance
    }

    /// Number of shape components K.
    pub fn component_count(&self) -> usize {
        self.alpha.len()
    }

    /// Covariance of α (K × K), the camera marginalised.
    pub fn alpha_covariance(&self) -> Covariance {
        self.block(NP, self.alpha.len())
    }

    /// Posterior standard deviation of each αⱼ.
    pub fn alpha_sd(&self) -> Vec<f64> {
        (0..self.alpha.len())
            .map(|j| self.covariance.sd(NP + j))
            .collect()
    }

    /// Covariance of the camera parameters (ω, log f, t), 6 × 6, the shape marginalised.
    pub fn pose_covariance(&self) -> Covariance {
        self.block(0, NP)
    }

    /// Standard deviations of f, pitch, yaw, roll and t2d: `sd(f) = f·sd(log f)`; the
    /// angles' 3 × 3 covariance is `A·Σ_ω·Aᵀ` with A the derivative of
    /// `(pitch, yaw, roll)(R̂·exp([ω]×))` at ω = 0, by central differences (the angle
    /// map is smooth away from gimbal lock; at |yaw| = 90° the pitch/roll split is not).
    pub fn camera_sd(&self) -> CameraSd {
        let c = &self.covariance;
        let h = 1e-6;
        let angles = |w: [f64; 3]| {
            let a = self.camera.rotation.perturbed(w).to_angles();
            [a.pitch, a.yaw, a.roll]
        };
        let mut a = [[0.0; 3]; 3];
        for q in 0..3 {
            let mut wp = [0.0; 3];
            wp[q] = h;
            let mut wm = [0.0; 3];
            wm[q] = -h;
            let (p, m) = (angles(wp), angles(wm));
            for o in 0..3 {
                // Unwrap a ±360° jump across the angle range's seam.
                let mut d = p[o] - m[o];
                d -= 360.0 * (d / 360.0).round();
                a[o][q] = d / (2.0 * h);
            }
        }
        let mut sd = [0.0; 3];
        for o in 0..3 {
            let mut v = 0.0;
            for p in 0..3 {
                for q in 0..3 {
                    v += a[o][p] * c.get(p, q) * a[o][q];
                }
            }
            sd[o] = v.max(0.0).sqrt();
        }
        CameraSd {
            scale: self.camera.scale * c.sd(3),
            angles: EulerAngles {
                pitch: sd[0],
                yaw: sd[1],
                roll: sd[2],
            },
            translation: [c.sd(4), c.sd(5)],
        }
    }

    fn block(&self, start: usize, len: usize) -> Covariance {
        let d = self.covariance.dim;
        let mut v = Vec::with_capacity(len * len);
        for r in start..start + len {
            v.extend_from_slice(&self.covariance.values[r * d + start..r * d + start + len]);
        }
        Covariance::from_parts(len, v)
    }

    fn check(&self, model: &MorphableModel, vertex: usize) -> Result<(), FitError> {
        if model.component_count() != self.alpha.len() {
            return Err(FitError::Options {
                problem: OptionProblem::ComponentCount {
                    model: model.component_count(),
                    posterior: self.alpha.len(),
                },
            });
        }
        if vertex >= model.vertex_count() {
            return Err(FitError::Options {
                problem: OptionProblem::VertexOutOfRange {
                    vertex,
                    vertices: model.vertex_count(),
                },
            });
        }
        Ok(())
    }

    /// `B_v` (3 × K) of vertex v.
    fn vertex_basis(model: &MorphableModel, v: usize) -> Vec<[f64; 3]> {
        let n3 = 3 * model.vertex_count();
        let b = model.basis();
        (0..model.component_count())
            .map(|c| {
                let s = &b[c * n3 + 3 * v..c * n3 + 3 * v + 3];
                [s[0], s[1], s[2]]
            })
            .collect()
    }

    /// Posterior covariance of vertex `v` of `S(α)` in the model frame: `B_v·Σ_α·B_vᵀ`
    /// (model units²).
    pub fn vertex_covariance(
        &self,
        model: &MorphableModel,
        vertex: usize,
    ) -> Result<[[f64; 3]; 3], FitError> {
        self.check(model, vertex)?;
        let bv = Self::vertex_basis(model, vertex);
        let (k, d) = (self.alpha.len(), self.covariance.dim);
        let cv = &self.covariance.values;
        let mut out = [[0.0; 3]; 3];
        // t = Σ_α·B_vᵀ (K × 3), then B_v·t.
        let mut t = vec![[0.0; 3]; k];
        for i in 0..k {
            let row = &cv[(NP + i) * d + NP..(NP + i) * d + NP + k];
            for (j, &s) in row.iter().enumerate() {
                for a in 0..3 {
                    t[i][a] += s * bv[j][a];
                }
            }
        }
        for a in 0..3 {
            for b in 0..3 {
                out[a][b] = (0..k).map(|i| bv[i][a] * t[i][b]).sum();
            }
        }
        Ok(out)
    }

    /// Posterior covariance (pixels², y-up image frame) of vertex `v` projected by the
    /// camera, `J·Σ·Jᵀ` with J the derivative of `f·Pr·R·X_v(α) + t2d` over all 6 + K
    /// variables: camera and shape uncertainty together.
    pub fn vertex_image_covariance(
        &self,
        model: &MorphableModel,
        vertex: usize,
    ) -> Result<[[f64; 2]; 2], FitError> {
        self.check(model, vertex)?;
        let bv = Self::vertex_basis(model, vertex);
        let (k, d) = (self.alpha.len(), self.covariance.dim);
        let mut x = model.mean()[vertex];
        for (c, b) in bv.iter().enumerate() {
            for a in 0..3 {
                x[a] += b[a] * self.alpha[c];
            }
        }
        let r = self.camera.rotation.rows();
        let f = self.camera.scale;
        let mut j = vec![[0.0; 2]; d];
        for c in 0..2 {
            let rk = r[c];
            j[0][c] = f * (x[1] * rk[2] - x[2] * rk[1]);
            j[1][c] = f * (x[2] * rk[0] - x[0] * rk[2]);
            j[2][c] = f * (x[0] * rk[1] - x[1] * rk[0]);
            j[3][c] = f * (rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2]);
            j[4 + c][c] = 1.0;
            for q in 0..k {
                let b = bv[q];
                j[NP + q][c] = f * (rk[0] * b[0] + rk[1] * b[1] + rk[2] * b[2]);
            }
        }
        let cv = &self.covariance.values;
        let mut out = [[0.0; 2]; 2];
        for p in 0..d {
            let mut t = [0.0; 2];
            for q in 0..d {
                let s = cv[p * d + q];
                t[0] += s * j[q][0];
                t[1] += s * j[q][1];
            }
            for a in 0..2 {
                for b in 0..2 {
                    out[a][b] += j[p][a] * t[b];
                }
            }
        }
        Ok(out)
    }

    /// The RMS posterior standard deviation of every vertex in the model frame,
    /// `√(tr(Σ_v)/3)` (model units): one number per vertex for colouring or export.
    pub fn vertex_rms_sd(&self, model: &MorphableModel) -> Result<Vec<f64>, FitError> {
        self.check(model, 0)?;
        let (k, d) = (self.alpha.len(), self.covariance.dim);
        // With Σ_α = LLᵀ, tr(B_v Σ_α B_vᵀ) is the squared norm of vertex v's three columns of
        // T = LᵀB (K × 3N). The basis is stored K × 3N row-major, so T is built from
        // contiguous row axpys (row j = Σ_{i ≥ j} L_ij·row_i), K²/2 of length 3N.
        let mut s = vec![0.0; k * k];
        for i in 0..k {
            s[i * k..(i + 1) * k]
                .copy_from_slice(&self.covariance.values[(NP + i) * d + NP..(NP + i) * d + NP + k]);
        }
        let l = lower_cholesky(&s, k);
        let n = model.vertex_count();
        let n3 = 3 * n;
        let basis = model.basis();
        let mut acc = vec![0.0; n3];
        let mut t = vec![0.0; n3];
        for jj in 0..k {
            t.fill(0.0);
            for i in jj..k {
                let lij = l[i * k + jj];
                if lij != 0.0 {
                    for (tv, b) in t.iter_mut().zip(&basis[i * n3..(i + 1) * n3]) {
                        *tv += lij * b;
                    }
                }
            }
            for (a, tv) in acc.iter_mut().zip(&t) {
                *a += tv * tv;
            }
        }
        Ok(acc
            .chunks_exact(3)
            .map(|c| ((c[0] + c[1] + c[2]) / 3.0).max(0.0).sqrt())
            .collect())
    }
}

/// Lower Cholesky factor L (row-major) of a symmetric positive semidefinite matrix,
/// clamping non-positive pivots to 0 (a covariance is positive definite up to rounding).
fn lower_cholesky(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let mut d = a[j * n + j];
        for p in 0..j {
            d -= l[j * n + p] * l[j * n + p];
        }
        let d = if d > 0.0 { d.sqrt() } else { 0.0 };
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for p in 0..j {
                s -= l[i * n + p] * l[j * n + p];
            }
            l[i * n + j] = if d > 0.0 { s / d } else { 0.0 };
        }
    }
    l
}
