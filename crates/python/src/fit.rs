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

/// `projected − observed` of each landmark in pixels (y down, so the y-up frame's y
/// component changes sign), NaN for the missing ones.
fn pixel_residuals(residuals: &[Option<[f64; 2]>], out: &mut Vec<f64>) {
    out.extend(residuals.iter().flat_map(|&r| pixel_residual(r)));
}

/// One landmark's [`pixel_residuals`].
fn pixel_residual(r: Option<[f64; 2]>) -> [f64; 2] {
    r.map_or([f64::NAN; 2], |[x, y]| [x, -y])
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
        Convergence::name(self.result.convergence)
    }

    /// The λ of eq. 8 the fit used (the one given, or the model's own).
    #[getter]
    fn lam(&self) -> f64 {
        self.result.lambda
    }

    /// ``"exact"`` or ``"paper"``.
    #[getter]
    fn method(&self) -> &'static str {
        Method::name(self.result.method)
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
            Method::name(r.method),
            r.camera.scale,
            r.angles.pitch,
            r.angles.yaw,
            r.angles.roll,
            r.rmse,
            r.objective,
            r.iterations,
            Convergence::name(r.convergence)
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
        Convergence::name(self.convergence)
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
            Convergence::name(self.convergence)
        )
    }
}
