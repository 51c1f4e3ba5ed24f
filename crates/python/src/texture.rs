//! `Model.uv` and `Fit.texture`: the model's UV atlas, made once per model object, and
//! textures of fitted photos in it (`cafm::uv`, `cafm::texture`).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use cafm::camera::WeakPerspective;
use cafm::mesh::TriMesh;
use cafm::model::MorphableModel;
use cafm::render::{Image, Photo};
use cafm::texture::{Accumulator, Layout, PhotoView};
use cafm::uv::UvAtlas;
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::convert::array;

/// A model's atlas (computed on first use) and its layouts per texture size, shared by the
/// `Model` object and every `Fit` made with it.
#[derive(Default)]
pub struct TextureCache {
    atlas: OnceLock<Result<Arc<UvAtlas>, String>>,
    layouts: Mutex<HashMap<u32, Arc<Layout>>>,
}

impl TextureCache {
    /// The model's atlas, unwrapped from its mean shape the first time.
    pub fn atlas(&self, model: &MorphableModel) -> PyResult<Arc<UvAtlas>> {
        self.atlas
            .get_or_init(|| {
                UvAtlas::unwrap(&TriMesh {
                    positions: model.mean().to_vec(),
                    triangles: model.triangles().to_vec(),
                })
                .map(Arc::new)
                .map_err(|e| e.to_string())
            })
            .clone()
            .map_err(PyValueError::new_err)
    }

    /// The atlas prepared at `size × size` texels, the first time for each size.
    pub fn layout(&self, model: &MorphableModel, size: u32) -> PyResult<Arc<Layout>> {
        let atlas = self.atlas(model)?;
        let mut layouts = self
            .layouts
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(l) = layouts.get(&size) {
            return Ok(l.clone());
        }
        let layout = Arc::new(
            Layout::new(&atlas, model.mean(), size)
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
        );
        layouts.insert(size, layout.clone());
        Ok(layout)
    }
}

/// A photo given to `Fit.texture`: a path to a JPEG or PNG (decoded as `fit-dataset`
/// decodes it; what the decoding converted comes back as notes), or an `(H, W, 3)` /
/// `(H, W, 4)` uint8 array (RGB, alpha dropped).
pub fn read_photo(photo: &Bound<'_, PyAny>) -> PyResult<(Image, Vec<String>)> {
    if let Ok(arr) = photo.cast::<PyArrayDyn<u8>>() {
        let ro = arr
            .try_readonly()
            .map_err(|e| PyValueError::new_err(format!("photo: cannot read the array: {e}")))?;
        let shape = ro.shape().to_vec();
        let [h, w, c] = shape[..] else {
            return Err(shape_error(&shape));
        };
        if !(c == 3 || c == 4) {
            return Err(shape_error(&shape));
        }
        let view = ro.as_array();
        let bytes: Vec<u8> = match view.as_slice() {
            Some(s) => s.to_vec(),
            None => view.iter().copied().collect(),
        };
        let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
            return Err(shape_error(&shape));
        };
        let image = Image::from_raw(w32, h32, c, &bytes)
            .map_err(|e| PyValueError::new_err(format!("photo: {e}")))?
            .ok_or_else(|| shape_error(&shape))?;
        return Ok((image, Vec::new()));
    }
    if photo.hasattr("dtype")? {
        let dtype = photo.getattr("dtype")?.str()?.to_string();
        return Err(PyValueError::new_err(format!(
            "photo: expected a uint8 array (H, W, 3) or (H, W, 4), got dtype {dtype}"
        )));
    }
    let path: PathBuf = photo.extract().map_err(|_| {
        PyValueError::new_err("photo: expected a path or a uint8 array (H, W, 3) or (H, W, 4)")
    })?;
    let bytes = std::fs::read(&path).map_err(|e| {
        let message = format!("photo {}: {e}", path.display());
        match e.kind() {
            std::io::ErrorKind::NotFound => pyo3::exceptions::PyFileNotFoundError::new_err(message),
            _ => PyOSError::new_err(message),
        }
    })?;
    let decoded = Photo::decode(&bytes)
        .map_err(|e| PyValueError::new_err(format!("photo {}: {e}", path.display())))?;
    let notes = decoded.notes.iter().map(|n| n.describe()).collect();
    Ok((decoded.image, notes))
}

fn shape_error(shape: &[usize]) -> PyErr {
    PyValueError::new_err(format!(
        "photo: expected shape (H, W, 3) or (H, W, 4), got {}",
        crate::convert::shape_text(shape)
    ))
}

/// One photo's texture in `layout`: `camera` in the photo's y-up frame (`y = H − y_pixel`,
/// H the photo's height), as RGBA bytes, row-major.
pub fn extract(
    layout: &Layout,
    shape: &[[f64; 3]],
    camera: &WeakPerspective,
    photo: &Image,
) -> PyResult<Vec<u8>> {
    let mut acc = Accumulator::new(layout);
    acc.add(
        layout,
        &PhotoView {
            shape,
            camera,
            photo,
        },
    )
    .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let texture = acc
        .finish(layout)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(texture.image.pixels().as_flattened().to_vec())
}

/// A model's UV atlas (``Model.uv``): every atlas vertex a copy of one model vertex with one
/// texture coordinate; the triangles are the model's (same count, order and corner order)
/// over atlas vertices. Seam vertices have one copy per chart that holds them; this is how
/// ``fit_dataset``'s textured GLB and OBJ meshes are split.
///
/// Texture coordinates ``uv = (u, v)`` are in ``[0, 1]``, ``(0, 0)`` the top-left corner of
/// the texture image, ``v`` down (glTF's ``TEXCOORD_0``; OBJ's ``vt`` is ``(u, 1 − v)``).
/// Texel ``(row, col)`` of a size-S texture covers ``u ∈ [col/S, (col+1)/S]``,
/// ``v ∈ [row/S, (row+1)/S]``.
#[pyclass(frozen, module = "cafm", name = "UvAtlas")]
pub struct UvLayout {
    atlas: Arc<UvAtlas>,
}

impl UvLayout {
    pub(crate) fn new(atlas: Arc<UvAtlas>) -> Self {
        Self { atlas }
    }
}

#[pymethods]
impl UvLayout {
    /// Texture coordinates per atlas vertex, (A, 2) float64.
    #[getter]
    fn uv<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let data = self
            .atlas
            .uv
            .as_flattened()
            .iter()
            .map(|&c| f64::from(c))
            .collect();
        array(py, data, &[self.atlas.uv.len(), 2])
    }

    /// The model vertex each atlas vertex copies, (A,) int64: ``positions[source]`` splits
    /// any per-vertex array.
    #[getter]
    fn source<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
        let data = self.atlas.source.iter().map(|&s| i64::from(s)).collect();
        array(py, data, &[self.atlas.source.len()])
    }

    /// The model's triangles over atlas vertices, (m, 3) int64.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
        let t = &self.atlas.triangles;
        let data = t.as_flattened().iter().map(|&i| i64::from(i)).collect();
        array(py, data, &[t.len(), 3])
    }

    /// Texture coordinates per triangle corner, (m, 3, 2) float64 (``uv[triangles]``):
    /// for writers that keep the model's vertices and give each corner its own UV.
    #[getter]
    fn corner_uv<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let t = &self.atlas.triangles;
        let data = t
            .iter()
            .flatten()
            .flat_map(|&i| self.atlas.uv[i as usize].map(f64::from))
            .collect();
        array(py, data, &[t.len(), 3, 2])
    }

    /// The chart of each atlas vertex, (A,) int64.
    #[getter]
    fn chart<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
        let data = self.atlas.chart.iter().map(|&c| i64::from(c)).collect();
        array(py, data, &[self.atlas.chart.len()])
    }

    /// How many charts.
    #[getter]
    fn chart_count(&self) -> u32 {
        self.atlas.chart_count
    }

    fn __repr__(&self) -> String {
        format!(
            "UvAtlas({} atlas vertices, {} triangles, {} charts)",
            self.atlas.source.len(),
            self.atlas.triangles.len(),
            self.atlas.chart_count
        )
    }
}
