//! glTF export: the mean mesh with one morph target per component.

use std::path::Path;

use cafm_mesh::{MorphTarget, TriMesh, write_glb_with_morph_targets};
use cafm_model::{MorphableModel, Spread};

use crate::error::BuildError;

/// The displacement scale of morph target i: one standard deviation of the model's
/// plausible spread ([`MorphableModel::plausible_spread`]) — σᵢ for models whose σ is the
/// data's spread, the isotropic `CAFM_PLAUSIBLE_SPREAD` for the CAFM release, whose σ only
/// scales eq. 8's regulariser (at +1σ its first component tears the face).
pub fn morph_scale(model: &MorphableModel, i: usize) -> f64 {
    match model.plausible_spread() {
        Spread::Isotropic(s) => s,
        _ => model.sigma()[i],
    }
}

/// One morph target per component i < k: the displacement `cᵢ·sᵢ` per vertex with
/// `cᵢ` = [`morph_scale`], named `PC01 (+c₁)`, `PC02 (+c₂)`, … so the file records the
/// scale: weight w shows `S(w·cᵢ·eᵢ)` (eq. 2).
pub fn morph_targets(model: &MorphableModel, k: usize) -> Vec<MorphTarget> {
    (0..k.min(model.component_count()))
        .map(|i| {
            let sigma = morph_scale(model, i);
            MorphTarget {
                name: format!("PC{:02} (+{sigma:.4})", i + 1),
                displacements: model
                    .component(i)
                    .chunks(3)
                    .map(|c| [sigma * c[0], sigma * c[1], sigma * c[2]])
                    .collect(),
            }
        })
        .collect()
}

/// Writes the mean mesh with the first `components` (all when `None`) morph targets
/// as binary glTF, all weights 0; viewers such as Blender and three.js show one
/// slider per target. Returns the number of targets written.
pub fn export_gltf(
    model: &MorphableModel,
    path: &Path,
    components: Option<usize>,
) -> Result<usize, BuildError> {
    let k = match components {
        Some(k) if k > model.component_count() => {
            return Err(BuildError::TooManyComponents {
                requested: k,
                available: model.component_count(),
            });
        }
        Some(k) => k,
        None => model.component_count(),
    };
    let mesh = TriMesh {
        positions: model.mean().to_vec(),
        triangles: model.triangles().to_vec(),
    };
    let targets = morph_targets(model, k);
    write_glb_with_morph_targets(path, &mesh, &targets, &vec![0.0; k])?;
    Ok(k)
}
