//! `cafm.Fit` and `cafm.BatchFit`: the results of eq. 8, as numpy arrays.

use std::sync::Arc;

use cafm::camera::ImageFrame;
use cafm::fit::{Convergence, FitResult, Method};
use cafm::model::MorphableModel;
use numpy::PyArrayDyn;
use pyo3::prelude::*;

use crate::convert::{array, fit_error};
use crate::model::Prepared;

/// One fitted image (eq. 8): shape coefficients α and the weak-perspective camera
/// ``x = f·Pr·R·X + t2d`` (eq. 3) in the y-up image frame (pixel y = H − y).
#[pyclass(frozen, module = "cafm")]
pub struct Fit {
    model: Arc<MorphableModel>,
    prepared: Arc<Prepared>,
    result: FitResult,
    frame: ImageFrame,
}

impl Fit {
    pub(crate) fn new(
        model: Arc<MorphableModel>,
        prepared: Arc<Prepared>,
        result: FitResult,
        frame: ImageFrame,
    ) -> Self {
        Self {
            model,
            prepared,
            result,
            frame,
        }
    }

    fn pixels<'py>(
        &self,
        py: Python<'py>,
        points: Vec<[f64; 2]>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let n = points.len();
        let data = points
            .into_iter()
            .flat_map(|p| self.frame.to_pixel(p))
            .collect();
        array(py, data, &[n, 2])
    }
}

fn convergence_name(c: Convergence) -> &'static str {
    match c {
        Convergence::Converged => "converged",
        Convergence::FixedIterations => "fixed_iterations",
        _ => "not_converged",
    }
}

fn method_name(m: Method) -> &'static str {
    match m {
        Method::Paper => "paper",
        _ => "exact",
    }
}

#[pymethods]
impl Fit {
    /// Shape coefficients α, float64 ``(K,)``.
    #[getter]
    fn alpha<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let a = &self.result.alpha;
        array(py, a.clone(), &[a.len()])
    }

    /// The scale f (pixels per model unit).
    #[getter]
    fn scale(&self) -> f64 {
        self.result.camera.scale
    }

    /// R, float64 ``(3, 3)``, a proper rotation from the model frame to the y-up camera
    /// frame (``R = Rz(roll)·Ry(yaw)·Rx(pitch)``).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let r = self.result.camera.rotation.rows();
        array(py, r.as_flattened().to_vec(), &[3, 3])
    }

    /// ``(pitch, yaw, roll)`` in degrees, float64 ``(3,)``.
    #[getter]
    fn angles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let a = self.result.angles;
        array(py, vec![a.pitch, a.yaw, a.roll], &[3])
    }

    /// t2d = ``(tx, ty)``, float64 ``(2,)``, in the y-up image frame (as ``params.csv``).
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array(py, self.result.camera.translation.to_vec(), &[2])
    }

    /// Root mean square landmark error in pixels over the observed landmarks.
    #[getter]
    fn rmse(&self) -> f64 {
        self.result.rmse
    }

    /// The value of eq. 8 at the result.
    #[getter]
    fn objective(&self) -> f64 {
        self.result.objective
    }

    /// Algorithm 1 steps plus Levenberg–Marquardt trials.
    #[getter]
    fn iterations(&self) -> usize {
        self.result.iterations
    }

    /// Whether a convergence test passed (a stationary point of eq. 8 to the tolerances);
    /// always False for ``"paper"``, which runs a fixed number of iterations.
    #[getter]
    fn converged(&self) -> bool {
        self.result.converged()
    }

    /// How the fit stopped: ``"converged"``, ``"not_converged"`` (``"exact"`` hit its
    /// iteration limit; still the best point found) or ``"fixed_iterations"`` (``"paper"``).
    #[getter]
    fn convergence(&self) -> &'static str {
        convergence_name(self.result.convergence)
    }

    /// The λ of eq. 8 the fit used (the one given, or the model's own).
    #[getter]
    fn lam(&self) -> f64 {
        self.result.lambda
    }

    /// ``"exact"`` or ``"paper"``.
    #[getter]
    fn method(&self) -> &'static str {
        method_name(self.result.method)
    }

    /// The scheme fitted.
    #[getter]
    fn scheme(&self) -> String {
        self.prepared.scheme.name.clone()
    }

    /// The image height H used for the y flip, or None (flipped about 0).
    #[getter]
    fn image_height(&self) -> Option<f64> {
        self.frame.height
    }

    /// The fitted shape ``S(α)`` (eq. 2), float64 ``(n, 3)`` in the model frame.
    fn shape<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let s = self.result.shape(&self.model).map_err(fit_error)?;
        array(
            py,
            s.vertices.as_flattened().to_vec(),
            &[s.vertices.len(), 3],
        )
    }

    /// Every vertex of ``S(α)`` projected by eq. 3, float64 ``(n, 2)`` in pixels (y down).
    fn projected<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let p = self.result.projected(&self.model).map_err(fit_error)?;
        self.pixels(py, p)
    }

    /// The fitted position of every landmark of the scheme, missing ones included, float64
    /// ``(N, 2)`` in pixels (y down).
    fn landmarks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self
            .result
            .landmarks(&self.model, &self.prepared.scheme)
            .map_err(fit_error)?;
        self.pixels(py, l)
    }

    fn __repr__(&self) -> String {
        let r = &self.result;
        format!(
            "<cafm.Fit {} scale {:.4}, pitch {:.2}°, yaw {:.2}°, roll {:.2}°, RMSE {:.3} px, \
             objective {:.6}, {} iterations, {}>",
            method_name(r.method),
            r.camera.scale,
            r.angles.pitch,
            r.angles.yaw,
            r.angles.roll,
            r.rmse,
            r.objective,
            r.iterations,
            convergence_name(r.convergence)
        )
    }
}

/// The results of :meth:`Model.fit_batch`, one row per input row. Failed rows are NaN
/// (``iterations`` −1, ``converged`` False), ``ok`` False, and ``reasons`` says why.
#[pyclass(frozen, module = "cafm", get_all)]
pub struct BatchFit {
    /// Shape coefficients, float64 ``(rows, K)``.
    alpha: Py<PyArrayDyn<f64>>,
    /// Scale f, float64 ``(rows,)``.
    scale: Py<PyArrayDyn<f64>>,
    /// R, float64 ``(rows, 3, 3)``.
    rotation: Py<PyArrayDyn<f64>>,
    /// ``(pitch, yaw, roll)`` in degrees, float64 ``(rows, 3)``.
    angles: Py<PyArrayDyn<f64>>,
    /// t2d in the y-up image frame, float64 ``(rows, 2)``.
    translation: Py<PyArrayDyn<f64>>,
    /// Landmark RMSE in pixels, float64 ``(rows,)``.
    rmse: Py<PyArrayDyn<f64>>,
    /// eq. 8 at the result, float64 ``(rows,)``.
    objective: Py<PyArrayDyn<f64>>,
    /// Iterations, int64 ``(rows,)``, −1 for failed rows.
    iterations: Py<PyArrayDyn<i64>>,
    /// Whether a convergence test passed, bool ``(rows,)`` (False for ``"paper"``).
    converged: Py<PyArrayDyn<bool>>,
    /// How each fit stopped (``Fit.convergence``); None for failed rows.
    convergence: Vec<Option<&'static str>>,
    /// Whether the row was fitted, bool ``(rows,)``.
    ok: Py<PyArrayDyn<bool>>,
    /// None for fitted rows, else why the row failed.
    reasons: Vec<Option<String>>,
}

impl BatchFit {
    pub(crate) fn new(
        py: Python<'_>,
        k: usize,
        results: &[Result<FitResult, String>],
    ) -> PyResult<Self> {
        let rows = results.len();
        let nan = f64::NAN;
        let mut alpha = Vec::with_capacity(rows * k);
        let mut scale = Vec::with_capacity(rows);
        let mut rotation = Vec::with_capacity(rows * 9);
        let mut angles = Vec::with_capacity(rows * 3);
        let mut translation = Vec::with_capacity(rows * 2);
        let mut rmse = Vec::with_capacity(rows);
        let mut objective = Vec::with_capacity(rows);
        let mut iterations = Vec::with_capacity(rows);
        let mut converged = Vec::with_capacity(rows);
        let mut convergence = Vec::with_capacity(rows);
        let mut ok = Vec::with_capacity(rows);
        let mut reasons = Vec::with_capacity(rows);
        for r in results {
            match r {
                Ok(f) => {
                    alpha.extend_from_slice(&f.alpha);
                    scale.push(f.camera.scale);
                    rotation.extend_from_slice(f.camera.rotation.rows().as_flattened());
                    angles.extend([f.angles.pitch, f.angles.yaw, f.angles.roll]);
                    translation.extend(f.camera.translation);
                    rmse.push(f.rmse);
                    objective.push(f.objective);
                    iterations.push(i64::try_from(f.iterations).unwrap_or(i64::MAX));
                    converged.push(f.converged());
                    convergence.push(Some(convergence_name(f.convergence)));
                    ok.push(true);
                    reasons.push(None);
                }
                Err(reason) => {
                    alpha.extend(std::iter::repeat_n(nan, k));
                    scale.push(nan);
                    rotation.extend([nan; 9]);
                    angles.extend([nan; 3]);
                    translation.extend([nan; 2]);
                    rmse.push(nan);
                    objective.push(nan);
                    iterations.push(-1);
                    converged.push(false);
                    convergence.push(None);
                    ok.push(false);
                    reasons.push(Some(format!("fit failed: {reason}")));
                }
            }
        }
        Ok(Self {
            alpha: array(py, alpha, &[rows, k])?.unbind(),
            scale: array(py, scale, &[rows])?.unbind(),
            rotation: array(py, rotation, &[rows, 3, 3])?.unbind(),
            angles: array(py, angles, &[rows, 3])?.unbind(),
            translation: array(py, translation, &[rows, 2])?.unbind(),
            rmse: array(py, rmse, &[rows])?.unbind(),
            objective: array(py, objective, &[rows])?.unbind(),
            iterations: array(py, iterations, &[rows])?.unbind(),
            converged: array(py, converged, &[rows])?.unbind(),
            convergence,
            ok: array(py, ok, &[rows])?.unbind(),
            reasons,
        })
    }
}

#[pymethods]
impl BatchFit {
    fn __len__(&self) -> usize {
        self.reasons.len()
    }

    fn __repr__(&self) -> String {
        let failed = self.reasons.iter().filter(|r| r.is_some()).count();
        format!(
            "<cafm.BatchFit {} rows, {} fitted, {failed} failed>",
            self.reasons.len(),
            self.reasons.len() - failed
        )
    }
}
