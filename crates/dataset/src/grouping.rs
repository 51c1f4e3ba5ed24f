//! Grouped runs ([`crate::RunOptions::group_by`]): rows of a `csv` input that share
//! the column's value are one object seen in several photos, fitted with one α and a camera
//! each (`cafm_fit::Fitter::fit_group`: eq. 8 summed over the images, λ counted once).
//!
//! A group's rows need not be adjacent, so a grouped run reads the whole input before
//! fitting: it holds every row (about 0.5 kB each with 13 landmarks) and every fit (about
//! 1 kB each) in memory, at most [`MAX_GROUPED_ROWS`] rows, each group at most
//! [`MAX_GROUP_IMAGES`] rows; a larger input or group is refused before anything is written,
//! naming the file. Rows whose group cell is empty are fitted alone.
//!
//! The project's CSV reader knows only the `image`, `image_height` and landmark columns, so
//! the rows are read here with the group column taken out and then parsed by that reader
//! (batch by batch, from memory); the line and field numbers of its messages are those of
//! the file as given.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use cafm_model::LandmarkScheme;

use crate::error::{DatasetError, RowFailure};
use crate::input::{HeightSource, InputFormat, InputRow, LandmarkReader, line_ends};
use crate::problems::GroupProblem;

/// The most rows a `--group-by` run reads (it holds them all in memory).
pub const MAX_GROUPED_ROWS: usize = 200_000;
/// The most rows one group may have (the joint fit's cost grows linearly with it; a larger
/// group is more likely a wrong column than one object).
pub const MAX_GROUP_IMAGES: usize = 1_000;
/// Records handed to the CSV reader at a time.
const BATCH: usize = 4096;

/// A `csv` input read whole, with each row's group.
pub(crate) struct GroupedInput {
    /// Every row, in input order.
    pub(crate) rows: Vec<InputRow>,
    /// Each row's group cell (trimmed), parallel to `rows`.
    pub(crate) keys: Vec<String>,
    /// The groups, in order of their first row: the indices of their rows in input order.
    /// A row with an empty group cell is a group of its own.
    pub(crate) groups: Vec<Vec<usize>>,
}

fn group_err(path: &Path, problem: GroupProblem) -> DatasetError {
    DatasetError::Group {
        path: path.to_path_buf(),
        problem,
    }
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).trim().to_string()
}

/// Renumbers `<prefix>N` in `s` (1-based positions counted without the group column, which
/// is at 0-based `group`) to positions in the file as given.
fn renumber(s: &str, prefix: &str, group: usize) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    let mut rest = s;
    while let Some(at) = rest.find(prefix) {
        let (head, tail) = rest.split_at(at + prefix.len());
        out.push_str(head);
        let digits = tail.bytes().take_while(u8::is_ascii_digit).count();
        match tail[..digits].parse::<usize>() {
            Ok(n) => {
                out.push_str(&(if n > group { n + 1 } else { n }).to_string());
                rest = &tail[digits..];
            }
            Err(_) => rest = tail,
        }
    }
    out.push_str(rest);
    out
}

/// The scheme of the model whose landmark columns are exactly those of `header` without
/// the group column (the `csv` rule of `csv_scheme_from_header`).
pub(crate) fn scheme_from_header<'a>(
    path: &Path,
    header: &[String],
    group: usize,
    schemes: &'a [LandmarkScheme],
) -> Result<&'a LandmarkScheme, DatasetError> {
    let columns = header
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != group)
        .map(|(_, h)| h.as_str());
    crate::input::scheme_matching(path, columns, schemes, true)
}

/// The records of the regular file `path`, line ends as [`line_ends`] makes them.
fn raw_reader(path: &Path) -> Result<csv::Reader<impl std::io::Read>, DatasetError> {
    let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
    if !meta.is_file() {
        return Err(group_err(
            path,
            GroupProblem::NotARegularFile {
                kind: cafm_atomic::kind_name(&meta),
            },
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| DatasetError::io(path, e))?;
    Ok(csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(line_ends(file)))
}

fn csv_failure(path: &Path, e: csv::Error) -> DatasetError {
    match e.into_kind() {
        csv::ErrorKind::Io(source) => DatasetError::io(path, source),
        other => DatasetError::MalformedCsv {
            path: path.to_path_buf(),
            line: None,
            detail: format!("{other:?}"),
        },
    }
}

/// The header of the `csv` file at `path` and the 0-based index of `column` in it; an error
/// naming the file and listing the header when there is no such column.
pub(crate) fn group_column(
    path: &Path,
    format: InputFormat,
    column: &str,
) -> Result<(Vec<String>, usize), DatasetError> {
    if format != InputFormat::Csv {
        return Err(group_err(path, GroupProblem::NotCsv { format }));
    }
    let mut csv = raw_reader(path)?;
    let mut first = csv::ByteRecord::new();
    if !csv
        .read_byte_record(&mut first)
        .map_err(|e| csv_failure(path, e))?
    {
        return Err(DatasetError::HeaderNotRecognised {
            path: path.to_path_buf(),
            problem: crate::problems::HeaderProblem::Empty,
        });
    }
    let mut header: Vec<String> = first.iter().map(text).collect();
    if let Some(h) = header.first_mut() {
        // A UTF-8 byte-order mark is not part of the first column's name.
        *h = h.trim_start_matches('\u{feff}').to_string();
    }
    match header.iter().position(|h| h == column) {
        Some(_) if column == "image" || column == "image_height" => Err(group_err(
            path,
            GroupProblem::ReservedColumn {
                column: column.to_string(),
            },
        )),
        Some(i) => Ok((header, i)),
        None => Err(group_err(
            path,
            GroupProblem::NoSuchColumn {
                column: column.to_string(),
                header,
            },
        )),
    }
}

/// Reads the whole `csv` input at `path`, taking out column `group` (0-based), parsing the
/// rest with the project's reader, and gathering the groups.
pub(crate) fn read_grouped(
    path: &Path,
    group: usize,
    scheme: &LandmarkScheme,
    image_height: Option<f64>,
) -> Result<GroupedInput, DatasetError> {
    let mut csv = raw_reader(path)?;
    let mut header = csv::ByteRecord::new();
    if !csv
        .read_byte_record(&mut header)
        .map_err(|e| csv_failure(path, e))?
    {
        return Err(DatasetError::HeaderNotRecognised {
            path: path.to_path_buf(),
            problem: crate::problems::HeaderProblem::Empty,
        });
    }
    let width = header.len();
    let image_col = header.iter().position(|h| text(h) == "image");
    let file: Arc<Path> = Arc::from(path);
    let mut rows = Vec::new();
    let mut keys = Vec::new();
    let mut batch: Vec<csv::ByteRecord> = Vec::with_capacity(BATCH);
    let mut record = csv::ByteRecord::new();
    loop {
        let more = csv
            .read_byte_record(&mut record)
            .map_err(|e| csv_failure(path, e))?;
        if more {
            if rows.len() + batch.len() >= MAX_GROUPED_ROWS {
                return Err(group_err(
                    path,
                    GroupProblem::TooManyRows {
                        limit: MAX_GROUPED_ROWS,
                    },
                ));
            }
            batch.push(record.clone());
        }
        if batch.len() == BATCH || (!more && !batch.is_empty()) {
            parse_batch(
                path,
                &file,
                &header,
                group,
                image_col,
                width,
                &batch,
                scheme,
                image_height,
                &mut rows,
                &mut keys,
            )?;
            batch.clear();
        }
        if !more {
            break;
        }
    }
    if rows.is_empty() {
        return Err(DatasetError::NoRows {
            path: path.to_path_buf(),
        });
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut by_key: HashMap<&str, usize> = HashMap::new();
    for (i, key) in keys.iter().enumerate() {
        if key.is_empty() {
            groups.push(vec![i]);
            continue;
        }
        let g = *by_key.entry(key.as_str()).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        if groups[g].len() == MAX_GROUP_IMAGES {
            return Err(group_err(
                path,
                GroupProblem::GroupTooLarge {
                    line: rows[i].line,
                    key: key.clone(),
                    limit: MAX_GROUP_IMAGES,
                },
            ));
        }
        groups[g].push(i);
    }
    Ok(GroupedInput { rows, keys, groups })
}

#[allow(clippy::too_many_arguments)]
fn parse_batch(
    path: &Path,
    file: &Arc<Path>,
    header: &csv::ByteRecord,
    group: usize,
    image_col: Option<usize>,
    width: usize,
    batch: &[csv::ByteRecord],
    scheme: &LandmarkScheme,
    image_height: Option<f64>,
    rows: &mut Vec<InputRow>,
    keys: &mut Vec<String>,
) -> Result<(), DatasetError> {
    let strip = |r: &csv::ByteRecord| -> csv::ByteRecord {
        r.iter()
            .enumerate()
            .filter(|&(i, _)| i != group)
            .map(|(_, f)| f)
            .collect()
    };
    let mut w = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    let write_err = |e: csv::Error| DatasetError::io(path, e.into());
    w.write_byte_record(&strip(header)).map_err(write_err)?;
    // Rows of the wrong width are failed here, with the file's own field counts.
    let well_formed: Vec<&csv::ByteRecord> = batch.iter().filter(|r| r.len() == width).collect();
    for r in &well_formed {
        w.write_byte_record(&strip(r)).map_err(write_err)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| DatasetError::io(path, e.into_error()))?;
    let mut parsed = if well_formed.is_empty() {
        None
    } else {
        let reader =
            LandmarkReader::from_bytes(path, bytes, Some(InputFormat::Csv), scheme, image_height)
                .map_err(|e| match e {
                DatasetError::Column { path, mut problem } => {
                    if let Some(c) = problem.column_mut() {
                        // Positions counted without the group column, made the file's.
                        *c += usize::from(*c > group);
                    }
                    DatasetError::Column { path, problem }
                }
                other => other,
            })?;
        Some(reader)
    };
    for r in batch {
        let line = r.position().map_or(0, |p| p.line());
        keys.push(r.get(group).map(text).unwrap_or_default());
        if r.len() != width {
            let (height, height_source) = match image_height {
                Some(h) => (Some(h), HeightSource::Option),
                None => (None, HeightSource::None),
            };
            rows.push(InputRow {
                file: Arc::clone(file),
                line,
                image: image_col
                    .and_then(|c| r.get(c))
                    .map(text)
                    .unwrap_or_default(),
                height,
                height_source,
                points: Err(RowFailure {
                    file: path.to_path_buf(),
                    line,
                    field: None,
                    message: format!("expected {width} fields, found {}", r.len()),
                }),
            });
            continue;
        }
        let next = parsed.as_mut().and_then(Iterator::next);
        let mut row = match next {
            Some(row) => row?,
            None => {
                return Err(DatasetError::RowsLost {
                    path: path.to_path_buf(),
                    line,
                });
            }
        };
        row.file = Arc::clone(file);
        row.line = line;
        if let Err(f) = &mut row.points {
            f.line = line;
            f.file = path.to_path_buf();
            if let Some(field) = &mut f.field {
                *field = renumber(field, "field ", group);
            }
        }
        rows.push(row);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::renumber;

    #[test]
    fn positions_after_the_group_column_shift_by_one() {
        // Group column at 0-based 2 (1-based 3): stripped 1-based 3 is the file's 4.
        assert_eq!(renumber("field 2 (a_x)", "field ", 2), "field 2 (a_x)");
        assert_eq!(renumber("field 3 (a_y)", "field ", 2), "field 4 (a_y)");
        assert_eq!(
            renumber("no digits field x", "field ", 0),
            "no digits field x"
        );
    }
}
