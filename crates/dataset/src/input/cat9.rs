//! The CAT dataset (`cat9`): a folder, searched recursively and sorted by path, of
//! `NAME.jpg.cat` files (`9 x1 y1 … x9 y9`, a UTF-8 byte-order mark allowed), each one row;
//! the image height is read from the JPEG beside it when there is one.

use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::cells::{fallback_height, parse_xy};
use super::{CAT9_POINTS, HeightSource, InputRow};
use crate::error::{DatasetError, RowFailure};
use crate::jpeg::{jpeg_size, jpeg_size_from};
use crate::quote::quoted;

/// Largest `.cat` file read (one is about 60 bytes).
const MAX_CAT_BYTES: u64 = 64 << 10;

/// Every `*.cat` entry under `dir`, recursively. Entries are listed whatever their type
/// (symlinks are followed when the tree is walked, not when listed), so that a FIFO or
/// device named `x.jpg.cat` becomes a failed row saying what it is, rather than being
/// opened (which would block on a FIFO) or silently dropped.
pub(crate) fn collect_cat_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), DatasetError> {
    let entries = std::fs::read_dir(dir).map_err(|e| DatasetError::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io(dir, e))?;
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| DatasetError::io(&path, e))?;
        if kind.is_dir() {
            collect_cat_files(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "cat") {
            out.push(path);
        }
    }
    Ok(())
}

/// The bytes of the regular file `path`, at most `limit`; a FIFO, device or folder is
/// refused without being opened.
fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err(format!(
            "{}, not a regular file: not read",
            cafm_atomic::kind_name(&meta)
        ));
    }
    if meta.len() > limit {
        return Err(too_long(meta.len(), limit));
    }
    let file = File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    file.take(limit)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    Ok(bytes)
}

fn too_long(len: u64, limit: u64) -> String {
    format!("{len} bytes; a .cat file is one short line (at most {limit} bytes read)")
}

/// The row of the `.cat` file `cat` of a folder read from `root`.
pub(crate) fn cat9_row(root: &Path, cat: &Path, option_height: Option<f64>) -> InputRow {
    let image_path = cat.with_extension("");
    let image = image_path
        .strip_prefix(root)
        .unwrap_or(&image_path)
        .components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/");
    // Only a regular file beside the `.cat` is read as its JPEG (`is_file` follows
    // symlinks and is false for FIFOs and devices).
    let jpeg = image_path.is_file().then(|| jpeg_size(&image_path));
    let text = read_regular(cat, MAX_CAT_BYTES);
    cat9_build(cat, image, &image_path, text, jpeg, option_height)
}

impl InputRow {
    /// The row of a CAT `.cat` file held in memory (`cat` names it; the image name is `cat`
    /// without its extension), with the bytes of the JPEG beside it if there is one, parsed
    /// exactly as a `cat9` folder's files are. The entry point of the `.cat` and JPEG fuzz
    /// targets.
    pub fn from_cat9_bytes(
        cat: &Path,
        cat_bytes: &[u8],
        jpeg: Option<&[u8]>,
        image_height: Option<f64>,
    ) -> InputRow {
        let image_path = cat.with_extension("");
        let image = image_path.to_string_lossy().into_owned();
        let jpeg = jpeg.map(|b| jpeg_size_from(io::Cursor::new(b)));
        let text = if cat_bytes.len() as u64 > MAX_CAT_BYTES {
            Err(too_long(cat_bytes.len() as u64, MAX_CAT_BYTES))
        } else {
            Ok(cat_bytes.to_vec())
        };
        cat9_build(cat, image, &image_path, text, jpeg, image_height)
    }
}

/// A `cat9` row from the `.cat` file's bytes (or why they could not be read) and the JPEG
/// size read beside it (if a JPEG is there).
fn cat9_build(
    cat: &Path,
    image: String,
    image_path: &Path,
    text: Result<Vec<u8>, String>,
    jpeg: Option<io::Result<(u32, u32)>>,
    option_height: Option<f64>,
) -> InputRow {
    let fail = |field: Option<String>, message: String| RowFailure {
        file: cat.to_path_buf(),
        line: 1,
        field,
        message,
    };
    let mut height = fallback_height(option_height);
    let points = (|| {
        if let Some(size) = jpeg {
            let (_, h) =
                size.map_err(|e| fail(None, format!("image {}: {e}", image_path.display())))?;
            height = (Some(f64::from(h)), HeightSource::Jpeg);
        }
        let bytes = text.map_err(|m| fail(None, m))?;
        // A byte-order mark, as editors on Windows write, is not part of the first token.
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
        let text = std::str::from_utf8(bytes).map_err(|_| fail(None, "not UTF-8 text".into()))?;
        let tokens: Vec<&str> = text.split_ascii_whitespace().collect();
        let count = tokens
            .first()
            .ok_or_else(|| fail(None, "empty file".into()))?;
        if *count != "9" {
            return Err(fail(
                Some("field 1 (point count)".into()),
                format!("expected 9, found {}", quoted(count)),
            ));
        }
        if tokens.len() != 1 + 2 * CAT9_POINTS {
            return Err(fail(
                None,
                format!(
                    "expected {} fields, found {}",
                    1 + 2 * CAT9_POINTS,
                    tokens.len()
                ),
            ));
        }
        let mut points = Vec::with_capacity(CAT9_POINTS);
        for p in 0..CAT9_POINTS {
            let i = 1 + 2 * p;
            let cells = [tokens[i].as_bytes(), tokens[i + 1].as_bytes()];
            let xy = parse_xy(cells, i, p).map_err(|(field, m)| fail(Some(field), m))?;
            points.push(Some(xy));
        }
        Ok(points)
    })();
    InputRow {
        file: Arc::from(cat),
        line: 1,
        image,
        height: height.0,
        height_source: height.1,
        points,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_byte_order_mark_is_read_and_invisible_characters_are_named() {
        let line = "9 10 20 30 20 20 30 5 5 8 3 12 6 28 6 32 3 35 5";
        let plain = InputRow::from_cat9_bytes(Path::new("a.jpg.cat"), line.as_bytes(), None, None);
        let bom = format!("\u{feff}{line}\r\n");
        let with_bom =
            InputRow::from_cat9_bytes(Path::new("a.jpg.cat"), bom.as_bytes(), None, None);
        assert!(plain.points.is_ok());
        assert_eq!(with_bom.points, plain.points);
        // A mark in the middle is a character of the token, named as one.
        let inner = line.replace("9 10", "9 \u{200b}10");
        let row = InputRow::from_cat9_bytes(Path::new("a.jpg.cat"), inner.as_bytes(), None, None);
        let failure = row.points.unwrap_err();
        assert_eq!(failure.message, "not a number: \"<U+200B>10\"");
    }
}
