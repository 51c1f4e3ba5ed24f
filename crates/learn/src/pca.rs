//! PCA by a thin SVD of the centred data matrix (paper §2.2).

use crate::align::mean_shape;
use crate::error::BuildError;
use crate::linalg::{dot, numerical_rank, thin_svd_values_vt};

/// How many principal components to keep.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Components {
    /// Exactly this many (at most the data's numerical rank, ≤ m − 1).
    Count(usize),
    /// The fewest whose cumulative variance reaches this fraction of the total, in (0, 1].
    Variance(f64),
}

impl Default for Components {
    fn default() -> Self {
        Self::Variance(0.98)
    }
}

/// A principal component analysis of m aligned shapes.
///
/// With the centred data matrix `D` (`m × 3n`, row i = shape i − mean) and its thin
/// SVD `D = U·diag(d)·Vᵀ`: basis row i is the i-th right singular vector (unit, rows
/// orthonormal), `σᵢ = dᵢ/√(m−1)` (the standard deviation of the training shapes
/// along it), the total variance is `Σ dᵢ²/(m−1)` over all components.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    /// The mean shape.
    pub mean: Vec<[f64; 3]>,
    /// Row-major `K × 3n`: the kept unit principal directions, xyz interleaved.
    pub basis: Vec<f64>,
    /// σᵢ of each kept component (non-increasing).
    pub sigma: Vec<f64>,
    /// Every numerically non-zero singular value dᵢ of the centred data matrix.
    pub singular_values: Vec<f64>,
    /// Total variance of the training shapes, `Σ dᵢ²/(m−1)`.
    pub total_variance: f64,
    /// Number of training shapes m.
    pub meshes: usize,
}

impl Pca {
    /// PCA of `shapes` (equal vertex counts, at least two), keeping `components`.
    ///
    /// Singular values below `d₀·ε·max(m, 3n)` are rounding noise of a rank-deficient
    /// data matrix and never kept. Each direction's sign is fixed so that its
    /// largest-magnitude entry is positive, making the output deterministic.
    pub fn new(shapes: &[Vec<[f64; 3]>], components: Components) -> Result<Self, BuildError> {
        let m = shapes.len();
        if m < 2 {
            return Err(BuildError::TooFewMeshes {
                source_name: "PCA".into(),
                found: m,
                needed: 2,
            });
        }
        match components {
            Components::Count(0) => {
                return Err(BuildError::NoComponents);
            }
            Components::Variance(v) if !(v > 0.0 && v <= 1.0) => {
                return Err(BuildError::VarianceRange { value: v });
            }
            _ => {}
        }
        let mean = mean_shape(shapes);
        let cols = 3 * mean.len();
        let mut data = Vec::with_capacity(m * cols);
        for s in shapes {
            for (p, q) in s.iter().zip(&mean) {
                data.extend_from_slice(&[p[0] - q[0], p[1] - q[1], p[2] - q[2]]);
            }
        }
        let (d, mut vt) = thin_svd_values_vt(&data, m, cols, "PCA of the data matrix")?;
        let rank = numerical_rank(&d, m, cols).min(m - 1);
        if rank == 0 {
            return Err(BuildError::NoVariation { meshes: m });
        }
        let d = d[..rank].to_vec();
        let denom = (m - 1) as f64;
        let cumulative: Vec<f64> = d
            .iter()
            .scan(0.0, |acc, x| {
                *acc += x * x;
                Some(*acc)
            })
            .collect();
        // The prefix sum over all components is the total, so Variance(1.0) keeps all.
        let total = cumulative[rank - 1];
        let k = match components {
            Components::Count(k) if k > rank => {
                return Err(BuildError::TooManyComponents {
                    requested: k,
                    available: rank,
                });
            }
            Components::Count(k) => k,
            Components::Variance(v) => cumulative
                .iter()
                .position(|&c| c >= v * total)
                .map_or(rank, |i| i + 1),
        };
        vt.truncate(k * cols);
        for row in vt.chunks_mut(cols) {
            let big = row
                .iter()
                .copied()
                .fold(0.0f64, |a, x| if x.abs() > a.abs() { x } else { a });
            if big < 0.0 {
                row.iter_mut().for_each(|x| *x = -*x);
            }
        }
        Ok(Self {
            mean,
            basis: vt,
            sigma: d[..k].iter().map(|x| x / denom.sqrt()).collect(),
            total_variance: total / denom,
            singular_values: d,
            meshes: m,
        })
    }

    /// Number of kept components K.
    pub fn component_count(&self) -> usize {
        self.sigma.len()
    }

    /// Fraction of the total variance the kept components explain.
    pub fn variance_kept(&self) -> f64 {
        self.sigma.iter().map(|s| s * s).sum::<f64>() / self.total_variance
    }

    /// Coefficients of `shape` on the first `k` components: `αᵢ = sᵢ·(x − S̄)`, the
    /// least-squares projection because the rows are orthonormal.
    pub fn project(&self, shape: &[[f64; 3]], k: usize) -> Vec<f64> {
        project(&self.mean, &self.basis, shape, k)
    }
}

/// `αᵢ = sᵢ·(x − mean)` for the first `k` rows of an orthonormal row basis.
pub(crate) fn project(mean: &[[f64; 3]], basis: &[f64], shape: &[[f64; 3]], k: usize) -> Vec<f64> {
    let centred: Vec<f64> = shape
        .iter()
        .zip(mean)
        .flat_map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
        .collect();
    let cols = centred.len();
    basis
        .chunks(cols.max(1))
        .take(k)
        .map(|row| dot(row, &centred))
        .collect()
}

/// `mean + Σ αᵢ·rowᵢ` (eq. 2).
pub(crate) fn reconstruct(mean: &[[f64; 3]], basis: &[f64], alpha: &[f64]) -> Vec<[f64; 3]> {
    let cols = 3 * mean.len();
    let mut out: Vec<f64> = mean.iter().flatten().copied().collect();
    for (row, a) in basis.chunks(cols.max(1)).zip(alpha) {
        for (o, b) in out.iter_mut().zip(row) {
            *o += a * b;
        }
    }
    out.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}
