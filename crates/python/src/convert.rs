//! The boundary: Python objects to Rust values and back, Rust errors to Python exceptions.

use cafm::dataset::DatasetError;
use cafm::fit::FitError;
use cafm::mesh::MeshError;
use cafm::model::ModelError;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyString;

/// A dense array read from Python: its shape and its values in C order.
pub struct Array<T> {
    /// The shape.
    pub shape: Vec<usize>,
    /// The values, row-major.
    pub data: Vec<T>,
}

impl<T> Array<T> {
    /// `(2, 3)` as text, for messages.
    pub fn shape_text(&self) -> String {
        shape_text(&self.shape)
    }
}

/// `(2, 3)` / `(5,)` as numpy prints shapes.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `numpy.asarray(obj)`, with a ValueError naming the argument when numpy cannot make an
/// array of it, and its dtype kind (`"f"`, `"i"`, `"u"`, `"b"`, `"U"`, `"O"`, …).
fn asarray<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<(Bound<'py, PyAny>, String)> {
    // Looked up once: `import numpy` on every call costs about a microsecond.
    static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    let py = obj.py();
    let arr = ASARRAY
        .import(py, "numpy", "asarray")?
        .call1((obj,))
        .map_err(|e| PyValueError::new_err(format!("{what}: not an array: {e}")))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    Ok((arr, kind))
}

fn dtype_name(arr: &Bound<'_, PyAny>) -> String {
    arr.getattr("dtype")
        .and_then(|d| d.str())
        .map(|s: Bound<'_, PyString>| s.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Any array-like of real numbers (floats, integers) as float64 values; strings, objects,
/// booleans and complex numbers are a ValueError naming the argument and the dtype.
pub fn floats(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Array<f64>> {
    // The common case, a float64 ndarray, is read directly: no `asarray`, no `astype` copy.
    if let Ok(arr) = obj.cast::<PyArrayDyn<f64>>() {
        return float64_array(arr, what);
    }
    let (arr, kind) = asarray(obj, what)?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyValueError::new_err(format!(
            "{what}: expected real numbers, got an array of dtype {}",
            dtype_name(&arr)
        )));
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    float64_array(&arr.cast_into::<PyArrayDyn<f64>>()?, what)
}

/// The shape and values of a float64 ndarray (any strides), under a shared borrow; an array
/// Rust code holds mutably borrowed is a ValueError.
fn float64_array(arr: &Bound<'_, PyArrayDyn<f64>>, what: &str) -> PyResult<Array<f64>> {
    let ro = arr
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{what}: cannot read the array: {e}")))?;
    // ndarray's `as_slice` is `Some` only for C order; numpy's would also accept Fortran
    // order, whose memory order is not the row-major order wanted here.
    let view = ro.as_array();
    let data = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    Ok(Array {
        shape: ro.shape().to_vec(),
        data,
    })
}

/// An array-like of integers as i64 values; floats (which numpy would truncate silently)
/// are a ValueError naming the argument.
pub fn integers(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Array<i64>> {
    let (arr, kind) = asarray(obj, what)?;
    let empty = arr
        .getattr("size")
        .and_then(|s| s.extract::<usize>())
        .is_ok_and(|s| s == 0);
    // An empty list comes out as float64; it holds no non-integer value.
    if !(matches!(kind.as_str(), "i" | "u") || empty && kind == "f") {
        return Err(PyValueError::new_err(format!(
            "{what}: expected integers, got an array of dtype {}",
            dtype_name(&arr)
        )));
    }
    let arr = arr.call_method1("astype", ("int64",))?;
    let arr = arr.cast_into::<PyArrayDyn<i64>>()?;
    let ro = arr.readonly();
    Ok(Array {
        shape: ro.shape().to_vec(),
        data: ro.as_array().iter().copied().collect(),
    })
}

/// A new numpy array of `shape` holding `data` (row-major).
pub fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    PyArray1::from_vec(py, data).reshape(shape)
}

/// A point `[x, y]` (a chunk of two values of an `(N, 2)` array), NaN where missing, as a
/// Rust point (`None` where either is NaN, or when `p` is not two values).
pub fn point_from(p: &[f64]) -> Option<[f64; 2]> {
    match *p {
        [x, y] if !(x.is_nan() || y.is_nan()) => Some([x, y]),
        _ => None,
    }
}

fn io_error(message: String, source: &std::io::Error) -> PyErr {
    match source.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// Reading or writing failed: OSError (FileNotFoundError, PermissionError); a file whose
/// content is wrong, or bad values: ValueError. Always with the Rust message, which names
/// the file, row and field.
pub fn model_error(e: ModelError) -> PyErr {
    let message = e.to_string();
    match &e {
        ModelError::Io { source, .. } => io_error(message, source),
        _ => PyValueError::new_err(message),
    }
}

/// See [`model_error`].
pub fn fit_error(e: FitError) -> PyErr {
    match e {
        FitError::Model(m) => model_error(m),
        e => PyValueError::new_err(e.to_string()),
    }
}

/// See [`model_error`].
pub fn mesh_error(e: MeshError) -> PyErr {
    let message = e.to_string();
    match &e {
        MeshError::Io { source, .. } => io_error(message, source),
        _ => PyValueError::new_err(message),
    }
}

/// See [`model_error`].
pub fn dataset_error(e: DatasetError) -> PyErr {
    let message = e.to_string();
    match e {
        DatasetError::Io { source, .. } => io_error(message, &source),
        DatasetError::Model(m) => model_error(m),
        DatasetError::Fit(f) => fit_error(f),
        DatasetError::Mesh(m) => mesh_error(m),
        _ => PyValueError::new_err(message),
    }
}
