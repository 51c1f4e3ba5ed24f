//! `cafm.Fit`: the result of eq. 8 for one image, as numpy arrays.
//!
//! A `Fit` keeps the library's result and computes the 1256-vertex arrays (`shape()`,
//! `projected()`, `posed()`) and the posterior only when asked: a plain call pays for
//! none of them.

use std::sync::Arc;

use cafm::camera::ImageFrame;
use cafm::fit::{Convergence, FitResult, Landmarks, Method};
use cafm::model::MorphableModel;
use numpy::PyArrayDyn;
use pyo3::prelude::*;

use crate::convert::{array, fit_error};
use crate::posterior::{Posterior, parse_noise};
use crate::prepared::Prepared;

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
pub(crate) fn pixel_residual(r: Option<[f64; 2]>) -> [f64; 2] {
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

    /// The fitted head's texture from ``photo``, in the model's UV atlas (``Model.uv``):
    /// uint8 ``(size, size, 4)`` RGBA, row 0 at ``v = 0`` (glTF's convention), as
    /// ``fit_dataset``'s ``texture`` output writes it. ``photo`` is a path to a JPEG or PNG
    /// (greyscale, 16-bit and CMYK are converted, an EXIF orientation is not applied: each
    /// emits a ``UserWarning``) or a uint8 ``(H, W, 3)`` / ``(H, W, 4)`` array, the image
    /// the landmarks were given on. Alpha: 255 seen in the photo, 192 from the mirror
    /// texel, 128 filled inside a chart, 64 the dilated margin, 0 no information.
    /// ``size``: 64–8192 texels. ValueError when the fit's ``image_height`` differs from the
    /// photo's height (the landmarks would not line up).
    #[pyo3(signature = (photo, size=1024))]
    fn texture<'py>(
        &self,
        py: Python<'py>,
        photo: &Bound<'py, PyAny>,
        size: u32,
    ) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
        let (image, notes) = crate::texture::read_photo(photo)?;
        for note in notes {
            let warnings = py.import("warnings")?;
            warnings.call_method1("warn", (format!("texture: {note}"),))?;
        }
        let photo_h = f64::from(image.height());
        if let Some(h) = self.frame.height
            && (h - photo_h).abs() > 0.5
        {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "the fit's image_height is {h} but the photo is {}×{}: the landmarks would \
                 not line up",
                image.width(),
                image.height()
            )));
        }
        // The fit's y-up frame is `h − y_pixel` (h = 0 when no height was given); the
        // extraction's is `H − y_pixel` with H the photo's height.
        let mut camera = self.result.camera;
        camera.translation[1] += photo_h - self.frame.height.unwrap_or(0.0);
        let shape = self.result.shape(&self.model).map_err(fit_error)?.vertices;
        let model = &*self.model;
        let textures = &self.prepared.textures;
        let rgba = py.detach(|| -> PyResult<Vec<u8>> {
            let layout = textures.layout(model, size)?;
            crate::texture::extract(&layout, &shape, &camera, &image)
        })?;
        let n = size as usize;
        array(py, rgba, &[n, n, 4])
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
