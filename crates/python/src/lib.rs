//! Python bindings of cafm: the Python module `cafm`, built by maturin
//! (`pip install ./crates/python`).
//!
//! Thin over the facade crate `cafm`: every call converts numpy arrays to the library's
//! types, calls one library function and converts back; no fitting or file logic lives
//! here. Pixels go in and out as in `cargo xtask fit-dataset` (origin top-left, y down;
//! the y-up frame is `H − y`, see `cafm::camera::ImageFrame`). Rust errors become
//! `ValueError` (bad input) or `OSError` (files) with the Rust message. The doc comments
//! below are the Python docstrings; `cafm.pyi` holds the type stubs.

mod batch;
mod convert;
mod dataset;
mod fit;
mod group;
mod model;
mod options;
mod points;
mod posterior;
mod prepared;
mod texture;
mod view;
mod workers;

use pyo3::prelude::*;

/// CAFM, a 3D morphable model of cat-like animal faces: load the model, make shapes, fit 2D
/// landmarks (eq. 8 of the paper), export meshes. Arrays are numpy float64.
#[pymodule]
#[pyo3(name = "cafm")]
fn cafm_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::Model>()?;
    m.add_class::<fit::Fit>()?;
    m.add_class::<batch::BatchFit>()?;
    m.add_class::<group::GroupFit>()?;
    m.add_class::<posterior::Posterior>()?;
    m.add_class::<posterior::GroupPosterior>()?;
    m.add_class::<texture::UvLayout>()?;
    m.add_function(wrap_pyfunction!(dataset::fit_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::read_landmarks, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::write_mesh, m)?)?;
    view::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
