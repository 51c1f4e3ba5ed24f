//! The options of the Python calls, parsed as `cargo xtask fit-dataset` parses its flags:
//! method and loss names from cafm-fit, λ, iterations, and image heights.

use cafm::camera::ImageFrame;
use cafm::fit::{FitOptions, Loss, LossKind, Method};
use cafm::model::MorphableModel;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{floats, shape_text};

/// Parses a method name ([`Method::NAMES`]).
pub fn parse_method(method: &str) -> PyResult<Method> {
    method
        .parse()
        .map_err(|e: cafm::fit::FitError| PyValueError::new_err(e.to_string()))
}

/// Parses a loss name ([`LossKind::NAMES`]) with the robust loss's scale in pixels
/// (`None`: the loss's default, [`LossKind::default_scale`]: 3 px, 5 px for
/// `geman-mcclure`, as `cargo xtask fit-dataset --loss-scale`).
pub fn parse_loss(loss: &str, scale: Option<f64>) -> PyResult<Loss> {
    let kind: LossKind = loss
        .parse()
        .map_err(|e: cafm::fit::FitError| PyValueError::new_err(e.to_string()))?;
    Ok(kind.with_scale(scale.unwrap_or(kind.default_scale())))
}

/// A `loss_scale` argument: a number of pixels, `"auto"` (chosen from the data, as
/// `--loss-scale auto`: `Some(None)` here) or None (the default). Returns the fixed scale
/// and whether it is `auto`.
pub fn parse_loss_scale(scale: Option<&Bound<'_, PyAny>>) -> PyResult<(Option<f64>, bool)> {
    let Some(scale) = scale.filter(|s| !s.is_none()) else {
        return Ok((None, false));
    };
    if let Ok(s) = scale.extract::<String>() {
        return match s.as_str() {
            "auto" => Ok((None, true)),
            _ => Err(PyValueError::new_err(format!(
                "loss_scale must be a number of pixels or \"auto\", got {s:?}"
            ))),
        };
    }
    let px: f64 = scale
        .extract()
        .map_err(|_| PyValueError::new_err("loss_scale must be a number of pixels or \"auto\""))?;
    Ok((Some(px), false))
}

/// The fit options of `cargo xtask fit-dataset`: λ `None` is the model's own
/// (`FitOptions::model_lambda`), 10 Algorithm 1 iterations unless given, the squared loss
/// of eq. 8 unless a robust one is given.
pub fn fit_options(
    model: &MorphableModel,
    method: &str,
    lam: Option<f64>,
    iterations: Option<usize>,
    loss: Loss,
) -> PyResult<FitOptions> {
    let base = FitOptions::for_model(model);
    Ok(FitOptions {
        method: parse_method(method)?,
        lambda: lam,
        iterations: iterations.unwrap_or(base.iterations),
        loss,
        ..base
    })
}

/// The y-up frame of an image `image_height` pixels high (`None`: flipped about 0).
pub fn frame(image_height: Option<f64>) -> PyResult<ImageFrame> {
    if let Some(h) = image_height
        && !(h.is_finite() && h > 0.0)
    {
        return Err(PyValueError::new_err(format!(
            "image_height must be a positive number, got {h}"
        )));
    }
    Ok(ImageFrame {
        height: image_height,
    })
}

/// `image_height` of `fit_batch`: None, one number, or one per row (NaN = unknown).
pub fn heights_of(h: Option<&Bound<'_, PyAny>>, rows: usize) -> PyResult<Vec<Option<f64>>> {
    let Some(h) = h else {
        return Ok(vec![None; rows]);
    };
    let a = floats(h, "image_height")?;
    let values = match a.shape.as_slice() {
        [] => vec![a.data[0]; rows],
        [r] if *r == rows => a.data,
        _ => {
            return Err(PyValueError::new_err(format!(
                "image_height must be a number or have shape ({rows},), got {}",
                shape_text(&a.shape)
            )));
        }
    };
    values
        .into_iter()
        .map(|v| {
            if v.is_nan() {
                Ok(None)
            } else {
                frame(Some(v)).map(|f| f.height)
            }
        })
        .collect()
}
