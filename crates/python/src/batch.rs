//! `cafm.BatchFit`, the results of `Model.fit_batch` as numpy arrays, and the columns the
//! workers fill row by row before they become those arrays.

use cafm::fit::{Convergence, FitError, FitResult};
use numpy::PyArrayDyn;
use pyo3::prelude::*;

use crate::convert::array;
use crate::fit::pixel_residual;

/// The results of :meth:`Model.fit_batch`, one row per input row. Failed rows are NaN
/// (``iterations`` −1, ``converged`` False), ``ok`` False, and ``reasons`` says why.
#[pyclass(frozen, module = "cafm")]
pub struct BatchFit {
    /// Shape coefficients, float64 ``(rows, K)``.
    #[pyo3(get)]
    alpha: Py<PyArrayDyn<f64>>,
    /// Scale f, float64 ``(rows,)``.
    #[pyo3(get)]
    scale: Py<PyArrayDyn<f64>>,
    /// R, float64 ``(rows, 3, 3)``.
    #[pyo3(get)]
    rotation: Py<PyArrayDyn<f64>>,
    /// ``(pitch, yaw, roll)`` in degrees, float64 ``(rows, 3)``.
    #[pyo3(get)]
    angles: Py<PyArrayDyn<f64>>,
    /// t2d in the y-up image frame, float64 ``(rows, 2)``.
    #[pyo3(get)]
    translation: Py<PyArrayDyn<f64>>,
    /// Landmark RMSE in pixels, float64 ``(rows,)``.
    #[pyo3(get)]
    rmse: Py<PyArrayDyn<f64>>,
    /// eq. 8 at the result, float64 ``(rows,)``.
    #[pyo3(get)]
    objective: Py<PyArrayDyn<f64>>,
    /// The objective minimised (``Fit.loss_objective``), float64 ``(rows,)``.
    #[pyo3(get)]
    loss_objective: Py<PyArrayDyn<f64>>,
    /// ``projected − observed`` per landmark in pixels (y down), float64 ``(rows, N, 2)``,
    /// NaN for missing landmarks and failed rows.
    #[pyo3(get)]
    residuals: Py<PyArrayDyn<f64>>,
    /// Iterations, int64 ``(rows,)``, −1 for failed rows.
    #[pyo3(get)]
    iterations: Py<PyArrayDyn<i64>>,
    /// Whether a convergence test passed, bool ``(rows,)`` (False for ``"paper"``).
    #[pyo3(get)]
    converged: Py<PyArrayDyn<bool>>,
    /// Whether the row was fitted, bool ``(rows,)``.
    #[pyo3(get)]
    ok: Py<PyArrayDyn<bool>>,
    /// How each row stopped; None for failed rows.
    stops: Vec<Option<Convergence>>,
    /// Why each failed row failed.
    failures: Vec<Option<String>>,
}

/// The columns of a [`BatchFit`] while the workers fill them: plain vectors, written row by
/// row outside the GIL, that become numpy arrays without a copy (`PyArray1::from_vec`).
pub(crate) struct BatchColumns {
    k: usize,
    n: usize,
    alpha: Vec<f64>,
    scale: Vec<f64>,
    rotation: Vec<f64>,
    angles: Vec<f64>,
    translation: Vec<f64>,
    rmse: Vec<f64>,
    objective: Vec<f64>,
    loss_objective: Vec<f64>,
    residuals: Vec<f64>,
    iterations: Vec<i64>,
    converged: Vec<bool>,
    ok: Vec<bool>,
    stops: Vec<Option<Convergence>>,
    failures: Vec<Option<String>>,
}

/// Rows of a [`BatchColumns`], disjoint from every other `BatchRows`, so that the workers
/// write their chunks in parallel.
pub(crate) struct BatchRows<'a> {
    k: usize,
    n: usize,
    alpha: &'a mut [f64],
    scale: &'a mut [f64],
    rotation: &'a mut [f64],
    angles: &'a mut [f64],
    translation: &'a mut [f64],
    rmse: &'a mut [f64],
    objective: &'a mut [f64],
    loss_objective: &'a mut [f64],
    residuals: &'a mut [f64],
    iterations: &'a mut [i64],
    converged: &'a mut [bool],
    ok: &'a mut [bool],
    stops: &'a mut [Option<Convergence>],
    failures: &'a mut [Option<String>],
}

/// The first `m` elements of `*s`, leaving the rest in `*s`.
fn take_front<'a, T>(s: &mut &'a mut [T], m: usize) -> &'a mut [T] {
    let (front, rest) = std::mem::take(s).split_at_mut(m);
    *s = rest;
    front
}

impl BatchColumns {
    /// Columns of `rows` rows of K components and N landmarks; every row is written by
    /// [`BatchRows::set`] before [`BatchColumns::into_batch`] (zeros until then: `calloc`
    /// pages cost nothing to allocate).
    pub(crate) fn new(rows: usize, k: usize, n: usize) -> Self {
        Self {
            k,
            n,
            alpha: vec![0.0; rows * k],
            scale: vec![0.0; rows],
            rotation: vec![0.0; rows * 9],
            angles: vec![0.0; rows * 3],
            translation: vec![0.0; rows * 2],
            rmse: vec![0.0; rows],
            objective: vec![0.0; rows],
            loss_objective: vec![0.0; rows],
            residuals: vec![0.0; rows * n * 2],
            iterations: vec![0; rows],
            converged: vec![false; rows],
            ok: vec![false; rows],
            stops: vec![None; rows],
            failures: vec![None; rows],
        }
    }

    /// Every row, to be split between the workers with [`BatchRows::split_front`].
    pub(crate) fn rows(&mut self) -> BatchRows<'_> {
        BatchRows {
            k: self.k,
            n: self.n,
            alpha: &mut self.alpha,
            scale: &mut self.scale,
            rotation: &mut self.rotation,
            angles: &mut self.angles,
            translation: &mut self.translation,
            rmse: &mut self.rmse,
            objective: &mut self.objective,
            loss_objective: &mut self.loss_objective,
            residuals: &mut self.residuals,
            iterations: &mut self.iterations,
            converged: &mut self.converged,
            ok: &mut self.ok,
            stops: &mut self.stops,
            failures: &mut self.failures,
        }
    }

    /// The numpy arrays (the vectors handed over, not copied).
    pub(crate) fn into_batch(self, py: Python<'_>) -> PyResult<BatchFit> {
        let rows = self.scale.len();
        let (k, n) = (self.k, self.n);
        Ok(BatchFit {
            alpha: array(py, self.alpha, &[rows, k])?.unbind(),
            scale: array(py, self.scale, &[rows])?.unbind(),
            rotation: array(py, self.rotation, &[rows, 3, 3])?.unbind(),
            angles: array(py, self.angles, &[rows, 3])?.unbind(),
            translation: array(py, self.translation, &[rows, 2])?.unbind(),
            rmse: array(py, self.rmse, &[rows])?.unbind(),
            objective: array(py, self.objective, &[rows])?.unbind(),
            loss_objective: array(py, self.loss_objective, &[rows])?.unbind(),
            residuals: array(py, self.residuals, &[rows, n, 2])?.unbind(),
            iterations: array(py, self.iterations, &[rows])?.unbind(),
            converged: array(py, self.converged, &[rows])?.unbind(),
            ok: array(py, self.ok, &[rows])?.unbind(),
            stops: self.stops,
            failures: self.failures,
        })
    }
}

impl<'a> BatchRows<'a> {
    /// Number of rows.
    pub(crate) fn len(&self) -> usize {
        self.scale.len()
    }

    /// The first `m` rows (at most [`BatchRows::len`]), leaving the others in `self`.
    pub(crate) fn split_front(&mut self, m: usize) -> BatchRows<'a> {
        let (k, n) = (self.k, self.n);
        BatchRows {
            k,
            n,
            alpha: take_front(&mut self.alpha, m * k),
            scale: take_front(&mut self.scale, m),
            rotation: take_front(&mut self.rotation, m * 9),
            angles: take_front(&mut self.angles, m * 3),
            translation: take_front(&mut self.translation, m * 2),
            rmse: take_front(&mut self.rmse, m),
            objective: take_front(&mut self.objective, m),
            loss_objective: take_front(&mut self.loss_objective, m),
            residuals: take_front(&mut self.residuals, m * n * 2),
            iterations: take_front(&mut self.iterations, m),
            converged: take_front(&mut self.converged, m),
            ok: take_front(&mut self.ok, m),
            stops: take_front(&mut self.stops, m),
            failures: take_front(&mut self.failures, m),
        }
    }

    /// Writes row `i` from its result: the fit's values, or NaN (``iterations`` −1) and the
    /// reason for a failed row. A result with other than K coefficients or N residuals
    /// (which the fitter never returns) is a failed row rather than a panic.
    pub(crate) fn set(&mut self, i: usize, r: &Result<FitResult, FitError>) {
        let (k, n) = (self.k, self.n);
        match r {
            Ok(f) if f.alpha.len() == k && f.residuals.len() == n => {
                self.alpha[i * k..(i + 1) * k].copy_from_slice(&f.alpha);
                self.scale[i] = f.camera.scale;
                self.rotation[i * 9..(i + 1) * 9]
                    .copy_from_slice(f.camera.rotation.rows().as_flattened());
                self.angles[i * 3..(i + 1) * 3].copy_from_slice(&[
                    f.angles.pitch,
                    f.angles.yaw,
                    f.angles.roll,
                ]);
                self.translation[i * 2..(i + 1) * 2].copy_from_slice(&f.camera.translation);
                self.rmse[i] = f.rmse;
                self.objective[i] = f.objective;
                self.loss_objective[i] = f.loss_objective;
                let res = &mut self.residuals[i * 2 * n..(i + 1) * 2 * n];
                for (out, r) in res.chunks_exact_mut(2).zip(&f.residuals) {
                    out.copy_from_slice(&pixel_residual(*r));
                }
                self.iterations[i] = i64::try_from(f.iterations).unwrap_or(i64::MAX);
                self.converged[i] = f.converged();
                self.ok[i] = true;
                self.stops[i] = Some(f.convergence);
                self.failures[i] = None;
            }
            Ok(_) => self.fail(i, "fit failed: the result has the wrong size".into()),
            Err(reason) => self.fail(i, format!("fit failed: {reason}")),
        }
    }

    fn fail(&mut self, i: usize, reason: String) {
        let (k, n) = (self.k, self.n);
        let nan = f64::NAN;
        self.alpha[i * k..(i + 1) * k].fill(nan);
        self.scale[i] = nan;
        self.rotation[i * 9..(i + 1) * 9].fill(nan);
        self.angles[i * 3..(i + 1) * 3].fill(nan);
        self.translation[i * 2..(i + 1) * 2].fill(nan);
        self.rmse[i] = nan;
        self.objective[i] = nan;
        self.loss_objective[i] = nan;
        self.residuals[i * 2 * n..(i + 1) * 2 * n].fill(nan);
        self.iterations[i] = -1;
        self.converged[i] = false;
        self.ok[i] = false;
        self.stops[i] = None;
        self.failures[i] = Some(reason);
    }
}

#[pymethods]
impl BatchFit {
    /// How each fit stopped (``Fit.convergence``), None for failed rows; a list made when
    /// asked for (the fit itself makes no per-row Python objects).
    #[getter]
    fn convergence(&self) -> Vec<Option<&'static str>> {
        self.stops
            .iter()
            .map(|c| c.map(Convergence::name))
            .collect()
    }

    /// None for fitted rows, else why the row failed; a list made when asked for.
    #[getter]
    fn reasons(&self) -> Vec<Option<String>> {
        self.failures.clone()
    }

    fn __len__(&self) -> usize {
        self.failures.len()
    }

    fn __repr__(&self) -> String {
        let failed = self.failures.iter().filter(|r| r.is_some()).count();
        format!(
            "<cafm.BatchFit {} rows, {} fitted, {failed} failed>",
            self.failures.len(),
            self.failures.len() - failed
        )
    }
}
