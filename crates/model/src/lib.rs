//! The PCA morphable model of CAFM (paper §2.2, eq. 2): `S(α) = S̄ + Σ αᵢ sᵢ`.
//!
//! Loads the released CAFM folder (`meanFace.npy`, `PCA.npy`, `shapeEV.npy`,
//! `mesh.npy`) and the project's own versioned model file, evaluates shapes and
//! landmark positions, samples coefficients with a stated spread, and holds the
//! landmark schemes (named landmarks, each a weighted combination of vertices).

use std::path::PathBuf;

pub use cafm_mesh::TriMesh;

/// Errors of the model crate; each names the file and what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A `.npy` file is malformed or not what the model needs.
    #[error("{path}: {message}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// What was expected and what was found.
        message: String,
    },
    /// An array holds NaN or infinity.
    #[error("{path}: non-finite value at element {index}")]
    NotFinite {
        /// The file (or the name of the array when built in memory).
        path: PathBuf,
        /// Flat element index.
        index: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("{path}: triangle {triangle} has vertex index {index} ≥ vertex count {vertices}")]
    TriangleIndex {
        /// The file.
        path: PathBuf,
        /// Triangle number.
        triangle: usize,
        /// Offending index.
        index: i64,
        /// Number of vertices.
        vertices: usize,
    },
    /// A project model file is wrong, truncated, or from a future version.
    #[error("{path}: {message}")]
    ModelFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A landmark scheme is invalid.
    #[error("landmark scheme {scheme}{}: {message}", .path.as_ref().map(|p| format!(" ({})", p.display())).unwrap_or_default())]
    Scheme {
        /// Scheme name.
        scheme: String,
        /// The scheme file, if read from one.
        path: Option<PathBuf>,
        /// What is wrong, naming the landmark.
        message: String,
    },
    /// Coefficients of the wrong length or value.
    #[error("coefficients: {message}")]
    Coefficients {
        /// What is wrong.
        message: String,
    },
    /// Arrays given to [`MorphableModel::new`] do not fit together.
    #[error("model arrays: {message}")]
    Shape {
        /// What is wrong.
        message: String,
    },
}

/// A shape: one 3D position per model vertex, in the model frame (y up, face towards +z).
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
}

/// One named landmark: a weighted combination `Σ w·vertex` (weights sum to 1).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Landmark {
    /// Name, unique within its scheme (e.g. `left_eye`).
    pub name: String,
    /// `(vertex index, weight)` pairs.
    pub weights: Vec<(u32, f64)>,
}

/// A named, ordered set of landmarks (data, not code): `cafm13`, `cat9`, or a user's file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LandmarkScheme {
    /// Scheme name.
    pub name: String,
    /// Landmarks in the order observations are given.
    pub landmarks: Vec<Landmark>,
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

/// How [`MorphableModel::sample`] draws coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Spread {
    /// `αᵢ ~ N(0, σᵢ²)`: the model's own σ. Plausible for models built by this project;
    /// for the released CAFM model σ is only eq. 8's regulariser scale and samples break.
    Sigma,
    /// `αᵢ ~ N(0, s²)` for every component: `s = 1/√50 ≈ 0.14` gives plausible CAFM faces.
    Isotropic(f64),
}

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// Free text: "CAFM release", "built by cafm build-model from 50 meshes", …
    pub description: String,
    /// The path it was loaded from, if any.
    pub path: Option<PathBuf>,
    /// SHA-256 (hex) of the loaded bytes (all release files concatenated in a fixed order).
    pub sha256: Option<String>,
}

/// A linear shape model (eq. 2): mean, general (not necessarily orthonormal) basis, σ,
/// triangles and landmark schemes.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphableModel {
    mean: Vec<[f64; 3]>,
    /// Row-major `K × 3n`: row i is component sᵢ, xyz interleaved (as `PCA.npy`).
    basis: Vec<f64>,
    sigma: Vec<f64>,
    triangles: Vec<[u32; 3]>,
    schemes: Vec<LandmarkScheme>,
    provenance: Provenance,
}

impl MorphableModel {
    /// Builds a model from arrays, checking sizes, finiteness and triangle indices.
    pub fn new(
        mean: Vec<[f64; 3]>,
        basis: Vec<f64>,
        sigma: Vec<f64>,
        triangles: Vec<[u32; 3]>,
        provenance: Provenance,
    ) -> Result<Self, ModelError> {
        let _ = (mean, basis, sigma, triangles, provenance);
        todo!()
    }

    /// Loads the released CAFM folder (see the README's model section); ships `cafm13`
    /// and `cat9` schemes with it.
    pub fn load_cafm_release(dir: &std::path::Path) -> Result<Self, ModelError> {
        let _ = dir;
        todo!()
    }

    /// Loads a release folder or a project model file, whichever `path` is.
    pub fn load(path: &std::path::Path) -> Result<Self, ModelError> {
        let _ = path;
        todo!()
    }

    /// Reads the project's model file (magic header, version, bincode body).
    pub fn read_model_file(path: &std::path::Path) -> Result<Self, ModelError> {
        let _ = path;
        todo!()
    }

    /// Writes the project's model file atomically.
    pub fn write_model_file(&self, path: &std::path::Path) -> Result<(), ModelError> {
        let _ = path;
        todo!()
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
    pub fn component(&self, i: usize) -> &[f64] {
        let n3 = 3 * self.mean.len();
        &self.basis[i * n3..(i + 1) * n3]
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
        let _ = scheme;
        todo!()
    }

    /// `S(α) = S̄ + Σ αᵢ sᵢ` (eq. 2). `alpha` may be shorter than K (missing are 0).
    pub fn shape(&self, alpha: &[f64]) -> Result<Shape, ModelError> {
        let _ = alpha;
        todo!()
    }

    /// The shape as a mesh with the model's triangles.
    pub fn mesh(&self, alpha: &[f64]) -> Result<TriMesh, ModelError> {
        let _ = alpha;
        todo!()
    }

    /// Positions of a scheme's landmarks on `S(α)`.
    pub fn landmarks(&self, scheme: &LandmarkScheme, alpha: &[f64]) -> Result<Vec<[f64; 3]>, ModelError> {
        let _ = (scheme, alpha);
        todo!()
    }

    /// Mean and basis rows of a scheme's landmarks, for fitting.
    pub fn landmark_basis(&self, scheme: &LandmarkScheme) -> Result<LandmarkBasis, ModelError> {
        let _ = scheme;
        todo!()
    }

    /// Seeded coefficients drawn with the stated spread.
    pub fn sample(&self, seed: u64, spread: Spread) -> Vec<f64> {
        let _ = (seed, spread);
        todo!()
    }
}

impl LandmarkScheme {
    /// Reads a scheme from JSON or TOML (by extension) and validates it for `vertex_count`.
    pub fn read(path: &std::path::Path, vertex_count: usize) -> Result<Self, ModelError> {
        let _ = (path, vertex_count);
        todo!()
    }
    /// Checks names are unique and non-empty, weights finite and summing to 1, indices in range.
    pub fn validate(&self, vertex_count: usize) -> Result<(), ModelError> {
        let _ = vertex_count;
        todo!()
    }
    /// Index of the landmark named `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.landmarks.iter().position(|l| l.name == name)
    }
    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.landmarks.len()
    }
    /// True if the scheme has no landmarks.
    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }
}
