//! Pixel points from numpy as the fitter's landmarks: shapes checked against the scheme,
//! the y flip into the y-up image frame, NaN as missing, optional weights.

use cafm::camera::ImageFrame;
use cafm::fit::Landmarks;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{Array, floats, point_from};
use crate::prepared::Prepared;

/// Pixel points `(N, 2)` (NaN = missing) of `prepared`'s scheme as landmarks in the y-up
/// image frame, with optional weights `(N,)`.
pub fn landmarks(
    p: &Prepared,
    points: &[f64],
    weights: Option<&[f64]>,
    frame: ImageFrame,
) -> Landmarks {
    let mut l = Landmarks::new(Vec::new());
    fill_landmarks(&mut l, points, weights, frame);
    debug_assert_eq!(l.points.len(), p.scheme.len());
    l
}

/// [`landmarks`] into `l`, reusing its vectors (`fit_batch` refills one set per row of a
/// chunk instead of allocating two vectors per row).
pub fn fill_landmarks(
    l: &mut Landmarks,
    points: &[f64],
    weights: Option<&[f64]>,
    frame: ImageFrame,
) {
    l.points.clear();
    l.points.extend(
        points
            .chunks_exact(2)
            .map(|q| point_from(q).map(|q| frame.from_pixel(q))),
    );
    l.weights.clear();
    match weights {
        Some(w) => l.weights.extend_from_slice(w),
        None => l.weights.resize(l.points.len(), 1.0),
    }
}

/// Checks that `a` holds the pixel points of `p`'s scheme: `(N, 2)`, or `(rows, N, 2)`
/// for a batch.
pub fn check_points(p: &Prepared, a: &Array<f64>, batch: bool) -> PyResult<()> {
    let n = p.scheme.len();
    let ok = match (batch, a.shape.as_slice()) {
        (false, [rows, 2]) => *rows == n,
        (true, [_, rows, 2]) => *rows == n,
        _ => false,
    };
    if ok {
        return Ok(());
    }
    let want = if batch {
        format!("(rows, {n}, 2)")
    } else {
        format!("({n}, 2)")
    };
    Err(PyValueError::new_err(format!(
        "points must have shape {want} (pixel x, y of the {n} landmarks of scheme {}), got {}",
        p.scheme.name,
        a.shape_text()
    )))
}

/// Weights `(N,)`, or (with `rows`) `(N,)` or `(rows, N)`, checked against the scheme.
pub fn weights_of(
    p: &Prepared,
    weights: Option<&Bound<'_, PyAny>>,
    rows: Option<usize>,
) -> PyResult<Option<Array<f64>>> {
    let Some(w) = weights else { return Ok(None) };
    let w = floats(w, "weights")?;
    let n = p.scheme.len();
    let ok = match (rows, w.shape.as_slice()) {
        (_, [k]) => *k == n,
        (Some(r), [rr, k]) => *rr == r && *k == n,
        _ => false,
    };
    if !ok {
        let want = match rows {
            None => format!("({n},)"),
            Some(r) => format!("({n},) or ({r}, {n})"),
        };
        return Err(PyValueError::new_err(format!(
            "weights must have shape {want}, got {}",
            w.shape_text()
        )));
    }
    Ok(Some(w))
}
