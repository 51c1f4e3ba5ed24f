//! A CSV input's first lines: what format they announce, and which scheme a `csv` header's
//! landmark columns are.

use std::path::Path;

use cafm_model::LandmarkScheme;

use super::cells::field_text;
use super::lines::line_end;
use super::{CAFM15_PAIRS, InputFormat, csv_landmark_columns};
use crate::error::DatasetError;
use crate::problems::{FieldHint, FoundFields, HeaderProblem};

pub(crate) fn not_recognised(path: &Path, problem: HeaderProblem) -> DatasetError {
    DatasetError::HeaderNotRecognised {
        path: path.to_path_buf(),
        problem,
    }
}

/// The fields of a first line: UTF-8 (a byte-order mark dropped), read as a CSV record (so
/// quoted fields are unquoted), trimmed; or why it cannot be a header.
pub(crate) fn header_fields(line: &[u8]) -> Result<Vec<String>, HeaderProblem> {
    if line.is_empty() {
        return Err(HeaderProblem::Empty);
    }
    if line.starts_with(&[0xFF, 0xFE]) || line.starts_with(&[0xFE, 0xFF]) || line.contains(&0) {
        return Err(HeaderProblem::Utf16);
    }
    let line = line.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(line);
    let text = std::str::from_utf8(line).map_err(|_| HeaderProblem::NotUtf8)?;
    let text = text.trim_end_matches(['\r', '\n']);
    if text.trim().is_empty() {
        return Err(HeaderProblem::EmptyFirstLine);
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut record = csv::ByteRecord::new();
    match reader.read_byte_record(&mut record) {
        Ok(true) => Ok(record.iter().map(field_text).collect()),
        // A line the parser cannot take (it cannot fail on bytes in memory that are UTF-8):
        // its fields as plain text.
        _ => Ok(text.split(',').map(|f| f.trim().to_string()).collect()),
    }
}

/// Whether header fields name the project's CSV columns.
pub(crate) fn is_ours(fields: &[String]) -> bool {
    fields.iter().any(|h| h == "image") && fields.iter().any(|h| h.ends_with("_x"))
}

/// Whether a cafm15 first line is a data row: 31 fields, all but the first numbers.
pub(crate) fn is_cafm15_data(fields: &[String]) -> bool {
    fields.len() == 1 + 2 * CAFM15_PAIRS && fields[1..].iter().all(|f| f.parse::<f64>().is_ok())
}

/// The format the first lines announce (see [`super::LandmarkInput::detect`]): the project's
/// columns are `csv`; a first line of 31 fields, or a header of another width followed by a
/// 31-field row of numbers, is `cafm15`.
pub(crate) fn classify(prefix: &[u8]) -> Result<InputFormat, HeaderProblem> {
    let first_end = line_end(prefix, 1).unwrap_or(prefix.len());
    let fields = header_fields(&prefix[..first_end])?;
    if is_ours(&fields) {
        return Ok(InputFormat::Csv);
    }
    if fields.len() == 1 + 2 * CAFM15_PAIRS {
        return Ok(InputFormat::Cafm15);
    }
    let rest = &prefix[first_end..];
    let second = &rest[..line_end(rest, 1).unwrap_or(rest.len())];
    if !second.is_empty() && header_fields(second).is_ok_and(|f| is_cafm15_data(&f)) {
        return Ok(InputFormat::Cafm15);
    }
    Err(HeaderProblem::Fields(found(&fields)))
}

/// The first 120 characters of header fields, comma-joined.
pub(crate) fn shown_fields(fields: &[String]) -> String {
    fields.join(",").chars().take(120).collect()
}

/// What a first line holds, with a hint for the usual mistakes.
pub(crate) fn found(fields: &[String]) -> FoundFields {
    let hint = if fields.len() == 1 && fields[0].contains('\t') {
        Some(FieldHint::Tabs)
    } else if fields
        .iter()
        .any(|f| f.eq_ignore_ascii_case("image") && f != "image")
    {
        Some(FieldHint::UpperCase)
    } else {
        None
    };
    FoundFields {
        count: fields.len(),
        shown: shown_fields(fields),
        hint,
    }
}

/// The first of `schemes` whose landmark columns are exactly `columns` without `image` and
/// `image_height` (`without_group`: the group column is already left out of `columns`).
pub(crate) fn scheme_matching<'a, 'c>(
    path: &Path,
    columns: impl Iterator<Item = &'c str>,
    schemes: &'a [LandmarkScheme],
    without_group: bool,
) -> Result<&'a LandmarkScheme, DatasetError> {
    let mut cols: Vec<&str> = columns
        .filter(|h| *h != "image" && *h != "image_height")
        .collect();
    cols.sort_unstable();
    for scheme in schemes {
        let mut want = csv_landmark_columns(scheme);
        want.sort_unstable();
        if want.iter().map(String::as_str).eq(cols.iter().copied()) {
            return Ok(scheme);
        }
    }
    Err(DatasetError::NoSchemeMatches {
        path: path.to_path_buf(),
        schemes: schemes.iter().map(|s| s.name.clone()).collect(),
        without_group,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_and_cr_only_headers_are_read_like_plain_ones() {
        let plain = header_fields(b"image,a_x,a_y\n").unwrap();
        assert_eq!(plain, ["image", "a_x", "a_y"]);
        assert_eq!(
            header_fields(b"\"image\",\"a_x\",\"a_y\"\r\n").unwrap(),
            plain
        );
        assert_eq!(
            header_fields(b"\xEF\xBB\xBFimage, a_x ,a_y\r").unwrap(),
            plain
        );
        assert_eq!(
            classify(b"\"image\",\"a_x\",\"a_y\"\r\"p.jpg\",\"1\",\"2\"\r"),
            Ok(InputFormat::Csv)
        );
    }
}
