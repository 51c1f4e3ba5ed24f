//! Strict `.npy` reading: the release files must be exactly what the README says, and
//! every deviation is reported with the file, the expectation and the finding.

use std::path::{Path, PathBuf};

use npyz::{DType, NpyFile, Order};

use crate::ModelError;

/// One `.npy` array read into memory, with the raw file bytes kept for hashing.
pub(crate) struct NpyArray<T> {
    /// The shape as written in the header.
    pub shape: Vec<u64>,
    /// Elements in C order.
    pub data: Vec<T>,
    /// The whole file, for the provenance hash.
    pub bytes: Vec<u8>,
}

fn npy_err(path: &Path, message: impl Into<String>) -> ModelError {
    ModelError::Npy {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads the header and returns it with the data bytes after it, checking the dtype
/// against `allowed`, the order (C, or Fortran for at most 2-D), and that the data is
/// exactly as long as the header promises (no truncation, no tail).
fn open<'a>(
    path: &Path,
    bytes: &'a [u8],
    allowed: &[&str],
) -> Result<(NpyFile<&'a [u8]>, String), ModelError> {
    let npy = NpyFile::new(bytes).map_err(|e| {
        npy_err(
            path,
            format!("not a valid .npy file (bad or truncated header: {e})"),
        )
    })?;
    let descr = match npy.dtype() {
        DType::Plain(ts) => ts.to_string(),
        other => {
            return Err(npy_err(
                path,
                format!(
                    "expected dtype {}, found {}",
                    allowed.join(" or "),
                    other.descr()
                ),
            ));
        }
    };
    if !allowed.contains(&descr.as_str()) {
        return Err(npy_err(
            path,
            format!("expected dtype {}, found {descr}", allowed.join(" or ")),
        ));
    }
    // Fortran order only matters when two or more axes are longer than 1; the release's
    // own mesh.npy is Fortran order (2484, 3), so 2-D Fortran arrays are transposed on
    // read rather than rejected.
    if npy.order() == Order::Fortran
        && npy.shape().len() > 2
        && npy.shape().iter().filter(|&&d| d > 1).count() > 1
    {
        return Err(npy_err(
            path,
            format!(
                "expected C order (or Fortran order in at most 2 dimensions), found Fortran \
                 order for shape {:?}",
                npy.shape()
            ),
        ));
    }
    // Every accepted dtype string is `<` + kind + byte size.
    let item: u64 = descr[2..].parse().unwrap_or(8);
    let expected = npy
        .len()
        .checked_mul(item)
        .ok_or_else(|| npy_err(path, format!("shape {:?} is too large", npy.shape())))?;
    let header = npy.header().clone();
    let data = npy.into_inner();
    let found = data.len() as u64;
    if found < expected {
        return Err(npy_err(
            path,
            format!(
                "truncated: shape {:?} of {descr} needs {expected} data bytes, found {found}",
                header.shape()
            ),
        ));
    }
    if found > expected {
        return Err(npy_err(
            path,
            format!(
                "{} trailing bytes after the {expected} data bytes of shape {:?}",
                found - expected,
                header.shape()
            ),
        ));
    }
    Ok((NpyFile::with_header(header, data), descr))
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, ModelError> {
    std::fs::read(path).map_err(|e| ModelError::io(path, e))
}

/// Reads a little-endian float64 array.
pub(crate) fn read_f64(path: &Path) -> Result<NpyArray<f64>, ModelError> {
    let bytes = read_bytes(path)?;
    let (npy, _) = open(path, &bytes, &["<f8"])?;
    let shape = npy.shape().to_vec();
    let order = npy.order();
    let data = npy
        .into_vec::<f64>()
        .map_err(|e| npy_err(path, format!("cannot decode float64 data: {e}")))?;
    let data = to_c_order(data, &shape, order);
    Ok(NpyArray { shape, data, bytes })
}

/// Reads a little-endian int32 or int64 array as i64.
pub(crate) fn read_int(path: &Path) -> Result<NpyArray<i64>, ModelError> {
    let bytes = read_bytes(path)?;
    let (npy, descr) = open(path, &bytes, &["<i4", "<i8"])?;
    let shape = npy.shape().to_vec();
    let order = npy.order();
    let data = if descr == "<i4" {
        npy.into_vec::<i32>()
            .map(|v| v.into_iter().map(i64::from).collect())
    } else {
        npy.into_vec::<i64>()
    }
    .map_err(|e| npy_err(path, format!("cannot decode integer data: {e}")))?;
    let data = to_c_order(data, &shape, order);
    Ok(NpyArray { shape, data, bytes })
}

/// Reorders a 2-D Fortran-order array to C order (row-major); other arrays are returned
/// as they are (`open` only lets Fortran order through where it is 2-D or trivial).
fn to_c_order<T: Copy>(data: Vec<T>, shape: &[u64], order: Order) -> Vec<T> {
    match (order, shape) {
        (Order::Fortran, &[rows, cols]) if rows > 1 && cols > 1 => {
            let (rows, cols) = (rows as usize, cols as usize);
            let mut out = Vec::with_capacity(data.len());
            for r in 0..rows {
                for c in 0..cols {
                    out.push(data[c * rows + r]);
                }
            }
            out
        }
        _ => data,
    }
}

/// First non-finite element, as the typed error naming `path`.
pub(crate) fn check_finite(path: &Path, values: &[f64]) -> Result<(), ModelError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ModelError::NotFinite {
            path: PathBuf::from(path),
            index,
        }),
        None => Ok(()),
    }
}
