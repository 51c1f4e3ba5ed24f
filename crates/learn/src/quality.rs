//! The standard quality measures of a 3D morphable model (Styner et al. 2003;
//! Booth et al. 2016): compactness, generalisation and specificity.

use std::fmt::Write as _;

use cafm_model::MorphableModel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::align::{Alignment, generalised_procrustes, procrustes};
use crate::error::BuildError;
use crate::input::MeshSet;
use crate::model::{BuildOptions, BuildSummary, build_pca};
use crate::pca::{Components, Pca, reconstruct};

/// Options of [`quality_report`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityOptions {
    /// Alignment for rebuilding (generalisation) and for bringing the training meshes
    /// into the model frame; `None` takes the one the model records, else similarity.
    pub alignment: Option<Alignment>,
    /// Random samples per component count for specificity.
    pub samples: usize,
    /// Seed of the specificity samples.
    pub seed: u64,
}

impl Default for QualityOptions {
    fn default() -> Self {
        Self {
            alignment: None,
            samples: 200,
            seed: 1,
        }
    }
}

/// The measures of one model, per number of components k.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct QualityReport {
    /// The model's provenance description.
    pub description: String,
    /// Vertices n.
    pub vertices: usize,
    /// Components K.
    pub components: usize,
    /// Training meshes evaluated against, if any.
    pub meshes: Option<usize>,
    /// Alignment used for the mesh-based measures.
    pub alignment: Option<Alignment>,
    /// Compactness: `compactness[k−1]` is the fraction of variance the first k
    /// components explain, of the total named by `compactness_of`.
    pub compactness: Vec<f64>,
    /// What the compactness fractions are relative to.
    pub compactness_of: String,
    /// Generalisation: `generalisation[k]` is the leave-one-out mean per-vertex error
    /// with k components (k = 0 is the mean shape alone), in model units.
    pub generalisation: Option<Vec<f64>>,
    /// Specificity: `specificity[k]` is the mean, over random samples with k
    /// components, of the mean per-vertex distance to the nearest training mesh.
    pub specificity: Option<Vec<f64>>,
    /// Samples per k for specificity.
    pub specificity_samples: usize,
    /// Seed of the specificity samples.
    pub seed: u64,
    /// What was and was not measured, and why.
    pub notes: Vec<String>,
}

impl QualityReport {
    /// The report as a text table, one row per component count.
    pub fn table(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "model: {}", self.description);
        let _ = writeln!(
            t,
            "vertices {}, components {}",
            self.vertices, self.components
        );
        for n in &self.notes {
            let _ = writeln!(t, "note: {n}");
        }
        let _ = writeln!(t, "compactness relative to {}", self.compactness_of);
        let _ = writeln!(
            t,
            "{:>4} {:>12} {:>15} {:>12}",
            "k", "compactness", "generalisation", "specificity"
        );
        let rows = self.components + 1;
        let cell = |v: Option<&Vec<f64>>, k: usize| {
            v.and_then(|v| v.get(k))
                .map_or_else(|| "-".to_owned(), |x| format!("{x:.6}"))
        };
        for k in 0..rows {
            let c = if k == 0 {
                "0".to_owned()
            } else {
                format!("{:.6}", self.compactness[k - 1])
            };
            let _ = writeln!(
                t,
                "{k:>4} {c:>12} {:>15} {:>12}",
                cell(self.generalisation.as_ref(), k),
                cell(self.specificity.as_ref(), k)
            );
        }
        t
    }
}

/// Mean over vertices of the Euclidean distance between corresponding vertices.
pub fn mean_vertex_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum();
    sum / a.len().max(1) as f64
}

/// True if the basis rows are orthonormal to a tolerance covering `f32`-rounded
/// storage (1e-6), as for every model built by this crate.
fn has_orthonormal_rows(model: &MorphableModel) -> bool {
    let k = model.component_count();
    (0..k).all(|i| {
        (i..k).all(|j| {
            let d: f64 = model
                .component(i)
                .iter()
                .zip(model.component(j))
                .map(|(a, b)| a * b)
                .sum();
            (d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-6
        })
    })
}

/// Compactness `C(k) = Σ_{i≤k} σᵢ²‖sᵢ‖² / total` for k = 1..K: the variance of
/// `αᵢsᵢ` with `αᵢ ~ N(0, σᵢ²)` (for models built here ‖sᵢ‖ = 1, so this is Σ σᵢ²).
/// `total` is the training data's total variance when known; `None` uses the
/// model's retained variance (the last entry is then 1 by construction).
pub fn compactness(model: &MorphableModel, total: Option<f64>) -> Vec<f64> {
    let var: Vec<f64> = (0..model.component_count())
        .map(|i| model.sigma()[i].powi(2) * model.component(i).iter().map(|x| x * x).sum::<f64>())
        .collect();
    let total = total.unwrap_or_else(|| var.iter().sum());
    var.iter()
        .scan(0.0, |acc, v| {
            *acc += v;
            Some(*acc / total)
        })
        .collect()
}

/// Generalisation: for each training mesh i, rebuild the model without it (alignment
/// and PCA), align mesh i to that model's mean, project it onto the first k
/// components and measure the mean per-vertex error of the reconstruction; the
/// result's entry k (0..=max_k) is the average over i. The leave-one-out models
/// have at most m − 2 components; larger k use all of them.
pub fn generalisation(
    set: &MeshSet,
    alignment: Alignment,
    max_k: usize,
) -> Result<Vec<f64>, BuildError> {
    let m = set.len();
    if m < 3 {
        return Err(BuildError::TooFewMeshes {
            source_name: "generalisation".into(),
            found: m,
            needed: 3,
        });
    }
    let names = set.names();
    let mut sum = vec![0.0; max_k + 1];
    for (i, (shape, name)) in set.shapes.iter().zip(&names).enumerate() {
        let options = BuildOptions {
            alignment,
            components: Components::Variance(1.0),
        };
        let (pca, _) = build_pca(&set.without(i), &options)?;
        let t = procrustes(shape, &pca.mean, alignment, name)?;
        let held_out = t.apply_all(shape);
        let alpha = pca.project(&held_out, max_k.min(pca.component_count()));
        for (k, s) in sum.iter_mut().enumerate() {
            let recon = reconstruct(&pca.mean, &pca.basis, &alpha[..k.min(alpha.len())]);
            *s += mean_vertex_distance(&recon, &held_out);
        }
    }
    Ok(sum.into_iter().map(|s| s / m as f64).collect())
}

/// Specificity: `samples` random shapes per k with `αᵢ ~ N(0, σᵢ²)` (seeded; the same
/// draws for every k, truncated to k components, so the curve is not noisier than
/// the measure), each compared with the nearest training mesh by mean per-vertex
/// distance; entry k (0..=K) is the mean of those distances. The training meshes are
/// first aligned to the model's mean (`alignment`).
pub fn specificity(
    model: &MorphableModel,
    set: &MeshSet,
    alignment: Alignment,
    samples: usize,
    seed: u64,
) -> Result<Vec<f64>, BuildError> {
    let names = set.names();
    let training = set
        .shapes
        .iter()
        .zip(&names)
        .map(|(s, name)| procrustes(s, model.mean(), alignment, name).map(|t| t.apply_all(s)))
        .collect::<Result<Vec<_>, _>>()?;
    let k_max = model.component_count();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sum = vec![0.0; k_max + 1];
    for _ in 0..samples {
        let mut shape: Vec<f64> = model.mean().iter().flatten().copied().collect();
        for (k, s) in sum.iter_mut().enumerate() {
            if k > 0 {
                let z: f64 = StandardNormal.sample(&mut rng);
                let a = z * model.sigma()[k - 1];
                for (x, b) in shape.iter_mut().zip(model.component(k - 1)) {
                    *x += a * b;
                }
            }
            let pts: Vec<[f64; 3]> = shape.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
            let nearest = training
                .iter()
                .map(|t| mean_vertex_distance(&pts, t))
                .fold(f64::INFINITY, f64::min);
            *s += nearest;
        }
    }
    Ok(sum.into_iter().map(|s| s / samples.max(1) as f64).collect())
}

/// All measures of `model`: compactness always; with training meshes also
/// generalisation and specificity (without them only compactness, and the report's
/// notes say so).
pub fn quality_report(
    model: &MorphableModel,
    meshes: Option<&MeshSet>,
    options: &QualityOptions,
) -> Result<QualityReport, BuildError> {
    let recorded = BuildSummary::parse(&model.provenance().description);
    let alignment = options
        .alignment
        .or(recorded.as_ref().map(|s| s.alignment))
        .unwrap_or_default();
    let mut notes = Vec::new();
    let (total, compactness_of) = match (meshes, &recorded) {
        (Some(set), _) => {
            let aligned = generalised_procrustes(&set.shapes, alignment, &set.names())?;
            let pca = Pca::new(&aligned, Components::Variance(1.0))?;
            (
                Some(pca.total_variance),
                format!("the total variance of the {} given meshes", set.len()),
            )
        }
        (None, Some(s)) => (
            Some(s.total_variance),
            "the total variance recorded when the model was built".into(),
        ),
        (None, None) => (
            None,
            format!(
                "the {} retained components (the model records no total variance)",
                model.component_count()
            ),
        ),
    };
    let compactness = compactness(model, total);
    if !has_orthonormal_rows(model) {
        notes.push(
            "basis rows are not orthonormal (not built by cafm-learn): compactness uses σᵢ²·‖sᵢ‖², \
             meaningful only if σ is the coefficients' spread"
                .into(),
        );
    }
    let (generalisation, specificity) = match meshes {
        Some(set) => {
            if set.vertex_count() != model.vertex_count() {
                return Err(BuildError::MeshVertexCount {
                    meshes: set.vertex_count(),
                    model: model.vertex_count(),
                });
            }
            let max_k = model.component_count().min(set.len().saturating_sub(2));
            if max_k < model.component_count() {
                notes.push(format!(
                    "generalisation stops at k = {max_k}: leave-one-out models of {} meshes have at most m − 2 components",
                    set.len()
                ));
            }
            (
                Some(generalisation(set, alignment, max_k)?),
                Some(specificity(
                    model,
                    set,
                    alignment,
                    options.samples,
                    options.seed,
                )?),
            )
        }
        None => {
            notes.push("no training meshes given (--meshes): only compactness is measured".into());
            (None, None)
        }
    };
    Ok(QualityReport {
        description: model.provenance().description.clone(),
        vertices: model.vertex_count(),
        components: model.component_count(),
        meshes: meshes.map(MeshSet::len),
        alignment: meshes.map(|_| alignment),
        compactness,
        compactness_of,
        generalisation,
        specificity,
        specificity_samples: options.samples,
        seed: options.seed,
        notes,
    })
}
