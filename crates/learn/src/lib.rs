//! Building a morphable model from meshes in dense correspondence (CAFM §2.1–2.2),
//! measuring it and exporting it (the project's demo model is built with it in `cafm-demo`).
//!
//! The pipeline of `cargo xtask build-model`:
//! 1. [`MeshSet::read_dir`]: every OBJ/PLY/glTF mesh of a folder (sorted by name),
//!    checked for dense correspondence (same vertex count, same triangles).
//! 2. [`generalised_procrustes`]: align the shapes (rotation + translation, plus scale
//!    for [`Alignment::Similarity`], which normalises size as the paper does).
//! 3. [`Pca::new`]: a thin SVD of the centred `m × 3n` data matrix (never the
//!    `3n × 3n` covariance), keeping [`Components`].
//! 4. [`build_model`]: the [`MorphableModel`](cafm_model::MorphableModel) of eq. 2,
//!    `S(α) = S̄ + Σ αᵢ sᵢ`.
//!
//! **Basis and σ convention** of models built here: basis rows sᵢ are the *unit*
//! principal directions (right singular vectors of the centred data matrix, so the
//! rows are orthonormal), and `σᵢ = dᵢ/√(m−1)` where dᵢ is the i-th singular value:
//! σᵢ² is the training variance along sᵢ. So `αᵢ ~ N(0, σᵢ²)` gives plausible shapes
//! (`Spread::Sigma`), and σ is also the natural regulariser scale of eq. 8. The
//! released CAFM model does not follow this (its rows are not unit, its σ is not
//! the data spread).
//!
//! Quality measures ([`quality_report`]) are those of Styner et al. (2003) and Booth
//! et al. (2016): compactness, generalisation (leave-one-out) and specificity.

mod align;
mod error;
mod export;
mod input;
mod linalg;
mod model;
mod pca;
mod quality;

pub use align::{Alignment, Transform, generalised_procrustes, procrustes};
pub use error::BuildError;
pub use export::{export_gltf, morph_scale, morph_targets};
pub use input::MeshSet;
pub use linalg::principal_angles;
pub use model::{BuildOptions, BuildSummary, build_model};
pub use pca::{Components, Pca};
pub use quality::{
    QualityOptions, QualityReport, compactness, generalisation, mean_vertex_distance,
    quality_report, specificity,
};
