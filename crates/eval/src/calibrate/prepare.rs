//! Where each landmark may move: its start on the mean shape, the triangles within the
//! move limit, and (with `symmetric`) its mirror partner.

use cafm_model::{LandmarkScheme, MorphableModel};

use super::options::{CalibrateOptions, DEFAULT_MAX_MOVE_SPACINGS};
use crate::error::{EvalError, OptionProblem};
use crate::surface::{combine, dist2, mirror_map, vertex_spacing};

/// The calibration's fixed geometry, worked out once from the mean shape.
pub(super) struct Prepared<'m> {
    pub(super) model: &'m MorphableModel,
    /// Mirror partner of each vertex, if `symmetric`.
    pub(super) mirror: Vec<u32>,
    /// The mean mesh's median edge length.
    pub(super) spacing: f64,
    /// The move limit (model units).
    pub(super) max_move: f64,
    /// Start position of each input landmark on the mean shape.
    pub(super) origin: Vec<[f64; 3]>,
    /// Landmark mirror partner (`Some(j)` for a midline point), if `symmetric`.
    pub(super) partner: Vec<Option<usize>>,
    /// Triangles whose corners all lie within `max_move` of each landmark's origin.
    pub(super) patches: Vec<Vec<[u32; 3]>>,
}

/// The geometry of `scheme` on `model`'s mean shape under `options`, checking the options.
pub(super) fn prepare<'m>(
    model: &'m MorphableModel,
    scheme: &LandmarkScheme,
    options: &CalibrateOptions,
) -> Result<Prepared<'m>, EvalError> {
    let mean = model.mean();
    let spacing = vertex_spacing(mean, model.triangles());
    let max_move = options
        .max_move
        .unwrap_or(DEFAULT_MAX_MOVE_SPACINGS * spacing);
    if !(max_move.is_finite() && max_move > 0.0) {
        return Err(OptionProblem::MoveLimit { value: max_move }.into());
    }
    if model.triangles().is_empty() {
        return Err(OptionProblem::NoTriangles.into());
    }
    if !(options.significance.is_finite() && options.significance >= 0.0) {
        return Err(OptionProblem::Significance {
            value: options.significance,
        }
        .into());
    }
    if options.max_sweeps == 0 {
        return Err(OptionProblem::NoSweeps.into());
    }
    if let Some(l) = options
        .lambdas
        .iter()
        .find(|l| !(l.is_finite() && **l > 0.0))
    {
        return Err(OptionProblem::Lambda { value: *l }.into());
    }
    let (mirror, _) = if options.symmetric {
        mirror_map(mean)
    } else {
        (Vec::new(), 0.0)
    };
    let origin: Vec<[f64; 3]> = scheme
        .landmarks
        .iter()
        .map(|l| combine(&l.weights, mean))
        .collect();
    let partner = if options.symmetric {
        let near = |p: [f64; 3]| {
            origin
                .iter()
                .enumerate()
                .map(|(i, o)| (i, dist2(o, &p)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, d)| (i, d.sqrt()))
        };
        (0..origin.len())
            .map(|j| {
                let o = origin[j];
                let (i, d) = near([-o[0], o[1], o[2]])?;
                // Partners must be each other's nearest mirror and within the move limit.
                let back = near([-origin[i][0], origin[i][1], origin[i][2]])?;
                (back.0 == j && d <= max_move).then_some(i)
            })
            .collect()
    } else {
        vec![None; origin.len()]
    };
    let m2 = max_move * max_move;
    let patches = origin
        .iter()
        .map(|o| {
            model
                .triangles()
                .iter()
                .filter(|t| t.iter().all(|&v| dist2(&mean[v as usize], o) <= m2))
                .copied()
                .collect()
        })
        .collect();
    Ok(Prepared {
        model,
        mirror,
        spacing,
        max_move,
        origin,
        partner,
        patches,
    })
}
