//! Meshes of a run that wrote none: made on request from the row's `alpha_*` columns of
//! `params.csv` and the model `summary.json` names, exactly as fit-dataset makes its
//! `meshes-glb` output (the shape `S̄ + Σ αᵢ sᵢ` with the model's triangles, model frame,
//! GLB), and kept in memory. The model is read once per generation, and only used when its
//! vertex and component counts are the ones the summary recorded.
//!
//! A row with a texture (`textures/NAME.png`) whose run wrote no GLB for it gets its mesh
//! split at the seams of the model's UV atlas and the texture embedded, as fit-dataset
//! writes textured GLBs: the atlas is `cafm-uv`'s unwrap of the mean shape, the one the
//! textures were painted in (made once per generation; when it cannot be made, the plain
//! mesh).

use std::path::Path;
use std::sync::OnceLock;

use cafm_mesh::{GlbTexture, TriMesh};
use cafm_model::MorphableModel;
use cafm_uv::UvAtlas;
use serde_json::Value;

use crate::table::Table;

/// The model of a run, read for making its meshes.
#[derive(Debug)]
pub(crate) struct Maker {
    model: MorphableModel,
    /// The `params.csv` column of each αᵢ.
    alpha_columns: Vec<usize>,
    /// The model's UV atlas (made on first use), or why it cannot be made.
    atlas: OnceLock<Result<UvAtlas, String>>,
}

impl Maker {
    /// The model `summary` names, checked against its record and `table`'s α columns; why
    /// not as text.
    pub(crate) fn load(summary: &Value, table: &Table) -> Result<Maker, String> {
        let Some(path) = summary["model"]["path"].as_str() else {
            return Err("summary.json names no model".into());
        };
        let model = MorphableModel::load(Path::new(path))
            .map_err(|e| format!("the model {path} cannot be read now: {e}"))?;
        let record = &summary["model"];
        let (n, k) = (model.vertex_count(), model.component_count());
        if record["vertices"].as_u64() != Some(n as u64)
            || record["components"].as_u64() != Some(k as u64)
        {
            return Err(format!(
                "the model at {path} is not the run's now ({n} vertices, {k} components)"
            ));
        }
        let alpha_columns = (0..k)
            .map(|i| {
                let name = format!("alpha_{i}");
                table
                    .names
                    .iter()
                    .position(|c| *c == name)
                    .ok_or(format!("params.csv has no {name}"))
            })
            .collect::<Result<_, _>>()?;
        Ok(Maker {
            model,
            alpha_columns,
            atlas: OnceLock::new(),
        })
    }

    /// The model's UV atlas, unwrapped from the mean shape as fit-dataset's textures are.
    fn atlas(&self) -> Result<&UvAtlas, &str> {
        self.atlas
            .get_or_init(|| {
                UvAtlas::unwrap(&TriMesh {
                    positions: self.model.mean().to_vec(),
                    triangles: self.model.triangles().to_vec(),
                })
                .map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(String::as_str)
    }

    /// Row `row`'s fitted mesh as GLB bytes, with `texture` (PNG bytes) on the model's atlas
    /// when given and the atlas can be made; `None` for a row without coefficients (a
    /// failed fit).
    pub(crate) fn glb(&self, table: &Table, row: usize, texture: Option<&[u8]>) -> Option<Vec<u8>> {
        let alpha: Vec<f64> = self
            .alpha_columns
            .iter()
            .map(|&c| table.columns[c].num(row))
            .collect();
        if alpha.iter().any(|a| !a.is_finite()) {
            return None;
        }
        let shape = self.model.shape(&alpha).ok()?;
        let mesh = TriMesh {
            positions: shape.vertices,
            triangles: self.model.triangles().to_vec(),
        };
        let mut bytes = Vec::new();
        if let (Some(png), Ok(atlas)) = (texture, texture.map_or(Err(""), |_| self.atlas())) {
            let normals = atlas.split(&cafm_mesh::vertex_normals(&mesh));
            let split = TriMesh {
                positions: atlas.split(&mesh.positions),
                triangles: atlas.triangles.clone(),
            };
            let tex = GlbTexture {
                uv: &atlas.uv,
                png,
                normals: Some(&normals),
            };
            cafm_mesh::write_glb_textured_to(&mut bytes, &split, &tex).ok()?;
        } else {
            cafm_mesh::write_glb_to(&mut bytes, &mesh).ok()?;
        }
        Some(bytes)
    }
}
