//! The released dataset's CSV (`cafm15`): `image,x1,y1,…,x15,y15` in pixels, `0,0` missing;
//! an m-landmark scheme fits the last m pairs. The first line is a header unless its 30
//! coordinates are numbers.

use std::path::Path;
use std::sync::Arc;

use cafm_model::LandmarkScheme;

use super::CAFM15_PAIRS;
use super::InputFormat;
use super::InputRow;
use super::cells::{fallback_height, field_text, line_of, parse_xy};
use super::header::{is_cafm15_data, is_ours, shown_fields};
use crate::error::{DatasetError, RowFailure};

/// How a `cafm15` input is read, from its first record: the pairs to skip per row, and
/// whether that record is a header. Refuses a scheme the format cannot give and a header of
/// the project's csv columns.
pub(crate) fn layout(
    path: &Path,
    first: &[String],
    scheme: &LandmarkScheme,
) -> Result<(usize, bool), DatasetError> {
    if scheme.len() > CAFM15_PAIRS || scheme.is_empty() {
        return Err(DatasetError::SchemeDoesNotFit {
            path: path.to_path_buf(),
            format: InputFormat::Cafm15,
            given: CAFM15_PAIRS,
            scheme: scheme.name.clone(),
            landmarks: scheme.len(),
        });
    }
    if is_ours(first) {
        return Err(DatasetError::CsvHeaderAsCafm15 {
            path: path.to_path_buf(),
            header: shown_fields(first),
        });
    }
    // A first line of another width is a header (the released files' header is not
    // specified); its rows are checked one by one.
    Ok((CAFM15_PAIRS - scheme.len(), !is_cafm15_data(first)))
}

/// One row of a `cafm15` file, its first `skip` pairs left out.
pub(crate) fn cafm15_row(
    record: &csv::ByteRecord,
    file: &Arc<Path>,
    skip: usize,
    option_height: Option<f64>,
) -> InputRow {
    let line = line_of(record);
    let image = record.get(0).map(field_text).unwrap_or_default();
    let (height, height_source) = fallback_height(option_height);
    let fail = |field: Option<String>, message: String| RowFailure {
        file: file.to_path_buf(),
        line,
        field,
        message,
    };
    let points = (|| {
        let expected = 1 + 2 * CAFM15_PAIRS;
        if record.len() != expected {
            return Err(fail(
                None,
                format!("expected {expected} fields, found {}", record.len()),
            ));
        }
        let mut points = Vec::with_capacity(CAFM15_PAIRS - skip);
        for pair in skip..CAFM15_PAIRS {
            let col = 1 + 2 * pair;
            let xy = parse_xy([&record[col], &record[col + 1]], col, pair)
                .map_err(|(field, m)| fail(Some(field), m))?;
            // The released data marks a missing landmark as 0,0.
            points.push(if xy == [0.0, 0.0] { None } else { Some(xy) });
        }
        Ok(points)
    })();
    InputRow {
        file: Arc::clone(file),
        line,
        image,
        height,
        height_source,
        points,
    }
}
