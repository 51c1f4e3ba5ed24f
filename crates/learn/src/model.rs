//! From a mesh set to a morphable model (align, PCA, package).

use cafm_model::{MorphableModel, Provenance};

use crate::align::{Alignment, generalised_procrustes};
use crate::error::BuildError;
use crate::input::MeshSet;
use crate::pca::{Components, Pca};

/// Options of [`build_model`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BuildOptions {
    /// Alignment before PCA.
    pub alignment: Alignment,
    /// Components to keep.
    pub components: Components,
}

/// What a build did, for reports and the model's provenance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BuildSummary {
    /// Number of meshes m.
    pub meshes: usize,
    /// Vertices per mesh n.
    pub vertices: usize,
    /// Alignment used.
    pub alignment: Alignment,
    /// Components kept K.
    pub components: usize,
    /// Fraction of the total variance kept.
    pub variance_kept: f64,
    /// Total variance of the aligned training shapes (`Σ dᵢ²/(m−1)`).
    pub total_variance: f64,
}

impl BuildSummary {
    /// The provenance description: fixed text, then `key=value` pairs separated by
    /// `"; "` that [`BuildSummary::parse`] reads back.
    pub fn description(&self) -> String {
        format!(
            "built by cafm-learn from meshes in dense correspondence (basis rows: unit principal \
             directions; sigma_i = s_i/sqrt(m-1), so alpha ~ N(0, sigma^2) gives plausible shapes); \
             meshes={}; vertices={}; align={}; components={}; variance_kept={:.6}; total_variance={:e}",
            self.meshes,
            self.vertices,
            self.alignment,
            self.components,
            self.variance_kept,
            self.total_variance
        )
    }

    /// Reads the `key=value` pairs of a [`BuildSummary::description`]; `None` if the
    /// text was not written by this crate (e.g. the CAFM release).
    pub fn parse(description: &str) -> Option<Self> {
        let get = |key: &str| {
            description
                .split("; ")
                .find_map(|kv| kv.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
        };
        Some(Self {
            meshes: get("meshes")?.parse().ok()?,
            vertices: get("vertices")?.parse().ok()?,
            alignment: get("align")?.parse().ok()?,
            components: get("components")?.parse().ok()?,
            variance_kept: get("variance_kept")?.parse().ok()?,
            total_variance: get("total_variance")?.parse().ok()?,
        })
    }
}

/// Builds the morphable model (eq. 2) of a mesh set: [`generalised_procrustes`], then
/// [`Pca::new`]; the model's mean, basis and σ are the PCA's (see the crate docs for
/// the convention), its triangles the set's, and its provenance says how it was built.
pub fn build_model(
    set: &MeshSet,
    options: &BuildOptions,
) -> Result<(MorphableModel, BuildSummary), BuildError> {
    let (pca, summary) = build_pca(set, options)?;
    let model = MorphableModel::new(
        pca.mean,
        pca.basis,
        pca.sigma,
        set.triangles.clone(),
        Provenance {
            description: summary.description(),
            path: None,
            sha256: None,
        },
    )?;
    Ok((model, summary))
}

/// Alignment and PCA of a set, without packaging (used by leave-one-out too).
pub(crate) fn build_pca(
    set: &MeshSet,
    options: &BuildOptions,
) -> Result<(Pca, BuildSummary), BuildError> {
    let aligned = generalised_procrustes(&set.shapes, options.alignment, &set.names())?;
    let pca = Pca::new(&aligned, options.components)?;
    let summary = BuildSummary {
        meshes: set.len(),
        vertices: set.vertex_count(),
        alignment: options.alignment,
        components: pca.component_count(),
        variance_kept: pca.variance_kept(),
        total_variance: pca.total_variance,
    };
    Ok((pca, summary))
}
