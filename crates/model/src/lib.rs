//! The PCA morphable model of CAFM (paper §2.2, eq. 2): `S(α) = S̄ + Σ αᵢ sᵢ`.
//!
//! Loads the released CAFM folder (`meanFace.npy`, `PCA.npy`, `shapeEV.npy`,
//! `mesh.npy`) and the project's own versioned model file, evaluates shapes and
//! landmark positions, samples coefficients with a stated spread, and holds the
//! landmark schemes (named landmarks, each a weighted combination of vertices).
//!
//! ```no_run
//! use cafm_model::{CAFM_PLAUSIBLE_SPREAD, MorphableModel, Spread};
//!
//! let dir = std::env::var_os("CAFM_MODEL_DIR").expect("CAFM_MODEL_DIR");
//! let model = MorphableModel::load(dir.as_ref())?; // release folder or model file
//! let alpha = model.sample(7, Spread::Isotropic(CAFM_PLAUSIBLE_SPREAD));
//! let mesh = model.mesh(&alpha)?; // S(α), eq. 2, with the release's triangles
//! let cat9 = model.scheme("cat9").expect("ships with the release");
//! let points = model.landmarks(cat9, &alpha)?; // 9 positions on S(α)
//! # let _ = (mesh, points);
//! # Ok::<(), cafm_model::ModelError>(())
//! ```

mod error;
mod file;
mod model;
mod npy;
mod release;
mod sample;
mod scheme;

pub use cafm_trimesh::MAX_ABS_COORDINATE;
pub use cafm_trimesh::TriMesh;
pub use error::{ArrayProblem, LandmarkAt, ModelError, ModelFileProblem, SchemeProblem};
pub use file::{MODEL_FILE_MAGIC, MODEL_FILE_VERSION};
pub use model::{LandmarkBasis, MorphableModel, Provenance, Shape, SigmaMeaning};
pub use release::{CAFM_RELEASE_FILES, CAFM_VERTEX_COUNT};
pub use sample::{CAFM_PLAUSIBLE_SPREAD, Spread};
pub use scheme::{
    BUILTIN_SCHEMES, Landmark, LandmarkNoise, LandmarkScheme, MIRROR, SchemeFile, SymmetricPart,
    Symmetry, WEIGHT_SUM_TOLERANCE,
};
