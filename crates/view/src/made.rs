//! Meshes of a run that wrote none: made on request from the row's `alpha_*` columns of
//! `params.csv` and the model `summary.json` names, exactly as fit-dataset makes its
//! `meshes-glb` output (the shape `S̄ + Σ αᵢ sᵢ` with the model's triangles, model frame,
//! GLB), and kept in memory. The model is read once per generation, and only used when its
//! vertex and component counts are the ones the summary recorded.

use std::path::Path;

use cafm_mesh::TriMesh;
use cafm_model::MorphableModel;
use serde_json::Value;

use crate::table::Table;

/// The model of a run, read for making its meshes.
#[derive(Debug)]
pub(crate) struct Maker {
    model: MorphableModel,
    /// The `params.csv` column of each αᵢ.
    alpha_columns: Vec<usize>,
}

impl Maker {
    /// The model `summary` names, checked against its record and `table`'s α columns; why
    /// not as text.
    pub(crate) fn load(summary: &Value, table: &Table) -> Result<Maker, String> {
        let record = &summary["model"];
        let path = record["path"]
            .as_str()
            .ok_or("summary.json names no model")?;
        let model = MorphableModel::load(Path::new(path))
            .map_err(|e| format!("the model {path} cannot be read now: {e}"))?;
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
        })
    }

    /// Row `row`'s fitted mesh as GLB bytes; `None` for a row without coefficients (a
    /// failed fit).
    pub(crate) fn glb(&self, table: &Table, row: usize) -> Option<Vec<u8>> {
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
        cafm_mesh::write_glb_to(&mut bytes, &mesh).ok()?;
        Some(bytes)
    }
}
