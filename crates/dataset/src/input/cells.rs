//! One cell of a row: a coordinate, a height, a name; and the height a row falls back on.

use super::HeightSource;
use crate::error::DatasetError;
use crate::quote::quoted;

/// A finite number, or why the cell is not one (this text is part of the row's `reason`).
pub(crate) fn parse_number(bytes: &[u8]) -> Result<f64, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "not UTF-8".to_string())?;
    let text = text.trim();
    let v: f64 = text
        .parse()
        .map_err(|_| format!("not a number: {}", quoted(text)))?;
    if !v.is_finite() {
        return Err(format!("not finite: {}", quoted(text)));
    }
    Ok(v)
}

/// The point of the numbered pair `pair` (0-based: `x1`/`y1` is 0) from its two cells,
/// `x_field` the 0-based field of its x; a failure is the field to blame (`field 8 (x3)`)
/// and what is wrong.
pub(crate) fn parse_xy(
    cells: [&[u8]; 2],
    x_field: usize,
    pair: usize,
) -> Result<[f64; 2], (String, String)> {
    let mut xy = [0.0; 2];
    for (c, v) in xy.iter_mut().enumerate() {
        *v = parse_number(cells[c]).map_err(|m| {
            let axis = if c == 0 { 'x' } else { 'y' };
            (format!("field {} ({axis}{})", x_field + c + 1, pair + 1), m)
        })?;
    }
    Ok(xy)
}

/// A positive image height.
pub(crate) fn parse_height(bytes: &[u8]) -> Result<f64, String> {
    let h = parse_number(bytes)?;
    if h <= 0.0 {
        return Err(format!("image height must be positive, got {h}"));
    }
    Ok(h)
}

/// A cell as text, trimmed (bytes that are not UTF-8 replaced).
pub(crate) fn field_text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).trim().to_string()
}

/// The run's `image_height` option, checked.
pub(crate) fn check_height(image_height: Option<f64>) -> Result<(), DatasetError> {
    match image_height {
        Some(h) if !(h.is_finite() && h > 0.0) => Err(DatasetError::ImageHeight { value: h }),
        _ => Ok(()),
    }
}

/// The height of a row that gives none: the option's, else none.
pub(crate) fn fallback_height(option: Option<f64>) -> (Option<f64>, HeightSource) {
    match option {
        Some(h) => (Some(h), HeightSource::Option),
        None => (None, HeightSource::None),
    }
}

/// The 1-based line a record starts on.
pub(crate) fn line_of(record: &csv::ByteRecord) -> u64 {
    record.position().map_or(0, |p| p.line())
}
