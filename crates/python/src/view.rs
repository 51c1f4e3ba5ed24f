//! `cafm.view(out)`: the run viewer of `cargo xtask view`, started from Python (a notebook)
//! on a background thread.

use std::path::PathBuf;
use std::sync::Mutex;

use cafm::view::{Running, ViewError, Viewer};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

/// The viewers started by this process: they serve until the interpreter exits.
static RUNNING: Mutex<Vec<Running>> = Mutex::new(Vec::new());

fn view_error(e: ViewError) -> PyErr {
    let message = e.to_string();
    match e {
        ViewError::NoFolder { .. } | ViewError::NoRun { .. } => {
            PyFileNotFoundError::new_err(message)
        }
        ViewError::Params { .. } => PyValueError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// Serves the fitted run in ``out`` (a ``fit_dataset`` output folder) to the browser, as
/// ``cargo xtask view OUT`` does, on a background thread, and returns its URL
/// (``http://127.0.0.1:PORT/``; ``port=0`` picks a free port). The server follows new runs
/// written into ``out`` and serves until the interpreter exits. ``host`` other than a
/// loopback address makes the run visible on the network. Raises FileNotFoundError when
/// ``out`` holds no run and OSError when the address cannot be listened on.
#[pyfunction]
#[pyo3(signature = (out, *, host="127.0.0.1", port=0))]
pub fn view(out: PathBuf, host: &str, port: u16) -> PyResult<String> {
    let viewer = Viewer::bind(&out, host, port).map_err(view_error)?;
    let running = viewer.spawn();
    let url = running.url().to_string();
    RUNNING
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .push(running);
    Ok(url)
}

/// Adds `view` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(view, m)?)
}
