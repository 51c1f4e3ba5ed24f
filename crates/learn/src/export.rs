//! glTF export: the mean mesh with one morph target per component.

use std::path::Path;

use cafm_mesh::{MorphTarget, TriMesh, write_glb_with_morph_targets};
use cafm_model::MorphableModel;

use crate::BuildError;

/// One morph target per component i < k: the displacement of `+1σ`, `σᵢ·sᵢ` per
/// vertex, named `PC01`, `PC02`, … (so weight w shows `S(w·σᵢ·eᵢ)`, eq. 2).
pub fn morph_targets(model: &MorphableModel, k: usize) -> Vec<MorphTarget> {
    (0..k.min(model.component_count()))
        .map(|i| {
            let sigma = model.sigma()[i];
            MorphTarget {
                name: format!("PC{:02}", i + 1),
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
