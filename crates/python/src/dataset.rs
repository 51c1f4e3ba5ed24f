//! Module functions: whole datasets (`fit_dataset`), landmark files (`read_landmarks`) and
//! meshes (`write_mesh`).

use std::path::PathBuf;

use cafm::dataset::{InputFormat, LandmarkInput, Outputs, RunOptions, SchemeChoice};
use cafm::mesh::{MeshFormat, TriMesh};
use cafm::model::{LandmarkScheme, MorphableModel};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{array, dataset_error, floats, integers, mesh_error, model_error};
use crate::model::Model;
use crate::options::{fit_options, parse_loss, parse_loss_scale};

/// `cargo xtask fit-dataset` from Python: fits every row of a landmark input (a ``cafm15``
/// CSV, a folder of CAT ``*.jpg.cat`` files, or cafm's CSV) with ``model`` (a
/// :class:`Model` or a path) and writes ``params.csv``, ``summary.json`` and the chosen
/// ``outputs`` in ``out``, each under a temporary name renamed when complete. Returns the
/// summary (``summary.json``) as a dict; failed rows are in ``summary["failures"]``.
///
/// Options are the CLI's: ``format`` (``"cafm15"``, ``"cat9"``, ``"csv"``; None detects),
/// ``scheme`` (a model scheme name or a ``.json``/``.toml`` file; None: the format's),
/// ``method``, ``lam`` (None: the model's own λ), ``iterations``, ``threads`` (None: every
/// core), ``outputs`` (comma list of ``params``, ``projected``, ``landmarks``, ``cafm``,
/// ``uncertainty``, ``meshes-obj|ply|glb``, ``overlays``, ``texture``), ``texture_size``
/// (texels, 512 to 8192, default 1024), ``loss`` (``"squared"``,
/// ``"huber"``, ``"cauchy"``, ``"geman-mcclure"``) and ``loss_scale`` (pixels, default 3, 5
/// for ``"geman-mcclure"``, or ``"auto"``: a first pass of plain fits, the noise σ̂ from
/// their residuals and the scale 3σ̂ (5σ̂ for ``"geman-mcclure"``), recorded in
/// ``summary["options"]["loss_scale"]`` and ``summary["noise_estimate"]``; a dataset too
/// small to estimate from raises ValueError), ``check_swaps`` (refit each row with its
/// mirror pairs swapped; flagged rows in ``swaps.csv`` and ``summary["swap_flags"]``),
/// ``overlay_format`` (``"png"`` or ``"jpeg"`` for overlays drawn on photos), ``image_height``
/// (fallback H) and ``images`` (the photo folder of ``overlays`` for csv/cafm15 input,
/// joined with the image column; cat9 photos are found beside their ``.jpg.cat`` files) and
/// ``group_by`` (a csv column: rows sharing its value get one shape and a camera each, as
/// ``--group-by``; params gains a ``group`` column and the summary ``groups``).
/// The GIL is released while it runs. Raises OSError for unreadable or unwritable files and
/// ValueError for bad headers or options; nothing is written then.
#[pyfunction]
#[pyo3(signature = (model, landmarks, out, *, format=None, scheme=None, method="exact", lam=None, iterations=None, threads=None, outputs="params,cafm", image_height=None, loss="squared", loss_scale=None, images=None, group_by=None, texture_size=1024, check_swaps=false, overlay_format="png"))]
#[allow(
    clippy::too_many_arguments,
    reason = "the CLI's options as keyword arguments"
)]
pub fn fit_dataset<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    landmarks: PathBuf,
    out: PathBuf,
    format: Option<&str>,
    scheme: Option<&str>,
    method: &str,
    lam: Option<f64>,
    iterations: Option<usize>,
    threads: Option<usize>,
    outputs: &str,
    image_height: Option<f64>,
    loss: &str,
    loss_scale: Option<&Bound<'py, PyAny>>,
    images: Option<PathBuf>,
    group_by: Option<String>,
    texture_size: u32,
    check_swaps: bool,
    overlay_format: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let (loss_scale, auto_loss_scale) = parse_loss_scale(loss_scale)?;
    let owned;
    let model: &MorphableModel = match model.cast::<Model>() {
        Ok(m) => {
            owned = m.get().inner.clone();
            &owned
        }
        Err(_) => {
            let path: PathBuf = model.extract().map_err(|_| {
                PyValueError::new_err("model must be a cafm.Model or a path to one")
            })?;
            owned = std::sync::Arc::new(
                py.detach(|| MorphableModel::load(&path))
                    .map_err(model_error)?,
            );
            &owned
        }
    };
    let options = RunOptions {
        landmarks,
        format: format
            .map(str::parse::<InputFormat>)
            .transpose()
            .map_err(dataset_error)?,
        scheme: scheme.map_or(SchemeChoice::Default, SchemeChoice::parse),
        out,
        fit: fit_options(
            model,
            method,
            lam,
            iterations,
            parse_loss(loss, loss_scale)?,
        )?,
        threads,
        outputs: outputs.parse::<Outputs>().map_err(dataset_error)?,
        image_height,
        images,
        group_by,
        texture_size,
        auto_loss_scale,
        check_swaps,
        overlay_format: overlay_format.parse().map_err(dataset_error)?,
    };
    let summary = py
        .detach(|| cafm::dataset::run(model, options, &mut |_| {}))
        .map_err(dataset_error)?;
    let json = serde_json::to_string(&summary)
        .map_err(|e| PyValueError::new_err(format!("cannot encode the summary: {e}")))?;
    py.import("json")?.call_method1("loads", (json,))
}

/// Reads a landmark input without fitting: returns ``(images, points, image_heights)``,
/// the image names (list of str), float64 ``(rows, N, 2)`` pixel points (NaN = missing;
/// a row that cannot be read is all NaN) and float64 ``(rows,)`` heights (NaN = unknown).
/// ``format`` and ``scheme`` are as for :func:`fit_dataset` (``cafm13``/``cat9`` built in);
/// ``image_height`` is the fallback H. The GIL is released while it reads, so the input may
/// be a named pipe fed by another Python thread.
#[pyfunction]
#[pyo3(signature = (path, format=None, scheme=None, image_height=None))]
#[allow(clippy::type_complexity, reason = "the Python tuple it returns")]
pub fn read_landmarks<'py>(
    py: Python<'py>,
    path: PathBuf,
    format: Option<&str>,
    scheme: Option<&str>,
    image_height: Option<f64>,
) -> PyResult<(
    Vec<String>,
    Bound<'py, PyArrayDyn<f64>>,
    Bound<'py, PyArrayDyn<f64>>,
)> {
    // Every read (open, detection, header, rows) runs without the GIL: a pipe fed by another
    // Python thread would otherwise block that thread's writes for ever.
    let (names, points, heights, n) = py.detach(|| -> PyResult<_> {
        let builtin = [LandmarkScheme::cafm13(), LandmarkScheme::cat9()];
        // One open input: detection and the header read from a pipe stay in front of the rows.
        let mut input = LandmarkInput::open(&path).map_err(dataset_error)?;
        let format = match format {
            Some(f) => f.parse::<InputFormat>().map_err(dataset_error)?,
            None => input.detect().map_err(dataset_error)?,
        };
        let named = |name: &str| {
            builtin
                .iter()
                .find(|s| s.name == name)
                .cloned()
                .ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "unknown scheme {name:?} (built in: cafm13, cat9; or a .json/.toml file)"
                    ))
                })
        };
        let scheme = match scheme.map(SchemeChoice::parse) {
            Some(SchemeChoice::File(f)) => {
                LandmarkScheme::read(&f, usize::MAX).map_err(model_error)?
            }
            Some(SchemeChoice::Named(n)) => named(&n)?,
            _ => match format.default_scheme() {
                Some(n) => named(n)?,
                None => input
                    .scheme_from_header(&builtin)
                    .map_err(dataset_error)?
                    .clone(),
            },
        };
        let n = scheme.len();
        let reader = input
            .reader(format, &scheme, image_height)
            .map_err(dataset_error)?;
        let (mut names, mut points, mut heights) = (Vec::new(), Vec::new(), Vec::new());
        for row in reader {
            let row = row.map_err(dataset_error)?;
            match &row.points {
                Ok(p) => points.extend(p.iter().flat_map(|q| q.unwrap_or([f64::NAN; 2]))),
                Err(_) => points.extend(std::iter::repeat_n(f64::NAN, 2 * n)),
            }
            heights.push(row.height.unwrap_or(f64::NAN));
            names.push(row.image);
        }
        Ok((names, points, heights, n))
    })?;
    let rows = names.len();
    Ok((
        names,
        array(py, points, &[rows, n, 2])?,
        array(py, heights, &[rows])?,
    ))
}

/// Writes a triangle mesh: ``vertices`` float ``(n, 3)``, ``triangles`` integer ``(m, 3)``
/// (0-based, counter-clockwise). The format follows the extension (``.obj``, ``.ply``
/// binary, ``.glb``); the file is written under a temporary name and renamed when complete.
/// Raises ValueError for bad arrays or an unknown extension, OSError when it cannot write.
#[pyfunction]
pub fn write_mesh(
    py: Python<'_>,
    path: PathBuf,
    vertices: &Bound<'_, PyAny>,
    triangles: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let v = floats(vertices, "vertices")?;
    if !matches!(v.shape.as_slice(), [_, 3]) {
        return Err(PyValueError::new_err(format!(
            "vertices must have shape (n, 3), got {}",
            v.shape_text()
        )));
    }
    let t = integers(triangles, "triangles")?;
    let t_ok = matches!(t.shape.as_slice(), [_, 3]) || t.shape == [0];
    if !t_ok {
        return Err(PyValueError::new_err(format!(
            "triangles must have shape (m, 3), got {}",
            t.shape_text()
        )));
    }
    let triangles = t
        .data
        .chunks_exact(3)
        .enumerate()
        .map(|(i, c)| {
            let idx = |j: usize| {
                u32::try_from(c[j]).map_err(|_| {
                    PyValueError::new_err(format!(
                        "triangles[{i}] = {c:?}: indices must be between 0 and {}",
                        u32::MAX
                    ))
                })
            };
            Ok([idx(0)?, idx(1)?, idx(2)?])
        })
        .collect::<PyResult<Vec<_>>>()?;
    let mesh = TriMesh {
        positions: v.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        triangles,
    };
    let format = MeshFormat::from_path(&path).map_err(mesh_error)?;
    py.detach(|| cafm::mesh::write(&path, &mesh, format))
        .map_err(mesh_error)
}
