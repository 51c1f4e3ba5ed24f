//! `cafm.GroupFit`: one shape fitted to several images of the same face.

use std::sync::Arc;

use cafm::camera::ImageFrame;
use cafm::fit::{Convergence, GroupFit as LibGroupFit, Landmarks};
use cafm::model::MorphableModel;
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::convert::{array, fit_error};
use crate::fit::Fit;
use crate::posterior::{GroupPosterior, parse_noise};
use crate::prepared::Prepared;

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
