//! `cafm.Posterior`: the Laplace posterior of a fit (``Fit.posterior()``), as numpy arrays.

use std::sync::Arc;

use cafm::fit::{
    Covariance, GroupPosterior as LibGroupPosterior, LandmarkNoise, NoiseSource,
    Posterior as LibPosterior,
};
use cafm::model::MorphableModel;
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::convert::{array, fit_error};

/// `noise` of `Fit.posterior`: None (1 px), a positive number, or `"estimated"`.
pub fn parse_noise(noise: Option<&Bound<'_, PyAny>>) -> PyResult<LandmarkNoise> {
    let Some(noise) = noise else {
        return Ok(LandmarkNoise::default());
    };
    if let Ok(s) = noise.extract::<f64>() {
        if s.is_finite() && s > 0.0 {
            return Ok(LandmarkNoise::Fixed(s));
        }
        return Err(PyValueError::new_err(format!(
            "noise must be a positive number of pixels or \"estimated\", got {s}"
        )));
    }
    match noise.extract::<String>().as_deref() {
        Ok("estimated") => Ok(LandmarkNoise::Estimated),
        _ => Err(PyValueError::new_err(format!(
            "noise must be a positive number of pixels or \"estimated\", got {}",
            noise.repr()?
        ))),
    }
}

fn matrix<'py>(py: Python<'py>, c: &Covariance) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    array(py, c.as_slice().to_vec(), &[c.dim(), c.dim()])
}

/// The Laplace posterior of one fit (from :meth:`Fit.posterior`): eq. 8 is ``2σ_n²`` times
/// the negative log posterior of landmark noise σ_n and the prior ``αⱼ ~ N(0, σⱼ²σ_n²/λ)``;
/// its covariance is ``σ_n²·(JᵀJ + diag(0, Λ))⁻¹`` over the 6 + K variables
/// ``(ω (3, radians, R = R̂·exp([ω]×)), log f, t2d (2, y-up frame), α (K))``.
#[pyclass(frozen, module = "cafm")]
pub struct Posterior {
    model: Arc<MorphableModel>,
    inner: LibPosterior,
}

impl Posterior {
    pub(crate) fn new(model: Arc<MorphableModel>, inner: LibPosterior) -> Self {
        Self { model, inner }
    }

    fn vertex(&self, vertex: i64) -> PyResult<usize> {
        let n = self.model.vertex_count();
        usize::try_from(vertex)
            .ok()
            .filter(|&v| v < n)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "vertex {vertex} is out of range (the model has {n} vertices)"
                ))
            })
    }
}

#[pymethods]
impl Posterior {
    /// σ_n, pixels per coordinate: the one given, or the estimate ``√(L/(2n − 6))``.
    #[getter]
    fn noise_sigma(&self) -> f64 {
        self.inner.noise_sigma()
    }

    /// ``"given"`` or ``"estimated"``.
    #[getter]
    fn noise_source(&self) -> &'static str {
        self.inner.noise_source().as_str()
    }

    /// The degrees of freedom of an estimated σ_n, ``2n − 6``; None when σ_n was given.
    #[getter]
    fn degrees_of_freedom(&self) -> Option<usize> {
        match self.inner.noise_source() {
            NoiseSource::Estimated { degrees_of_freedom } => Some(degrees_of_freedom),
            _ => None,
        }
    }

    /// The joint covariance, float64 ``(6 + K, 6 + K)`` over ``(ω, log f, t2d, α)``.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        matrix(py, self.inner.covariance())
    }

    /// Covariance of α, float64 ``(K, K)``, the camera marginalised.
    #[getter]
    fn alpha_covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        matrix(py, &self.inner.alpha_covariance())
    }

    /// Posterior standard deviation of each αⱼ, float64 ``(K,)``.
    #[getter]
    fn alpha_sd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let s = self.inner.alpha_sd();
        let k = s.len();
        array(py, s, &[k])
    }

    /// Covariance of the camera parameters ``(ω, log f, t2d)``, float64 ``(6, 6)``, the
    /// shape marginalised.
    #[getter]
    fn pose_covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        matrix(py, &self.inner.pose_covariance())
    }

    /// Standard deviation of the scale f (delta method, ``f·sd(log f)``).
    #[getter]
    fn scale_sd(&self) -> f64 {
        self.inner.camera_sd().scale
    }

    /// Standard deviations of ``(pitch, yaw, roll)``, degrees, float64 ``(3,)`` (delta
    /// method; not meaningful at |yaw| = 90°).
    #[getter]
    fn angles_sd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let a = self.inner.camera_sd().angles;
        array(py, vec![a.pitch, a.yaw, a.roll], &[3])
    }

    /// Standard deviations of t2d, pixels, float64 ``(2,)``.
    #[getter]
    fn translation_sd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array(py, self.inner.camera_sd().translation.to_vec(), &[2])
    }

    /// Each vertex's RMS posterior sd in model units, ``√(tr Σ_v / 3)`` with Σ_v the 3 × 3
    /// covariance of the vertex from α's, float64 ``(n,)`` (``vertex_sigma.npy``'s row).
    fn vertex_rms_sd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let s = py
            .detach(|| self.inner.vertex_rms_sd(&self.model))
            .map_err(fit_error)?;
        let n = s.len();
        array(py, s, &[n])
    }

    /// The 3 × 3 covariance of ``vertex`` in the model frame (from α's), float64 ``(3, 3)``.
    fn vertex_covariance<'py>(
        &self,
        py: Python<'py>,
        vertex: i64,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = self.vertex(vertex)?;
        let c = self
            .inner
            .vertex_covariance(&self.model, v)
            .map_err(fit_error)?;
        array(py, c.as_flattened().to_vec(), &[3, 3])
    }

    /// The 2 × 2 covariance of ``vertex``'s image position (shape and camera), float64
    /// ``(2, 2)`` in pixels with y down (the y-up frame's x–y covariance changes sign).
    fn vertex_image_covariance<'py>(
        &self,
        py: Python<'py>,
        vertex: i64,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = self.vertex(vertex)?;
        let [[xx, xy], [yx, yy]] = self
            .inner
            .vertex_image_covariance(&self.model, v)
            .map_err(fit_error)?;
        array(py, vec![xx, -xy, -yx, yy], &[2, 2])
    }

    fn __repr__(&self) -> String {
        let c = self.inner.camera_sd();
        format!(
            "<cafm.Posterior σ_n {:.3} px ({}), sd f {:.4}, sd pitch {:.2}°, yaw {:.2}°, roll \
             {:.2}°>",
            self.inner.noise_sigma(),
            self.inner.noise_source().as_str(),
            c.scale,
            c.angles.pitch,
            c.angles.yaw,
            c.angles.roll
        )
    }
}

/// The Laplace posterior of a group fit (from :meth:`GroupFit.posterior`): the shared α's
/// covariance with every camera marginalised, and per image a :class:`Posterior` over that
/// image's camera and the shared α (the other cameras marginalised).
#[pyclass(frozen, module = "cafm")]
pub struct GroupPosterior {
    noise: f64,
    source: NoiseSource,
    alpha: Covariance,
    images: Vec<Py<Posterior>>,
}

impl GroupPosterior {
    pub(crate) fn new(
        py: Python<'_>,
        model: Arc<MorphableModel>,
        inner: LibGroupPosterior,
    ) -> PyResult<Self> {
        let images = inner
            .images()
            .iter()
            .map(|p| Py::new(py, Posterior::new(model.clone(), p.clone())))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            noise: inner.noise_sigma(),
            source: inner.noise_source(),
            alpha: inner.alpha_covariance().clone(),
            images,
        })
    }
}

#[pymethods]
impl GroupPosterior {
    /// σ_n, pixels per coordinate: the one given, or the estimate from every image's
    /// residuals.
    #[getter]
    fn noise_sigma(&self) -> f64 {
        self.noise
    }

    /// ``"given"`` or ``"estimated"``.
    #[getter]
    fn noise_source(&self) -> &'static str {
        self.source.as_str()
    }

    /// Covariance of the shared α, float64 ``(K, K)``, every camera marginalised.
    #[getter]
    fn alpha_covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        matrix(py, &self.alpha)
    }

    /// Posterior sd of each shared αⱼ, ``(K,)``.
    #[getter]
    fn alpha_sd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let k = self.alpha.dim();
        let sd: Vec<f64> = (0..k).map(|j| self.alpha.get(j, j).sqrt()).collect();
        array(py, sd, &[k])
    }

    /// One :class:`Posterior` per image, in input order (its camera and the shared α).
    #[getter]
    fn images<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.images.iter().map(|p| p.clone_ref(py)))
    }

    fn __len__(&self) -> usize {
        self.images.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<cafm.GroupPosterior {} images, σ_n {:.4} px ({})>",
            self.images.len(),
            self.noise,
            self.source.as_str()
        )
    }
}
