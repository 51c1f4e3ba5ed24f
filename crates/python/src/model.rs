//! `cafm.Model`: the morphable model of eq. 2 and fitting with it (eq. 8).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use cafm::camera::ImageFrame;
use cafm::dataset::SchemeChoice;
use cafm::fit::{FitOptions, Fitter, Landmarks, Loss};
use cafm::model::{LandmarkScheme, MorphableModel, Spread};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::batch::{BatchColumns, BatchFit};
use crate::convert::{array, fit_error, floats, model_error};
use crate::fit::Fit;
use crate::group::GroupFit;
use crate::options::{fit_options, frame, heights_of, parse_loss};
use crate::points::{check_points, landmarks, weights_of};
use crate::prepared::Prepared;
use crate::texture::{TextureCache, UvLayout};
use crate::workers::{BatchInput, fit_one, fit_rows, worker_pool};

/// A linear 3D morphable model (eq. 2): ``S(α) = S̄ + Σ αᵢ sᵢ``, with triangles and
/// landmark schemes.
///
/// Load the released CAFM folder (``meanFace.npy``, ``PCA.npy``, ``shapeEV.npy``,
/// ``mesh.npy``) or a model file written by cafm with :meth:`Model.load`. The model frame
/// is y up, the face looking towards +z.
#[pyclass(frozen, module = "cafm")]
pub struct Model {
    pub(crate) inner: Arc<MorphableModel>,
    prepared: Mutex<HashMap<String, Arc<Prepared>>>,
    textures: Arc<TextureCache>,
}

impl Model {
    pub(crate) fn wrap(model: MorphableModel) -> Self {
        Self {
            inner: Arc::new(model),
            prepared: Mutex::new(HashMap::new()),
            textures: Arc::new(TextureCache::default()),
        }
    }

    /// The scheme named `scheme` (one the model carries, or a `.json`/`.toml` scheme file)
    /// with its fitter, prepared on first use.
    pub(crate) fn prepared(&self, scheme: &str) -> PyResult<Arc<Prepared>> {
        let mut cache = self
            .prepared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(p) = cache.get(scheme) {
            return Ok(p.clone());
        }
        let model = &*self.inner;
        let scheme_value = match SchemeChoice::parse(scheme) {
            SchemeChoice::File(path) => {
                LandmarkScheme::read(&path, model.vertex_count()).map_err(model_error)?
            }
            _ => model.scheme(scheme).cloned().ok_or_else(|| {
                PyValueError::new_err(format!(
                    "the model has no landmark scheme {scheme:?} (it has: {}; or give a \
                     .json/.toml scheme file)",
                    scheme_names(model).join(", ")
                ))
            })?,
        };
        let fitter =
            Fitter::new(model, &scheme_value, FitOptions::for_model(model)).map_err(fit_error)?;
        let p = Arc::new(Prepared {
            scheme: scheme_value,
            fitter,
            textures: self.textures.clone(),
        });
        cache.insert(scheme.to_string(), p.clone());
        Ok(p)
    }

    fn alpha(&self, alpha: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<f64>> {
        let Some(alpha) = alpha else {
            return Ok(Vec::new());
        };
        let a = floats(alpha, "alpha")?;
        if a.shape.len() != 1 {
            return Err(PyValueError::new_err(format!(
                "alpha must be one-dimensional (K = {} coefficients at most), got shape {}",
                self.inner.component_count(),
                a.shape_text()
            )));
        }
        Ok(a.data)
    }
}

/// The names of the schemes `model` carries, in order.
fn scheme_names(model: &MorphableModel) -> Vec<&str> {
    model.schemes().iter().map(|s| s.name.as_str()).collect()
}

#[pymethods]
impl Model {
    /// Loads a model: the released CAFM folder (``meanFace.npy``, ``PCA.npy``,
    /// ``shapeEV.npy``, ``mesh.npy``) when ``path`` is a folder, else a model file written by
    /// cafm. Raises OSError (FileNotFoundError) when it cannot be read, ValueError when its
    /// content is wrong; the message names the file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let model = py
            .detach(|| MorphableModel::load(&path))
            .map_err(model_error)?;
        Ok(Self::wrap(model))
    }

    /// Number of vertices n.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.vertex_count()
    }

    /// Number of shape components K.
    #[getter]
    fn n_components(&self) -> usize {
        self.inner.component_count()
    }

    /// The mean shape S̄, float64 ``(n, 3)``, in the model frame.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let m = &*self.inner;
        array(py, m.mean().as_flattened().to_vec(), &[m.vertex_count(), 3])
    }

    /// The basis, float64 ``(K, n, 3)``: ``basis[i]`` is component sᵢ (a row of
    /// ``PCA.npy`` reshaped to ``(n, 3)``). Not orthonormal in general.
    #[getter]
    fn basis<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let m = &*self.inner;
        array(
            py,
            m.basis().to_vec(),
            &[m.component_count(), m.vertex_count(), 3],
        )
    }

    /// σ of each component, float64 ``(K,)``: the regulariser scale of eq. 8.
    #[getter]
    fn sigma<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let s = self.inner.sigma();
        array(py, s.to_vec(), &[s.len()])
    }

    /// Triangles, int64 ``(m, 3)``, 0-based, counter-clockwise seen from outside.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
        let t = self.inner.triangles();
        let data = t.as_flattened().iter().map(|&i| i64::from(i)).collect();
        array(py, data, &[t.len(), 3])
    }

    /// The model's UV atlas (:class:`UvAtlas`), unwrapped from the mean shape on first use
    /// (deterministic: the same model always gets the same bits) and kept with this object.
    /// Every texture of the model (``Fit.texture``, ``fit_dataset``'s ``texture`` output)
    /// is laid out in it.
    #[getter]
    fn uv(&self, py: Python<'_>) -> PyResult<UvLayout> {
        let model = &*self.inner;
        let atlas = py.detach(|| self.textures.atlas(model))?;
        Ok(UvLayout::new(atlas))
    }

    /// Names of the landmark schemes the model carries (``["cafm13", "cat9"]`` for the
    /// release).
    #[getter]
    fn schemes(&self) -> Vec<String> {
        scheme_names(&self.inner)
            .into_iter()
            .map(String::from)
            .collect()
    }

    /// Whether σ is the data's spread (``"data_spread"``, models built by cafm) or only
    /// scales the regulariser (``"regulariser_scale"``, the CAFM release); it sets the
    /// default λ and sampling spread.
    #[getter]
    fn sigma_meaning(&self) -> &'static str {
        match self.inner.sigma_meaning() {
            cafm::model::SigmaMeaning::RegulariserScale => "regulariser_scale",
            _ => "data_spread",
        }
    }

    /// The λ of eq. 8 used when ``lam=None``: 3000 (the paper's) for the release, 1 for
    /// models built by cafm.
    #[getter]
    fn default_lam(&self) -> f64 {
        FitOptions::default().resolved_lambda(&self.inner)
    }

    /// The landmark names of ``scheme``, in order (the rows of ``points`` for :meth:`fit`).
    fn landmark_names(&self, scheme: &str) -> PyResult<Vec<String>> {
        let p = self.prepared(scheme)?;
        Ok(p.scheme.landmarks.iter().map(|l| l.name.clone()).collect())
    }

    /// ``S(α) = S̄ + Σ αᵢ sᵢ`` (eq. 2), float64 ``(n, 3)``. ``alpha`` may be shorter than K
    /// (missing coefficients are 0); longer or non-finite is a ValueError.
    fn shape<'py>(
        &self,
        py: Python<'py>,
        alpha: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let alpha = self.alpha(Some(alpha))?;
        let s = self.inner.shape(&alpha).map_err(model_error)?;
        array(
            py,
            s.vertices.as_flattened().to_vec(),
            &[s.vertices.len(), 3],
        )
    }

    /// K seeded coefficients ``αᵢ = sᵢ·zᵢ``, z standard normal from ChaCha8 seeded with
    /// ``seed``. ``spread``: ``None`` for the model's plausible spread (1/√50 for the
    /// release, σ for models built by cafm), ``"sigma"`` for σ, or a number s for every
    /// component.
    #[pyo3(signature = (seed, spread=None))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
        spread: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let spread = match spread {
            None => self.inner.plausible_spread(),
            Some(s) => match s.extract::<f64>() {
                Ok(v) if v.is_finite() => Spread::Isotropic(v),
                Ok(v) => {
                    return Err(PyValueError::new_err(format!(
                        "spread must be finite, got {v}"
                    )));
                }
                Err(_) => match s.extract::<String>().as_deref() {
                    Ok("sigma") => Spread::Sigma,
                    _ => {
                        return Err(PyValueError::new_err(format!(
                            "spread must be None, \"sigma\" or a number, got {}",
                            s.repr()?
                        )));
                    }
                },
            },
        };
        let a = self.inner.sample(seed, spread);
        let k = a.len();
        array(py, a, &[k])
    }

    /// Positions of ``scheme``'s landmarks on ``S(α)`` (the mean when ``alpha`` is None),
    /// float64 ``(N, 3)`` in the model frame.
    #[pyo3(signature = (scheme, alpha=None))]
    fn landmarks<'py>(
        &self,
        py: Python<'py>,
        scheme: &str,
        alpha: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let p = self.prepared(scheme)?;
        let alpha = self.alpha(alpha)?;
        let l = self
            .inner
            .landmarks(&p.scheme, &alpha)
            .map_err(model_error)?;
        array(py, l.as_flattened().to_vec(), &[l.len(), 3])
    }

    /// Fits the model to one image's landmarks by minimising eq. 8,
    /// ``Σ wᵢ‖f·Pr·R·Xᵢ(α) + t2d − uᵢ‖² + λ Σ (αⱼ/σⱼ)²``, exactly as
    /// ``cargo xtask fit-dataset`` does.
    ///
    /// ``points``: ``(N, 2)`` pixel positions (origin top-left, y down) of the scheme's N
    /// landmarks, NaN where missing. ``image_height``: H, for the y-up frame ``H − y``; None
    /// flips about 0 (only ``translation``'s y depends on it). ``method``: ``"exact"`` (a
    /// stationary point of eq. 8) or ``"paper"`` (Algorithm 1 as published). ``lam``: λ,
    /// None for the model's own (:attr:`default_lam`). ``weights``: ``(N,)`` wᵢ ≥ 0.
    /// ``iterations``: Algorithm 1 iterations of ``"paper"`` (10; ``"exact"`` starts from one). ``loss``: ``"squared"`` (eq. 8),
    /// ``"huber"``, ``"cauchy"`` or ``"geman-mcclure"`` (robust, on each landmark's residual
    /// distance, with ``loss_scale`` pixels, default 3, 5 for ``"geman-mcclure"``;
    /// ``"exact"`` only), as ``--loss``/``--loss-scale``.
    ///
    /// Raises ValueError for a wrong shape or dtype, too few landmarks (fewer than 4
    /// present) or bad options, with the reason.
    #[pyo3(signature = (points, scheme="cafm13", method="exact", lam=None, weights=None, image_height=None, iterations=None, loss="squared", loss_scale=None))]
    #[allow(
        clippy::too_many_arguments,
        reason = "the keyword arguments of the Python call"
    )]
    fn fit(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        scheme: &str,
        method: &str,
        lam: Option<f64>,
        weights: Option<&Bound<'_, PyAny>>,
        image_height: Option<f64>,
        iterations: Option<usize>,
        loss: &str,
        loss_scale: Option<f64>,
    ) -> PyResult<Fit> {
        let p = self.prepared(scheme)?;
        let options = fit_options(
            &self.inner,
            method,
            lam,
            iterations,
            parse_loss(loss, loss_scale)?,
        )?;
        let frame = frame(image_height)?;
        let a = floats(points, "points")?;
        check_points(&p, &a, false)?;
        let w = weights_of(&p, weights, None)?;
        let l = landmarks(&p, &a.data, w.as_ref().map(|w| w.data.as_slice()), frame);
        let result = py
            .detach(|| fit_one(&p.fitter, &l, &options))
            .map_err(fit_error)?;
        Ok(Fit::new(self.inner.clone(), p, l, result, frame))
    }

    /// Fits many images at once: ``points`` is ``(rows, N, 2)`` in pixels (NaN = missing),
    /// ``image_height`` None, one number, or ``(rows,)`` (NaN = unknown), ``weights``
    /// ``(N,)`` or ``(rows, N)``; the other options are :meth:`fit`'s. Rows are fitted in
    /// parallel (``threads`` workers, default every core) with the GIL released, eight rows
    /// at a time in SIMD lanes; each row gives the same bits as :meth:`fit`.
    ///
    /// Returns a :class:`BatchFit` of arrays with one row per input row; a row that cannot
    /// be fitted is NaN, ``ok[row]`` is False and ``reasons[row]`` says why.
    #[pyo3(signature = (points, scheme="cafm13", method="exact", lam=None, weights=None, image_height=None, iterations=None, threads=None, loss="squared", loss_scale=None))]
    #[allow(
        clippy::too_many_arguments,
        reason = "the keyword arguments of the Python call"
    )]
    fn fit_batch(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        scheme: &str,
        method: &str,
        lam: Option<f64>,
        weights: Option<&Bound<'_, PyAny>>,
        image_height: Option<&Bound<'_, PyAny>>,
        iterations: Option<usize>,
        threads: Option<usize>,
        loss: &str,
        loss_scale: Option<f64>,
    ) -> PyResult<BatchFit> {
        let p = self.prepared(scheme)?;
        let options = fit_options(
            &self.inner,
            method,
            lam,
            iterations,
            parse_loss(loss, loss_scale)?,
        )?;
        let a = floats(points, "points")?;
        check_points(&p, &a, true)?;
        let rows = a.shape[0];
        let w = weights_of(&p, weights, Some(rows))?;
        let heights = heights_of(image_height, rows)?;
        let pool = match threads {
            Some(t) => Some(worker_pool(t)?),
            None => None,
        };
        let n = p.scheme.len();
        let mut columns = BatchColumns::new(rows, self.inner.component_count(), n);
        let input = BatchInput {
            points: a.data.as_slice(),
            weights: w.as_ref().map(|w| (w.shape.len(), w.data.as_slice())),
            heights: heights.as_slice(),
            n,
        };
        let fit = |columns: &mut BatchColumns| fit_rows(&p.fitter, &options, &input, columns);
        py.detach(|| match &pool {
            Some(pool) => pool.install(|| fit(&mut columns)),
            None => fit(&mut columns),
        });
        columns.into_batch(py)
    }

    /// Fits one shape to several photos of the same face (eq. 8 summed over the images,
    /// λ once): one α and a camera per image, by ``"exact"`` with the squared loss.
    /// ``points`` is ``(images, N, 2)`` pixels (NaN = missing), ``image_height`` None, one
    /// number or ``(images,)``, ``weights`` ``(N,)`` or ``(images, N)``. A group of one is
    /// exactly :meth:`fit`. Raises ValueError as :meth:`fit` does, naming the image.
    #[pyo3(signature = (points, scheme="cafm13", lam=None, weights=None, image_height=None, iterations=None))]
    #[allow(
        clippy::too_many_arguments,
        reason = "the keyword arguments of the Python call"
    )]
    fn fit_group(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        scheme: &str,
        lam: Option<f64>,
        weights: Option<&Bound<'_, PyAny>>,
        image_height: Option<&Bound<'_, PyAny>>,
        iterations: Option<usize>,
    ) -> PyResult<GroupFit> {
        let p = self.prepared(scheme)?;
        let options = fit_options(&self.inner, "exact", lam, iterations, Loss::Squared)?;
        let a = floats(points, "points")?;
        check_points(&p, &a, true)?;
        let images = a.shape[0];
        let w = weights_of(&p, weights, Some(images))?;
        let heights = heights_of(image_height, images)?;
        let n = p.scheme.len();
        let sets: Vec<Landmarks> = (0..images)
            .map(|r| {
                let weights = w.as_ref().map(|w| match w.shape.len() {
                    1 => w.data.as_slice(),
                    _ => &w.data[r * n..(r + 1) * n],
                });
                let frame = ImageFrame { height: heights[r] };
                landmarks(&p, &a.data[r * 2 * n..(r + 1) * 2 * n], weights, frame)
            })
            .collect();
        let group = py
            .detach(|| p.fitter.fit_group_with(&sets, &options))
            .map_err(fit_error)?;
        GroupFit::new(py, &self.inner, &p, sets, &heights, group)
    }

    fn __repr__(&self) -> String {
        let m = &*self.inner;
        format!(
            "<cafm.Model {} vertices, {} components, schemes {}: {}>",
            m.vertex_count(),
            m.component_count(),
            scheme_names(m).join(", "),
            m.provenance().description
        )
    }
}
