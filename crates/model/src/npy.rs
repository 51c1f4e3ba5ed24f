//! Strict `.npy` reading: the release files must be exactly what the README says, and
//! every deviation is reported with the file, the expectation and the finding.

use std::path::{Path, PathBuf};

use npyz::{DType, NpyFile, Order};

use crate::ModelError;

/// One `.npy` array read into memory.
pub(crate) struct NpyArray<T> {
    /// The shape as written in the header.
    pub shape: Vec<u64>,
    /// Elements in C order.
    pub data: Vec<T>,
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
    check_header(path, bytes)?;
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

/// The bytes of the regular file `path`. The type is checked first, so a FIFO is never
/// opened (it would block) and a device such as `/dev/zero` never read; the read is
/// capped by the file's size.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, ModelError> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| ModelError::io(path, e))?;
    if !meta.is_file() {
        return Err(npy_err(
            path,
            "not a regular file (a folder, FIFO or device); model files are read from \
             regular files only",
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| ModelError::io(path, e))?;
    let len = file.metadata().map_err(|e| ModelError::io(path, e))?.len();
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(len)
        .read_to_end(&mut bytes)
        .map_err(|e| ModelError::io(path, e))?;
    Ok(bytes)
}

/// Nesting of brackets deeper than this in a header is refused: a real `.npy` header
/// nests at most a few levels, and npyz's recursive literal parser would overflow the
/// stack on a forged one.
const MAX_HEADER_DEPTH: usize = 16;

/// Checks a `.npy` header before npyz parses it: the header fits in the file, its
/// brackets nest at most [`MAX_HEADER_DEPTH`] deep, and its one `'shape'` is a tuple of
/// integers whose product (computed with overflow checks, which npyz does not do) is at
/// most the number of data bytes present. A file that does not start like a `.npy` is
/// left to npyz, which rejects it.
fn check_header(path: &Path, bytes: &[u8]) -> Result<(), ModelError> {
    let err = |m: String| npy_err(path, format!("not a valid .npy file: {m}"));
    if bytes.len() < 10 || !bytes.starts_with(b"\x93NUMPY") {
        return Ok(());
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => {
            let l = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(l).unwrap_or(usize::MAX), 12)
        }
        _ => return Ok(()),
    };
    let end = start
        .checked_add(len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| {
            err(format!(
                "the header announces {len} bytes, the file has {} after the preamble",
                bytes.len() - start
            ))
        })?;
    let text = &bytes[start..end];
    let data = (bytes.len() - end) as u64;
    let shape = header_shape(text).map_err(err)?;
    let mut product: u64 = 1;
    for &d in &shape {
        product = product
            .checked_mul(d)
            .ok_or_else(|| err(format!("shape {shape:?} overflows 64 bits")))?;
    }
    if product > data {
        return Err(npy_err(
            path,
            format!(
                "truncated: shape {shape:?} has {product} elements, but only {data} data \
                 bytes follow the header"
            ),
        ));
    }
    Ok(())
}

/// The `'shape'` entry of a header dict (`{'descr': '<f8', 'fortran_order': False,
/// 'shape': (3, 4), }`), scanning the Python literal without recursion.
fn header_shape(text: &[u8]) -> Result<Vec<u64>, String> {
    let mut depth = 0usize;
    let mut i = 0;
    let mut shape = None;
    while i < text.len() {
        match text[i] {
            q @ (b'\'' | b'"') => {
                // A string literal; `\` escapes the next byte.
                let begin = i + 1;
                i += 1;
                while i < text.len() && text[i] != q {
                    i += if text[i] == b'\\' { 2 } else { 1 };
                }
                if i >= text.len() {
                    return Err("unterminated string in the header".into());
                }
                let key = &text[begin..i];
                i += 1;
                if depth == 1 && key == b"shape" {
                    let rest = skip_ws(text, i);
                    if text.get(rest) == Some(&b':') {
                        if shape.is_some() {
                            return Err("the header names 'shape' twice".into());
                        }
                        let (dims, next) = parse_dims(text, skip_ws(text, rest + 1))?;
                        shape = Some(dims);
                        i = next;
                    }
                }
                continue;
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_HEADER_DEPTH {
                    return Err(format!(
                        "the header nests brackets more than {MAX_HEADER_DEPTH} deep"
                    ));
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    shape.ok_or_else(|| "the header has no 'shape'".to_string())
}

fn skip_ws(text: &[u8], mut i: usize) -> usize {
    while text.get(i).is_some_and(u8::is_ascii_whitespace) {
        i += 1;
    }
    i
}

/// `(d0, d1, …)` or `[d0, …]` of non-negative decimal integers, and the index after it.
fn parse_dims(text: &[u8], i: usize) -> Result<(Vec<u64>, usize), String> {
    let close = match text.get(i) {
        Some(b'(') => b')',
        Some(b'[') => b']',
        _ => return Err("the header's shape is not a tuple".into()),
    };
    let end = text[i..]
        .iter()
        .position(|&b| b == close)
        .map(|p| i + p)
        .ok_or("the header's shape is not closed")?;
    let inner =
        std::str::from_utf8(&text[i + 1..end]).map_err(|_| "the header's shape is not text")?;
    let mut dims = Vec::new();
    let parts: Vec<&str> = inner.split(',').map(str::trim).collect();
    for (k, part) in parts.iter().enumerate() {
        if part.is_empty() && k + 1 == parts.len() {
            break; // `(3,)` and `()`
        }
        let d: u64 = part
            .parse()
            .ok()
            .filter(|_| part.bytes().all(|b| b.is_ascii_digit()))
            .ok_or_else(|| format!("the header's shape has a non-integer entry {part:?}"))?;
        dims.push(d);
    }
    Ok((dims, end + 1))
}

/// Decodes a little-endian float64 `.npy` held in memory (`path` names it in errors).
pub(crate) fn parse_f64(path: &Path, bytes: &[u8]) -> Result<NpyArray<f64>, ModelError> {
    let (npy, _) = open(path, bytes, &["<f8"])?;
    let shape = npy.shape().to_vec();
    let order = npy.order();
    let data = npy
        .into_vec::<f64>()
        .map_err(|e| npy_err(path, format!("cannot decode float64 data: {e}")))?;
    let data = to_c_order(data, &shape, order);
    Ok(NpyArray { shape, data })
}

/// Decodes a little-endian int32 or int64 `.npy` held in memory, as i64.
pub(crate) fn parse_int(path: &Path, bytes: &[u8]) -> Result<NpyArray<i64>, ModelError> {
    let (npy, descr) = open(path, bytes, &["<i4", "<i8"])?;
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
    Ok(NpyArray { shape, data })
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
