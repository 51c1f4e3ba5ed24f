//! `cafm.Fit`, `cafm.BatchFit` and `cafm.GroupFit`: the results of eq. 8, as numpy arrays.
//!
//! A `Fit` keeps the library's result and computes the 1256-vertex arrays (`shape()`,
//! `projected()`, `posed()`) and the posterior only when asked: a plain call pays for
//! none of them.

use std::sync::Arc;

use cafm::camera::ImageFrame;
use cafm::fit::{Convergence, FitError, FitResult, GroupFit as LibGroupFit, Landmarks, Method};
use cafm::model::MorphableModel;
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::convert::{array, fit_error};
use crate::model::Prepared;
use crate::posterior::{GroupPosterior, Posterior, parse_noise};

/// One fitted image (eq. 8): shape coefficients α and the weak-perspective camera
/// ``x = f·Pr·R·X + t2d`` (eq. 3) in the y-up image frame (pixel y = H − y).
#[pyclass(frozen, module = "cafm")]
pub struct Fit {
    model: Arc<MorphableModel>,
    prepared: Arc<Prepared>,
    /// The landmarks fitted (y-up frame), kept for the posterior.
    landmarks: Landmarks,
    result: FitResult,
    frame: ImageFrame,
}

impl Fit {
    pub(crate) fn new(
        model: Arc<MorphableModel>,
        prepared: Arc<Prepared>,
        landmarks: Landmarks,
        result: FitResult,
        frame: ImageFrame,
    ) -> Self {
        Self {
            model,
            prepared,
            landmarks,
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

/// `projected − observed` of each landmark in pixels (y down, so the y-up frame's y
/// component changes sign), NaN for the missing ones.
fn pixel_residuals(residuals: &[Option<[f64; 2]>], out: &mut Vec<f64>) {
    out.extend(
        residuals
            .iter()
            .flat_map(|r| r.map_or([f64::NAN; 2], |[x, y]| [x, -y])),
    );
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

    /// Algorithm 1 steps plus (``"exact"``) Newton trials.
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

    /// Every vertex of ``S(α)`` in the y-up camera frame, ``f·R·X + (t2d, 0)``, float64
    /// ``(n, 3)`` (the reference's ``transformed_Shape.npy``; x, y are the y-up image frame).
    fn posed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = self.result.posed(&self.model).map_err(fit_error)?;
        let n = v.len();
        array(py, v.as_flattened().to_vec(), &[n, 3])
    }

    /// ``projected − observed`` of each landmark, float64 ``(N, 2)`` in pixels (y down),
    /// NaN for missing landmarks (weight-0 landmarks included).
    #[getter]
    fn residuals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let mut out = Vec::with_capacity(2 * self.result.residuals.len());
        pixel_residuals(&self.result.residuals, &mut out);
        let n = self.result.residuals.len();
        array(py, out, &[n, 2])
    }

    /// Each landmark's final IRLS weight of the robust loss, ``ρ'(e)/(2e)`` at its residual
    /// distance e, float64 ``(N,)``: 1 for the squared loss, near 0 for points a robust fit
    /// distrusted, NaN for missing landmarks.
    #[getter]
    fn robust_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let w: Vec<f64> = self
            .result
            .robust_weights
            .iter()
            .map(|w| w.unwrap_or(f64::NAN))
            .collect();
        let n = w.len();
        array(py, w, &[n])
    }

    /// The objective actually minimised, ``Σ wᵢ·ρ(eᵢ) + λ Σ (αⱼ/σⱼ)²`` (equal to
    /// :attr:`objective` for the squared loss).
    #[getter]
    fn loss_objective(&self) -> f64 {
        self.result.loss_objective
    }

    /// The Laplace posterior at this fit (computed now, not during the fit):
    /// ``σ_n²·(JᵀJ + diag(0, Λ))⁻¹`` over ``(ω, log f, t2d, α)``, J the Jacobian of the
    /// weighted residuals. ``noise``: σ_n per coordinate in pixels (1), or ``"estimated"``
    /// for ``σ̂_n² = L/(2n − 6)``. Meaningful for ``"exact"`` fits (a stationary point).
    #[pyo3(signature = (noise=None))]
    fn posterior(&self, py: Python<'_>, noise: Option<&Bound<'_, PyAny>>) -> PyResult<Posterior> {
        let noise = parse_noise(noise)?;
        let post = py
            .detach(|| {
                self.prepared
                    .fitter
                    .posterior(&self.landmarks, &self.result, noise)
            })
            .map_err(fit_error)?;
        Ok(Posterior::new(self.model.clone(), post))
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

impl BatchFit {
    /// The arrays of `results` (K components, N landmarks each).
    pub(crate) fn new(
        py: Python<'_>,
        k: usize,
        n: usize,
        results: &[Result<FitResult, FitError>],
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
        let mut loss_objective = Vec::with_capacity(rows);
        let mut residuals = Vec::with_capacity(rows * n * 2);
        let mut iterations = Vec::with_capacity(rows);
        let mut converged = Vec::with_capacity(rows);
        let mut ok = Vec::with_capacity(rows);
        let mut stops = Vec::with_capacity(rows);
        let mut failures = Vec::with_capacity(rows);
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
                    loss_objective.push(f.loss_objective);
                    pixel_residuals(&f.residuals, &mut residuals);
                    iterations.push(i64::try_from(f.iterations).unwrap_or(i64::MAX));
                    converged.push(f.converged());
                    ok.push(true);
                    stops.push(Some(f.convergence));
                    failures.push(None);
                }
                Err(reason) => {
                    alpha.extend(std::iter::repeat_n(nan, k));
                    scale.push(nan);
                    rotation.extend([nan; 9]);
                    angles.extend([nan; 3]);
                    translation.extend([nan; 2]);
                    rmse.push(nan);
                    objective.push(nan);
                    loss_objective.push(nan);
                    residuals.extend(std::iter::repeat_n(nan, 2 * n));
                    iterations.push(-1);
                    converged.push(false);
                    ok.push(false);
                    stops.push(None);
                    failures.push(Some(format!("fit failed: {reason}")));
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
            loss_objective: array(py, loss_objective, &[rows])?.unbind(),
            residuals: array(py, residuals, &[rows, n, 2])?.unbind(),
            iterations: array(py, iterations, &[rows])?.unbind(),
            converged: array(py, converged, &[rows])?.unbind(),
            ok: array(py, ok, &[rows])?.unbind(),
            stops,
            failures,
        })
    }
}

#[pymethods]
impl BatchFit {
    /// How each fit stopped (``Fit.convergence``), None for failed rows; a list made when
    /// asked for (the fit itself makes no per-row Python objects).
    #[getter]
    fn convergence(&self) -> Vec<Option<&'static str>> {
        self.stops.iter().map(|c| c.map(convergence_name)).collect()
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

/// The result of :meth:`Model.fit_group`: one shape α shared by every image, and a camera
/// per image (eq. 8 summed over the images, λ Σ (αⱼ/σⱼ)² counted once).
#[pyclass(frozen, module = "cafm")]
pub struct GroupFit {
    alpha: Vec<f64>,
    images: Vec<Py<Fit>>,
    objective: f64,
    lambda: f64,
    iterations: usize,
    convergence: Convergence,
    /// What `posterior` needs: the model, the fitter, the images' landmarks and the result.
    model: Arc<MorphableModel>,
    prepared: Arc<Prepared>,
    sets: Vec<Landmarks>,
    group: LibGroupFit,
}

impl GroupFit {
    pub(crate) fn new(
        py: Python<'_>,
        model: &Arc<MorphableModel>,
        prepared: &Arc<Prepared>,
        sets: Vec<Landmarks>,
        heights: &[Option<f64>],
        group: LibGroupFit,
    ) -> PyResult<Self> {
        if sets.len() != group.images.len() {
            return Err(PyValueError::new_err(
                "the group fit returned a different number of images",
            ));
        }
        let images = sets
            .iter()
            .zip(&group.images)
            .zip(heights)
            .map(|((l, r), &height)| {
                let fit = Fit::new(
                    model.clone(),
                    prepared.clone(),
                    l.clone(),
                    r.clone(),
                    ImageFrame { height },
                );
                Py::new(py, fit)
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            alpha: group.alpha.clone(),
            images,
            objective: group.objective,
            lambda: group.lambda,
            iterations: group.iterations,
            convergence: group.convergence,
            model: model.clone(),
            prepared: prepared.clone(),
            sets,
            group,
        })
    }
}

#[pymethods]
impl GroupFit {
    /// The shared shape coefficients α, float64 ``(K,)``.
    #[getter]
    fn alpha<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array(py, self.alpha.clone(), &[self.alpha.len()])
    }

    /// One :class:`Fit` per image, in input order, each with the shared α and its own
    /// camera; each one's ``objective`` is eq. 8 of that image alone (its data term plus
    /// the prior).
    #[getter]
    fn images<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.images.iter().map(|f| f.clone_ref(py)))
    }

    /// The group objective: every image's data term plus λ Σ (αⱼ/σⱼ)² once.
    #[getter]
    fn objective(&self) -> f64 {
        self.objective
    }

    /// The λ used.
    #[getter]
    fn lam(&self) -> f64 {
        self.lambda
    }

    /// Joint refinement iterations, after the single fits that start it.
    #[getter]
    fn iterations(&self) -> usize {
        self.iterations
    }

    /// Whether the joint refinement passed a convergence test.
    #[getter]
    fn converged(&self) -> bool {
        self.convergence == Convergence::Converged
    }

    /// How the joint refinement stopped (as :attr:`Fit.convergence`).
    #[getter]
    fn convergence(&self) -> &'static str {
        convergence_name(self.convergence)
    }

    /// The Laplace posterior of the group fit (computed now): the inverse Gauss–Newton
    /// Hessian of the summed eq. 8 over every camera and the shared α, scaled by σ_n².
    /// ``noise`` as in :meth:`Fit.posterior` (``"estimated"`` uses ``Σ (2n_g − 6)``
    /// degrees of freedom). A group of one gives :meth:`Fit.posterior`'s.
    #[pyo3(signature = (noise=None))]
    fn posterior(
        &self,
        py: Python<'_>,
        noise: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<GroupPosterior> {
        let noise = parse_noise(noise)?;
        let post = py
            .detach(|| {
                self.prepared
                    .fitter
                    .group_posterior(&self.sets, &self.group, noise)
            })
            .map_err(fit_error)?;
        GroupPosterior::new(py, self.model.clone(), post)
    }

    fn __len__(&self) -> usize {
        self.images.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<cafm.GroupFit {} images, objective {:.6}, {} iterations, {}>",
            self.images.len(),
            self.objective,
            self.iterations,
            convergence_name(self.convergence)
        )
    }
}
