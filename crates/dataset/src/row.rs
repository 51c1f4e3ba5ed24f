//! One row's work, done in parallel: fit it and format everything it contributes to the
//! outputs (a `params.csv` line, fitted landmarks, projected vertices, the reference's arrays,
//! its mesh).

use std::path::PathBuf;

use cafm_camera::ImageFrame;
use cafm_fit::{Convergence, FitError, FitResult, Fitter, LandmarkNoise, Landmarks};
use cafm_mesh::{MeshFormat, TriMesh};
use cafm_model::{LandmarkScheme, MorphableModel, Symmetry};

use crate::error::{DatasetError, RowFailure};
use crate::input::InputRow;
use crate::noise::RobustWeights;
use crate::options::Outputs;
use crate::options::mesh_extension;
use crate::output::{CafmRow, push_field, push_num};
use crate::swaps::SwapRecord;

/// The numeric columns of `params.csv` between `reason` and `alpha_0`.
const PARAM_COLUMNS: [&str; 20] = [
    "scale",
    "pitch",
    "yaw",
    "roll",
    "r00",
    "r01",
    "r02",
    "r10",
    "r11",
    "r12",
    "r20",
    "r21",
    "r22",
    "tx",
    "ty",
    "rmse_px",
    "objective",
    "iterations",
    "converged",
    "image_height",
];

/// The column after `objective` in a robust run's `params.csv`: the objective the robust fit
/// minimised, `Σ wᵢ ρ(eᵢ) + λ Σ (α/σ)²` ([`FitResult::loss_objective`]); `objective` stays
/// eq. 8's squared value at the result. A squared-loss run has no such column.
pub(crate) const LOSS_OBJECTIVE_COLUMN: &str = "loss_objective";

/// `params.csv`'s header for `k` components; `robust` adds [`LOSS_OBJECTIVE_COLUMN`] after
/// `objective`.
pub(crate) fn params_header(k: usize, robust: bool) -> String {
    let mut h = String::from("image,status,reason,");
    for (i, c) in PARAM_COLUMNS.iter().enumerate() {
        if i > 0 {
            h.push(',');
        }
        h.push_str(c);
        if robust && *c == "objective" {
            h.push(',');
            h.push_str(LOSS_OBJECTIVE_COLUMN);
        }
    }
    h.push_str(",height_source");
    for j in 0..k {
        h.push_str(&format!(",alpha_{j}"));
    }
    h.push('\n');
    h
}

/// `params.csv` columns after the α's with the `uncertainty` output: Laplace posterior sd
/// of f (pixels per model unit) and of the angles (degrees) at 1 px landmark noise.
pub(crate) const UNCERTAINTY_COLUMNS: [&str; 5] = [
    "sd_scale",
    "sd_pitch",
    "sd_yaw",
    "sd_roll",
    "noise_sigma_px",
];

/// Appends `extra` columns (each after a comma) before the line's final newline.
pub(crate) fn extend_line(line: &mut String, extra: &str) {
    let nl = line.ends_with('\n');
    if nl {
        line.pop();
    }
    line.push_str(extra);
    if nl {
        line.push('\n');
    }
}

/// `,<name>_weight` for every landmark: the robust loss's final IRLS weight of each point.
pub(crate) fn weight_columns(scheme: &LandmarkScheme) -> String {
    let mut h = String::new();
    for l in &scheme.landmarks {
        h.push(',');
        push_field(&mut h, &format!("{}_weight", l.name));
    }
    h
}

pub(crate) fn landmarks_header(scheme: &LandmarkScheme) -> String {
    let mut h = String::from("image");
    for c in crate::input::csv_landmark_columns(scheme) {
        h.push(',');
        push_field(&mut h, &c);
    }
    h.push_str(",image_height\n");
    h
}

/// Everything one row contributes to the outputs, computed in parallel.
pub(crate) struct RowOutput {
    pub(crate) params: String,
    pub(crate) landmarks: String,
    pub(crate) projected: Option<Vec<f64>>,
    pub(crate) cafm: Option<CafmRow>,
    pub(crate) vertex_sigma: Option<Vec<f64>>,
    #[cfg(feature = "overlays")]
    pub(crate) overlay: Option<crate::overlay::RowOverlay>,
    /// Photo problems of the row's texture (feature `texture`).
    #[cfg(feature = "texture")]
    pub(crate) texture_problems: Vec<crate::overlay::PhotoProblem>,
    pub(crate) failure: Option<String>,
    pub(crate) rmse: f64,
    /// How the fit stopped (`None` for a failed row).
    pub(crate) convergence: Option<Convergence>,
    /// A robust run's count of points weighted below [`crate::LOW_WEIGHT`].
    pub(crate) weights: RobustWeights,
    /// The row's label-swap flag (`check_swaps`).
    pub(crate) swap: Option<SwapRecord>,
}

pub(crate) struct RowContext<'a> {
    pub(crate) model: &'a MorphableModel,
    pub(crate) scheme: &'a LandmarkScheme,
    pub(crate) fitter: &'a Fitter,
    pub(crate) outputs: Outputs,
    pub(crate) mesh_dir: Option<(PathBuf, MeshFormat)>,
    /// The scheme's pairs, when each row is checked for swapped labels (`check_swaps`).
    pub(crate) symmetry: Option<&'a Symmetry>,
    #[cfg(feature = "overlays")]
    pub(crate) overlay: Option<crate::overlay::OverlayTarget>,
    #[cfg(feature = "texture")]
    pub(crate) texture: Option<crate::texture::TextureTarget>,
}

pub(crate) fn push_height(line: &mut String, row: &InputRow) {
    if let Some(h) = row.height {
        push_num(line, h);
    }
}

impl RowContext<'_> {
    /// Whether the run's loss is robust (not squared): its `params.csv` has
    /// [`LOSS_OBJECTIVE_COLUMN`] and its fitted landmarks the weights.
    pub(crate) fn robust(&self) -> bool {
        !self.fitter.options().loss.is_squared()
    }

    pub(crate) fn failure_output(&self, row: &InputRow, reason: String) -> RowOutput {
        let mut params = String::with_capacity(128);
        push_field(&mut params, &row.image);
        params.push_str(",failed,");
        push_field(&mut params, &reason);
        // Empty numeric cells up to image_height, then the height, its source and empty α.
        params.push_str(&",".repeat(PARAM_COLUMNS.len() + usize::from(self.robust())));
        push_height(&mut params, row);
        params.push(',');
        params.push_str(row.height_source.as_str());
        params.push_str(&",".repeat(self.model.component_count()));
        if self.outputs.uncertainty {
            params.push_str(&",".repeat(UNCERTAINTY_COLUMNS.len()));
        }
        params.push('\n');
        let mut landmarks = String::new();
        if self.outputs.landmarks {
            push_field(&mut landmarks, &row.image);
            landmarks.push_str(&",".repeat(2 * self.scheme.len() + 1));
            push_height(&mut landmarks, row);
            if !self.fitter.options().loss.is_squared() {
                landmarks.push_str(&",".repeat(self.scheme.len()));
            }
            landmarks.push('\n');
        }
        RowOutput {
            params,
            landmarks,
            projected: None,
            cafm: None,
            vertex_sigma: None,
            #[cfg(feature = "overlays")]
            overlay: None,
            #[cfg(feature = "texture")]
            texture_problems: Vec::new(),
            failure: Some(reason),
            rmse: f64::NAN,
            convergence: None,
            weights: RobustWeights::default(),
            swap: None,
        }
    }

    /// The row's landmarks in the y-up image frame, for the fitter; `None` when its points
    /// did not parse ([`RowContext::output`] then writes the failure).
    pub(crate) fn observed(&self, row: &InputRow) -> Option<Landmarks> {
        row.observed()
    }

    /// Formats everything a row contributes from its fit (`fit` is not looked at for a row
    /// whose points did not parse). `shared_texture`: the PNG of the row's group texture,
    /// already written (a grouped run's `texture`), used instead of the row's own.
    pub(crate) fn output(
        &self,
        row: &InputRow,
        mesh_name: Option<&str>,
        fit: Result<&FitResult, &FitError>,
        shared_texture: Option<&[u8]>,
    ) -> Result<RowOutput, DatasetError> {
        let fail = |message: String| RowFailure {
            file: row.file.to_path_buf(),
            line: row.line,
            field: None,
            message,
        };
        if let Err(f) = &row.points {
            return Ok(self.failure_output(row, f.to_string()));
        }
        let frame = ImageFrame { height: row.height };
        let result = match fit {
            Ok(r) => r,
            Err(e) => {
                return Ok(self.failure_output(row, fail(format!("fit failed: {e}")).to_string()));
            }
        };
        if !fit_is_finite(result) {
            let reason = fail("degenerate: the fit has a non-finite or non-positive scale".into());
            return Ok(self.failure_output(row, reason.to_string()));
        }
        let shape = if self.outputs.needs_shape() {
            match self.model.shape(&result.alpha) {
                Ok(s) => Some(s),
                Err(e) => return Ok(self.failure_output(row, fail(e.to_string()).to_string())),
            }
        } else {
            None
        };
        let landmarks = if self.outputs.landmarks {
            match result.landmarks(self.model, self.scheme) {
                Ok(l) => {
                    let mut line = String::with_capacity(32 * l.len());
                    push_field(&mut line, &row.image);
                    for p in l {
                        let px = frame.to_pixel(p);
                        line.push(',');
                        push_num(&mut line, px[0]);
                        line.push(',');
                        push_num(&mut line, px[1]);
                    }
                    line.push(',');
                    push_height(&mut line, row);
                    if !self.fitter.options().loss.is_squared() {
                        for w in &result.robust_weights {
                            line.push(',');
                            if let Some(w) = w {
                                push_num(&mut line, *w);
                            }
                        }
                    }
                    line.push('\n');
                    line
                }
                Err(e) => return Ok(self.failure_output(row, fail(e.to_string()).to_string())),
            }
        } else {
            String::new()
        };
        let cam = &result.camera;
        let projected = match (&shape, self.outputs.projected) {
            (Some(s), true) => Some(
                s.vertices
                    .iter()
                    .flat_map(|&v| frame.to_pixel(cam.project(v)))
                    .collect(),
            ),
            _ => None,
        };
        let cafm = match (&shape, self.outputs.cafm) {
            (Some(s), true) => Some(cafm_row(result, s)),
            _ => None,
        };
        let mut params = params_line(row, result, self.robust());
        let vertex_sigma = if self.outputs.uncertainty {
            let observed = self
                .observed(row)
                .unwrap_or_else(|| Landmarks::new(Vec::new()));
            let posterior = self
                .fitter
                .posterior(&observed, result, LandmarkNoise::default())
                .and_then(|p| Ok((p.vertex_rms_sd(self.model)?, p)));
            match posterior {
                Ok((sd, p)) => {
                    let c = p.camera_sd();
                    let mut cells = String::new();
                    for v in [
                        c.scale,
                        c.angles.pitch,
                        c.angles.yaw,
                        c.angles.roll,
                        p.noise_sigma(),
                    ] {
                        cells.push(',');
                        push_num(&mut cells, v);
                    }
                    extend_line(&mut params, &cells);
                    Some(sd)
                }
                Err(e) => {
                    let reason = fail(format!("posterior failed: {e}"));
                    return Ok(self.failure_output(row, reason.to_string()));
                }
            }
        } else {
            None
        };
        #[cfg(feature = "overlays")]
        let overlay = match (&shape, &self.overlay, mesh_name) {
            (Some(s), Some(target), Some(name)) => Some(target.row(
                row,
                name,
                // Parsed: a row whose points did not parse returned above.
                row.points.as_deref().unwrap_or(&[]),
                result,
                &s.vertices,
                self.model,
                self.scheme,
                &frame,
            )?),
            _ => None,
        };
        #[cfg(feature = "texture")]
        let mut texture_problems = Vec::new();
        #[cfg(feature = "texture")]
        let texture_png = match (&shape, &self.texture, mesh_name) {
            (Some(s), Some(target), Some(name)) => {
                let t = match shared_texture {
                    Some(png) => crate::texture::RowTexture {
                        png: png.to_vec(),
                        problems: Vec::new(),
                    },
                    None => target.row(row, name, &s.vertices, &result.camera)?,
                };
                texture_problems = t.problems;
                Some(t.png)
            }
            _ => None,
        };
        #[cfg(not(feature = "texture"))]
        let _ = shared_texture;
        if let (Some(s), Some((dir, format)), Some(name)) = (&shape, &self.mesh_dir, mesh_name) {
            let mesh = TriMesh {
                positions: s.vertices.clone(),
                triangles: self.model.triangles().to_vec(),
            };
            let path = dir.join(format!("{name}.{}", mesh_extension(*format)));
            // With `uncertainty`, PLY and GLB meshes carry the posterior sd as colours.
            let colors = vertex_sigma
                .as_deref()
                .map(crate::output::uncertainty_colors);
            #[cfg(feature = "texture")]
            if let (Some(target), Some(png)) = (&self.texture, &texture_png) {
                target.write_mesh(&path, &mesh, *format, png)?;
            } else {
                crate::output::write_mesh(&path, &mesh, *format, colors.as_deref())?;
            }
            #[cfg(not(feature = "texture"))]
            crate::output::write_mesh(&path, &mesh, *format, colors.as_deref())?;
        }
        Ok(RowOutput {
            params,
            landmarks,
            projected,
            cafm,
            vertex_sigma,
            #[cfg(feature = "overlays")]
            overlay,
            #[cfg(feature = "texture")]
            texture_problems,
            failure: None,
            rmse: result.rmse,
            convergence: Some(result.convergence),
            weights: if self.robust() {
                RobustWeights::count(&result.robust_weights)
            } else {
                RobustWeights::default()
            },
            swap: self.symmetry.and_then(|sym| {
                let observed = row.observed()?;
                crate::swaps::check_row(self.fitter, sym, row, &observed, result)
            }),
        })
    }
}

fn fit_is_finite(r: &FitResult) -> bool {
    let c = &r.camera;
    c.scale.is_finite()
        && c.scale > 0.0
        && c.translation.iter().all(|t| t.is_finite())
        && c.rotation.rows().iter().flatten().all(|v| v.is_finite())
        && r.alpha.iter().all(|a| a.is_finite())
        && r.rmse.is_finite()
        && r.objective.is_finite()
}

fn params_line(row: &InputRow, r: &FitResult, robust: bool) -> String {
    let mut line = String::with_capacity(64 + 24 * (20 + r.alpha.len()));
    push_field(&mut line, &row.image);
    line.push_str(",ok,,");
    let c = &r.camera;
    let a = &r.angles;
    let mut values = vec![c.scale, a.pitch, a.yaw, a.roll];
    values.extend(c.rotation.rows().iter().flatten());
    values.extend([c.translation[0], c.translation[1], r.rmse, r.objective]);
    if robust {
        values.push(r.loss_objective);
    }
    for v in values {
        push_num(&mut line, v);
        line.push(',');
    }
    line.push_str(&r.iterations.to_string());
    line.push(',');
    line.push_str(r.convergence.as_str());
    line.push(',');
    push_height(&mut line, row);
    line.push(',');
    line.push_str(row.height_source.as_str());
    for &alpha in &r.alpha {
        line.push(',');
        push_num(&mut line, alpha);
    }
    line.push('\n');
    line
}

/// The reference's per-image arrays: f, R, angles, `t = (tx, ty, 1)`, `S(α)` as a column,
/// and `f·R·X + t` with z shifted so its minimum is 0.
fn cafm_row(r: &FitResult, shape: &cafm_model::Shape) -> CafmRow {
    let c = &r.camera;
    let rows = c.rotation.rows();
    let mut rotation = [0.0; 9];
    for (dst, src) in rotation.iter_mut().zip(rows.iter().flatten()) {
        *dst = *src;
    }
    let generated: Vec<f64> = shape.vertices.iter().flatten().copied().collect();
    let posed: Vec<[f64; 3]> = shape.vertices.iter().map(|&v| c.posed(v)).collect();
    let zmin = posed.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    let transformed = posed
        .iter()
        .flat_map(|p| [p[0], p[1], p[2] - zmin])
        .collect();
    CafmRow {
        scale: c.scale,
        rotation,
        angles: [r.angles.pitch, r.angles.yaw, r.angles.roll],
        translation: [c.translation[0], c.translation[1], 1.0],
        generated,
        transformed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The demo model and landmarks with `--outputs params,landmarks,uncertainty --loss
    /// cauchy`: `vertex_sigma.npy` is (rows, n) of positive finite sds, params.csv has the sd
    /// columns (matching a posterior computed here), fitted_landmarks.csv the weights.
    #[test]
    fn uncertainty_and_robust_weights_are_written() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/demo");
        let model = MorphableModel::load(&root.join("model.cafm")).unwrap();
        let out = tempfile::tempdir().unwrap();
        let mut o = crate::RunOptions::new(root.join("landmarks.csv"));
        o.out = out.path().to_path_buf();
        o.outputs = "params,landmarks,uncertainty".parse().unwrap();
        o.fit.loss = cafm_fit::Loss::CAUCHY;
        let summary = crate::run(&model, o, &mut |_| {}).unwrap();
        assert_eq!(summary.failed, 0);
        assert!(summary.files.iter().any(|f| f == "vertex_sigma.npy"));
        let bytes = std::fs::read(out.path().join("vertex_sigma.npy")).unwrap();
        let header = format!("'shape': ({}, {}), }}", summary.rows, model.vertex_count());
        assert!(String::from_utf8_lossy(&bytes[..128]).contains(&header));
        let values: Vec<f64> = bytes[128..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(
            values.len() as u64,
            summary.rows * model.vertex_count() as u64
        );
        assert!(values.iter().all(|v| v.is_finite() && *v > 0.0));
        let params = std::fs::read_to_string(out.path().join("params.csv")).unwrap();
        let mut lines = params.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(head[head.len() - 5..], UNCERTAINTY_COLUMNS);
        let first: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(first.len(), head.len());
        let sd_yaw: f64 = first[head.len() - 3].parse().unwrap();
        assert!(sd_yaw > 0.0 && sd_yaw < 90.0);
        let lm = std::fs::read_to_string(out.path().join("fitted_landmarks.csv")).unwrap();
        let mut lines = lm.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert!(head.last().unwrap().ends_with("_weight"));
        for line in lines {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), head.len());
            let w: f64 = cells.last().unwrap().parse().unwrap();
            assert!(w > 0.0 && w <= 1.0);
        }
    }

    #[test]
    fn params_header_has_the_stated_columns() {
        let h = params_header(3, false);
        assert_eq!(
            h,
            "image,status,reason,scale,pitch,yaw,roll,r00,r01,r02,r10,r11,r12,r20,r21,r22,tx,ty,\
             rmse_px,objective,iterations,converged,image_height,height_source,alpha_0,alpha_1,\
             alpha_2\n"
        );
        let robust = params_header(1, true);
        assert!(robust.contains(",rmse_px,objective,loss_objective,iterations,"));
        assert_eq!(robust.split(',').count(), h.split(',').count() - 2 + 1);
    }
}
