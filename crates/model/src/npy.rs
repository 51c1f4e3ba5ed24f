//! Strict `.npy` reading: the release files must be exactly what the README says, and
//! every deviation is reported with the file, the expectation and the finding.
//!
//! The header is parsed here, not by npyz: a release header is one small Python dict
//! (`{'descr': '<f8', 'fortran_order': False, 'shape': (1, 3768), }`), npyz's grammar for
//! Python literals recurses without a depth limit and multiplies the shape without overflow
//! checks, so the header had to be scanned here first anyway; parsing it fully in that scan
//! leaves one parser instead of two, and decoding three little-endian dtypes is a
//! `from_le_bytes` each. The tests write their files with npyz, an independent writer.

use std::path::{Path, PathBuf};

use crate::error::ModelError;

/// Axis order of the data, from the header's `fortran_order`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    C,
    Fortran,
}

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

/// A parsed header.
struct Header {
    descr: String,
    order: Order,
    shape: Vec<u64>,
}

/// Parses the header and returns it with the data bytes after it, checking the dtype
/// against `allowed`, the order (C, or Fortran for at most 2-D), and that the data is
/// exactly as long as the header promises (no truncation, no tail).
fn open<'a>(
    path: &Path,
    bytes: &'a [u8],
    allowed: &[&str],
) -> Result<(Header, &'a [u8]), ModelError> {
    let (text, data) = check_header(path, bytes)?;
    let header = parse_dict(text).map_err(|m| {
        npy_err(
            path,
            format!("not a valid .npy file (bad or truncated header: {m})"),
        )
    })?;
    let descr = header.descr.as_str();
    if !allowed.contains(&descr) {
        return Err(ModelError::NpyDtype {
            path: path.to_path_buf(),
            expected: allowed.join(" or "),
            found: descr.to_string(),
        });
    }
    let shape = &header.shape;
    // Fortran order only matters when two or more axes are longer than 1; the release's
    // own mesh.npy is Fortran order (2484, 3), so 2-D Fortran arrays are transposed on
    // read rather than rejected.
    if header.order == Order::Fortran
        && shape.len() > 2
        && shape.iter().filter(|&&d| d > 1).count() > 1
    {
        return Err(npy_err(
            path,
            format!(
                "expected C order (or Fortran order in at most 2 dimensions), found Fortran \
                 order for shape {shape:?}"
            ),
        ));
    }
    // Every accepted dtype string is `<` + kind + byte size; check_header bounded the
    // element count by the data's length, so neither product overflows.
    let item: u64 = descr[2..].parse().unwrap_or(8);
    let expected = shape.iter().product::<u64>() * item;
    let found = data.len() as u64;
    if found < expected {
        return Err(npy_err(
            path,
            format!(
                "truncated: shape {shape:?} of {descr} needs {expected} data bytes, found {found}"
            ),
        ));
    }
    if found > expected {
        return Err(npy_err(
            path,
            format!(
                "{} trailing bytes after the {expected} data bytes of shape {shape:?}",
                found - expected
            ),
        ));
    }
    Ok((header, data))
}

/// The bytes of the regular file `path`. The type is checked first, so a FIFO is never
/// opened (it would block) and a device such as `/dev/zero` never read; the read is
/// capped by the file's size.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, ModelError> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| ModelError::io(path, e))?;
    if !meta.is_file() {
        return Err(ModelError::NotRegularFile {
            path: path.to_path_buf(),
        });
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
/// nests at most a few levels, and a forged one is not worth scanning.
const MAX_HEADER_DEPTH: usize = 16;

/// Checks a `.npy` preamble and header before it is parsed: the magic and a known version
/// (1, 2 or 3), the header fits in the file, its brackets nest at most
/// [`MAX_HEADER_DEPTH`] deep, and its one `'shape'` is a tuple of integers whose product
/// (computed with overflow checks) is at most the number of data bytes present. Returns the
/// header text and the data bytes.
fn check_header<'a>(path: &Path, bytes: &'a [u8]) -> Result<(&'a [u8], &'a [u8]), ModelError> {
    let err = |m: String| npy_err(path, format!("not a valid .npy file: {m}"));
    if bytes.len() < 10 || !bytes.starts_with(b"\x93NUMPY") {
        return Err(err(format!(
            "bad or truncated header: {} bytes without the \\x93NUMPY magic and a header \
             length",
            bytes.len()
        )));
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => {
            let l = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(l).unwrap_or(usize::MAX), 12)
        }
        v => {
            return Err(err(format!(
                "bad or truncated header: format version {v}.{} (known: 1.0, 2.0, 3.0)",
                bytes[7]
            )));
        }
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
    Ok((text, &bytes[end..]))
}

/// The header dict, strictly: exactly the keys `descr` (a dtype string), `fortran_order`
/// (`True` or `False`) and `shape` (a tuple of integers), as `numpy.save` writes them, each
/// once; then only padding. A structured dtype (a list) is named as such.
fn parse_dict(text: &[u8]) -> Result<Header, String> {
    let mut i = skip_ws(text, 0);
    if text.get(i) != Some(&b'{') {
        return Err("the header is not a dict".into());
    }
    i += 1;
    let (mut descr, mut order, mut shape) = (None, None, None);
    loop {
        i = skip_ws(text, i);
        if text.get(i) == Some(&b'}') {
            i += 1;
            break;
        }
        let (key, next) = string(text, i).ok_or("a key of the header dict is not a string")?;
        i = skip_ws(text, next);
        if text.get(i) != Some(&b':') {
            return Err(format!("no ':' after the key {:?}", lossy(key)));
        }
        i = skip_ws(text, i + 1);
        let dup = || format!("the header names {:?} twice", lossy(key));
        match key {
            b"descr" => {
                let (value, next) = string(text, i).ok_or_else(|| {
                    "the dtype is not a plain string (a structured dtype?)".to_string()
                })?;
                if descr.replace(lossy(value)).is_some() {
                    return Err(dup());
                }
                i = next;
            }
            b"fortran_order" => {
                let (value, next) = if text[i..].starts_with(b"True") {
                    (Order::Fortran, i + 4)
                } else if text[i..].starts_with(b"False") {
                    (Order::C, i + 5)
                } else {
                    return Err("'fortran_order' is not True or False".into());
                };
                if order.replace(value).is_some() {
                    return Err(dup());
                }
                i = next;
            }
            b"shape" => {
                let (dims, next) = parse_dims(text, i)?;
                if shape.replace(dims).is_some() {
                    return Err(dup());
                }
                i = next;
            }
            other => return Err(format!("unexpected key {:?}", lossy(other))),
        }
        i = skip_ws(text, i);
        match text.get(i) {
            Some(b',') => i += 1,
            Some(b'}') => {}
            _ => return Err("entries of the header dict are not separated by ','".into()),
        }
    }
    if !text[i..].iter().all(u8::is_ascii_whitespace) {
        return Err("bytes other than padding after the header dict".into());
    }
    match (descr, order, shape) {
        (Some(descr), Some(order), Some(shape)) => Ok(Header {
            descr,
            order,
            shape,
        }),
        (None, ..) => Err("the header has no 'descr'".into()),
        (_, None, _) => Err("the header has no 'fortran_order'".into()),
        (.., None) => Err("the header has no 'shape'".into()),
    }
}

/// A quoted string (`'…'` or `"…"`, no escapes: dtype strings and keys have none) at `i`,
/// and the index after it.
fn string(text: &[u8], i: usize) -> Option<(&[u8], usize)> {
    let q = *text.get(i).filter(|&&c| c == b'\'' || c == b'"')?;
    let len = text[i + 1..].iter().position(|&c| c == q || c == b'\\')?;
    (text[i + 1 + len] == q).then(|| (&text[i + 1..i + 1 + len], i + len + 2))
}

fn lossy(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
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

/// The little-endian elements of `data`, `N` bytes each (`data`'s length is a multiple
/// of `N`: [`open`] checked it against the shape).
fn decode<const N: usize, T>(data: &[u8], from: fn([u8; N]) -> T) -> Vec<T> {
    data.chunks_exact(N)
        .map(|c| {
            let mut b = [0u8; N];
            b.copy_from_slice(c);
            from(b)
        })
        .collect()
}

/// Decodes a little-endian float64 `.npy` held in memory (`path` names it in errors).
pub(crate) fn parse_f64(path: &Path, bytes: &[u8]) -> Result<NpyArray<f64>, ModelError> {
    let (header, data) = open(path, bytes, &["<f8"])?;
    let data = decode(data, f64::from_le_bytes);
    let data = to_c_order(data, &header.shape, header.order);
    Ok(NpyArray {
        shape: header.shape,
        data,
    })
}

/// Decodes a little-endian int32 or int64 `.npy` held in memory, as i64.
pub(crate) fn parse_int(path: &Path, bytes: &[u8]) -> Result<NpyArray<i64>, ModelError> {
    let (header, data) = open(path, bytes, &["<i4", "<i8"])?;
    let data = if header.descr == "<i4" {
        decode(data, |b| i64::from(i32::from_le_bytes(b)))
    } else {
        decode(data, i64::from_le_bytes)
    };
    let data = to_c_order(data, &header.shape, header.order);
    Ok(NpyArray {
        shape: header.shape,
        data,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn dict(text: &str) -> Result<Header, String> {
        parse_dict(text.as_bytes())
    }

    #[test]
    fn the_headers_numpy_writes_parse() {
        // numpy.save's own form, with its padding and newline.
        let h =
            dict("{'descr': '<f8', 'fortran_order': False, 'shape': (1, 3768), }    \n").unwrap();
        assert_eq!(
            (h.descr.as_str(), h.order, h.shape),
            ("<f8", Order::C, vec![1, 3768])
        );
        // Python literal variants: double quotes, no trailing comma, any key order, 1-D and
        // 0-D shapes, a list as the shape.
        for (text, shape, order) in [
            (
                r#"{"shape": (3,), "fortran_order": True, "descr": "<i4"}"#,
                vec![3],
                Order::Fortran,
            ),
            (
                "{'descr':'<i8','fortran_order':False,'shape':()}",
                vec![],
                Order::C,
            ),
            (
                "{ 'descr' : '<f8' , 'fortran_order' : False , 'shape' : [2, 5] , }",
                vec![2, 5],
                Order::C,
            ),
        ] {
            let h = dict(text).unwrap();
            assert_eq!((h.shape, h.order), (shape, order), "{text}");
        }
    }

    #[test]
    fn anything_else_is_refused_saying_what() {
        for (text, want) in [
            ("[1, 2]", "not a dict"),
            ("{'descr': '<f8', 'shape': (1,), }", "no 'fortran_order'"),
            ("{'fortran_order': False, 'shape': (1,), }", "no 'descr'"),
            (
                "{'descr': '<f8', 'fortran_order': 0, 'shape': (1,), }",
                "True or False",
            ),
            (
                "{'descr': [('a', '<f8')], 'fortran_order': False, 'shape': (1,), }",
                "structured",
            ),
            (
                "{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (1,), }",
                "twice",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'x': 1}",
                "unexpected key",
            ),
            (
                "{'descr': '<f8' 'fortran_order': False, 'shape': (1,)}",
                "separated",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (1,)} x",
                "after the header",
            ),
            (
                "{'descr': '<f\\8', 'fortran_order': False, 'shape': (1,)}",
                "not a plain string",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (1,)",
                "separated",
            ),
            ("{1: 2}", "not a string"),
        ] {
            let e = dict(text)
                .err()
                .unwrap_or_else(|| panic!("accepted {text}"));
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn decoding_agrees_with_from_le_bytes_and_fortran_order_is_transposed() {
        let v = [1.5f64, -2.0, f64::MIN_POSITIVE, 1e300];
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(decode(&bytes, f64::from_le_bytes), v);
        // (2, 3) in Fortran order: columns stored one after another.
        let f = vec![1, 4, 2, 5, 3, 6];
        assert_eq!(
            to_c_order(f, &[2, 3], Order::Fortran),
            vec![1, 2, 3, 4, 5, 6]
        );
    }
}
