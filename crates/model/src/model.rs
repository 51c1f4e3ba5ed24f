//! The linear shape model of eq. 2 and its evaluation.

use std::path::{Path, PathBuf};

use cafm_trimesh::{MAX_ABS_COORDINATE, TriMesh};

use crate::error::{ArrayProblem, ModelError};
use crate::npy::check_finite;
use crate::scheme::LandmarkScheme;

/// A shape: one 3D position per model vertex, in the model frame (y up, face towards +z).
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
}

/// The part of the model a fitter needs for one scheme: the mean landmark positions and
/// the landmark rows of the basis, `X_j(α) = mean[j] + Σ_k basis[3j+c][k]·α_k`.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkBasis {
    /// Mean position of each landmark.
    pub mean: Vec<[f64; 3]>,
    /// Row-major `(3·N) × K`: row `3j + c` is coordinate c of landmark j.
    pub basis: Vec<f64>,
    /// Number of components K.
    pub components: usize,
    /// σ of each component (regulariser scale of eq. 8).
    pub sigma: Vec<f64>,
}

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// Free text: "CAFM release", "built by cafm build-model from 50 meshes", …
    pub description: String,
    /// The path it was loaded from, if any.
    pub path: Option<PathBuf>,
    /// SHA-256 (hex) of the loaded bytes: the four release files concatenated in
    /// [`CAFM_RELEASE_FILES`](crate::CAFM_RELEASE_FILES) order, or the whole model file.
    pub sha256: Option<String>,
}

/// A linear shape model (eq. 2): mean, general (not necessarily orthonormal) basis, σ,
/// triangles and landmark schemes.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphableModel {
    pub(crate) mean: Vec<[f64; 3]>,
    /// Row-major `K × 3n`: row i is component sᵢ, xyz interleaved (as `PCA.npy`).
    pub(crate) basis: Vec<f64>,
    pub(crate) sigma: Vec<f64>,
    pub(crate) triangles: Vec<[u32; 3]>,
    pub(crate) schemes: Vec<LandmarkScheme>,
    pub(crate) provenance: Provenance,
    pub(crate) sigma_meaning: SigmaMeaning,
}

/// What a model's σ means. Both the sampler's plausible spread and the natural λ of eq. 8
/// depend on it, so the model says which it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[non_exhaustive]
pub enum SigmaMeaning {
    /// σᵢ is the standard deviation of αᵢ over the training shapes (models built by
    /// cafm-build): `αᵢ ~ N(0, σᵢ²)` gives plausible shapes, and eq. 8 with λ = σ_noise²
    /// (pixels²) is the maximum-a-posteriori fit under Gaussian landmark noise.
    #[default]
    DataSpread,
    /// σᵢ only scales eq. 8's regulariser (the CAFM release, whose `shapeEV.npy` is not the
    /// data's spread): sample with [`crate::CAFM_PLAUSIBLE_SPREAD`] instead, and use the
    /// paper's λ = 3000.
    RegulariserScale,
}

fn arrays_err(problem: ArrayProblem) -> ModelError {
    ModelError::Arrays { problem }
}

impl MorphableModel {
    /// Builds a model from arrays, checking sizes, finiteness and triangle indices.
    ///
    /// `mean` has n ≥ 1 vertices; `basis` is row-major `K × 3n` (row i is component sᵢ,
    /// xyz interleaved); `sigma` has K entries, all finite and > 0 (eq. 8's scale).
    /// Errors name the array (`mean`, `basis`, `sigma`, `triangles`) as the path.
    pub fn new(
        mean: Vec<[f64; 3]>,
        basis: Vec<f64>,
        sigma: Vec<f64>,
        triangles: Vec<[u32; 3]>,
        provenance: Provenance,
    ) -> Result<Self, ModelError> {
        let n = mean.len();
        if n == 0 {
            return Err(arrays_err(ArrayProblem::EmptyMean));
        }
        let k = sigma.len();
        let expected = k.checked_mul(3 * n);
        if expected != Some(basis.len()) {
            return Err(arrays_err(ArrayProblem::BasisLength {
                values: basis.len(),
                components: k,
                per_component: 3 * n,
                expected,
            }));
        }
        check_finite(Path::new("mean"), mean.as_flattened())?;
        check_finite(Path::new("basis"), &basis)?;
        check_finite(Path::new("sigma"), &sigma)?;
        if let Some((i, s)) = sigma.iter().enumerate().find(|(_, s)| **s <= 0.0) {
            return Err(arrays_err(ArrayProblem::NonPositiveSigma {
                index: i,
                value: *s,
            }));
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(ModelError::TriangleIndex {
                    path: PathBuf::from("triangles"),
                    triangle: t,
                    index: i64::from(i),
                    vertices: n,
                });
            }
        }
        Ok(MorphableModel {
            mean,
            basis,
            sigma,
            triangles,
            schemes: Vec::new(),
            provenance,
            sigma_meaning: SigmaMeaning::DataSpread,
        })
    }

    /// Loads a release folder ([`MorphableModel::load_cafm_release`]) if `path` is a
    /// directory, else a project model file ([`MorphableModel::read_model_file`]).
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let meta = std::fs::metadata(path).map_err(|e| ModelError::io(path, e))?;
        if meta.is_dir() {
            Self::load_cafm_release(path)
        } else {
            Self::read_model_file(path)
        }
    }

    /// Number of vertices n.
    pub fn vertex_count(&self) -> usize {
        self.mean.len()
    }
    /// Number of components K.
    pub fn component_count(&self) -> usize {
        self.sigma.len()
    }
    /// Mean shape S̄.
    pub fn mean(&self) -> &[[f64; 3]] {
        &self.mean
    }
    /// Component i as 3n interleaved values.
    ///
    /// # Panics
    /// If `i ≥ K` (a programming error, like slice indexing).
    pub fn component(&self, i: usize) -> &[f64] {
        let n3 = 3 * self.mean.len();
        &self.basis[i * n3..(i + 1) * n3]
    }
    /// The whole basis, row-major `K × 3n` (row i is component sᵢ, xyz interleaved).
    pub fn basis(&self) -> &[f64] {
        &self.basis
    }
    /// σᵢ of every component.
    pub fn sigma(&self) -> &[f64] {
        &self.sigma
    }
    /// Triangles (0-based, counter-clockwise from outside).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Where the model came from.
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }
    /// What σ means for this model ([`MorphableModel::new`] assumes the data's spread).
    pub fn sigma_meaning(&self) -> SigmaMeaning {
        self.sigma_meaning
    }
    /// The model with σ declared to mean `meaning`.
    pub fn with_sigma_meaning(mut self, meaning: SigmaMeaning) -> Self {
        self.sigma_meaning = meaning;
        self
    }
    /// The landmark schemes the model carries.
    pub fn schemes(&self) -> &[LandmarkScheme] {
        &self.schemes
    }
    /// The scheme named `name`.
    pub fn scheme(&self, name: &str) -> Option<&LandmarkScheme> {
        self.schemes.iter().find(|s| s.name == name)
    }
    /// Adds (or replaces by name) a scheme after validating it against this model.
    pub fn add_scheme(&mut self, scheme: LandmarkScheme) -> Result<(), ModelError> {
        scheme.validate(self.vertex_count())?;
        match self.schemes.iter_mut().find(|s| s.name == scheme.name) {
            Some(slot) => *slot = scheme,
            None => self.schemes.push(scheme),
        }
        Ok(())
    }

    fn check_alpha(&self, alpha: &[f64]) -> Result<(), ModelError> {
        let k = self.component_count();
        if alpha.len() > k {
            return Err(ModelError::TooManyCoefficients {
                given: alpha.len(),
                components: k,
            });
        }
        if let Some((index, &value)) = alpha.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(ModelError::NonFiniteCoefficient { index, value });
        }
        Ok(())
    }

    /// `S(α) = S̄ + Σ αᵢ sᵢ` (eq. 2). `alpha` may be shorter than K (missing are 0);
    /// longer than K or non-finite is an error, and so is a shape with a coordinate beyond
    /// ±[`MAX_ABS_COORDINATE`] (or not finite): coefficients that large make no real mesh,
    /// and a model could not be learnt from it ([`ModelError::ShapeOutOfRange`]).
    ///
    /// Components with αᵢ = 0 are skipped, so `shape(&[])` is the mean bit for bit and
    /// `shape(eᵢ)` is `S̄ + sᵢ` with a single rounding per coordinate.
    pub fn shape(&self, alpha: &[f64]) -> Result<Shape, ModelError> {
        self.check_alpha(alpha)?;
        let mut flat = self.mean.as_flattened().to_vec();
        for (i, &a) in alpha.iter().enumerate() {
            if a == 0.0 {
                continue;
            }
            for (x, &s) in flat.iter_mut().zip(self.component(i)) {
                *x += a * s;
            }
        }
        // One pass without branches (so it vectorises; NaN and ±∞ fail `<=` too) beside
        // the K·3n multiply-adds above; the coordinate at fault is sought only on failure.
        let in_range = flat
            .iter()
            .fold(true, |ok, x| ok & (x.abs() <= MAX_ABS_COORDINATE));
        if !in_range
            && let Some(i) = flat
                .iter()
                .position(|x| x.is_nan() || x.abs() > MAX_ABS_COORDINATE)
        {
            return Err(ModelError::ShapeOutOfRange {
                vertex: i / 3,
                axis: i % 3,
                value: flat[i],
                limit: MAX_ABS_COORDINATE,
            });
        }
        let vertices = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        Ok(Shape { vertices })
    }

    /// The shape `S(α)` (eq. 2) as a mesh with the model's triangles.
    pub fn mesh(&self, alpha: &[f64]) -> Result<TriMesh, ModelError> {
        let shape = self.shape(alpha)?;
        Ok(TriMesh {
            positions: shape.vertices,
            triangles: self.triangles.clone(),
        })
    }

    /// Positions `X_j(α) = Σ_v w_jv S(α)_v` of a scheme's landmarks on `S(α)` (eq. 2).
    pub fn landmarks(
        &self,
        scheme: &LandmarkScheme,
        alpha: &[f64],
    ) -> Result<Vec<[f64; 3]>, ModelError> {
        scheme.validate(self.vertex_count())?;
        let shape = self.shape(alpha)?;
        Ok(scheme
            .landmarks
            .iter()
            .map(|l| combine(&l.weights, |v| shape.vertices[v]))
            .collect())
    }

    /// Mean and basis rows of a scheme's landmarks, for fitting: row `3j + c`, column k is
    /// `Σ_v w_jv · s_k[3v + c]`, so `X_j(α) = mean[j] + Σ_k basis[3j+c][k] α_k` (eq. 2
    /// restricted to the landmarks).
    pub fn landmark_basis(&self, scheme: &LandmarkScheme) -> Result<LandmarkBasis, ModelError> {
        scheme.validate(self.vertex_count())?;
        let k = self.component_count();
        let mean = scheme
            .landmarks
            .iter()
            .map(|l| combine(&l.weights, |v| self.mean[v]))
            .collect();
        let mut basis = vec![0.0; 3 * scheme.len() * k];
        for (j, l) in scheme.landmarks.iter().enumerate() {
            for i in 0..k {
                let comp = self.component(i);
                let p = combine(&l.weights, |v| {
                    [comp[3 * v], comp[3 * v + 1], comp[3 * v + 2]]
                });
                for (c, value) in p.into_iter().enumerate() {
                    basis[(3 * j + c) * k + i] = value;
                }
            }
        }
        Ok(LandmarkBasis {
            mean,
            basis,
            components: k,
            sigma: self.sigma.clone(),
        })
    }
}

/// `Σ w·p(v)`; a single weight-1 vertex is returned exactly.
fn combine(weights: &[(u32, f64)], p: impl Fn(usize) -> [f64; 3]) -> [f64; 3] {
    if let [(v, w)] = weights
        && *w == 1.0
    {
        return p(*v as usize);
    }
    let mut out = [0.0; 3];
    for &(v, w) in weights {
        let q = p(v as usize);
        for c in 0..3 {
            out[c] += w * q[c];
        }
    }
    out
}
