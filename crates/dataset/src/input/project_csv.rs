//! The project's CSV (`csv`): `image,<name>_x,<name>_y,…[,image_height]`, columns found by
//! name in any order; an empty cell pair is a missing landmark.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use cafm_model::LandmarkScheme;

use super::cells::{fallback_height, field_text, line_of, parse_height, parse_number};
use super::{HeightSource, InputRow};
use crate::error::RowFailure;
use crate::problems::ColumnProblem;

/// The names of the columns the project's CSV has for `scheme`: `<name>_x`, `<name>_y`.
pub fn csv_landmark_columns(scheme: &LandmarkScheme) -> Vec<String> {
    scheme
        .landmarks
        .iter()
        .flat_map(|l| [format!("{}_x", l.name), format!("{}_y", l.name)])
        .collect()
}

/// Column positions of the project's CSV, by scheme landmark.
pub(crate) struct CsvColumns {
    fields: usize,
    image: usize,
    height: Option<usize>,
    /// `(x column, y column)` per scheme landmark.
    landmarks: Vec<(usize, usize)>,
    names: Vec<String>,
}

impl CsvColumns {
    pub(crate) fn from_header(
        header: &csv::ByteRecord,
        scheme: &LandmarkScheme,
    ) -> Result<Self, ColumnProblem> {
        let mut by_name: HashMap<String, usize> = HashMap::new();
        for (i, raw) in header.iter().enumerate() {
            let name = field_text(raw);
            if by_name.insert(name.clone(), i).is_some() {
                return Err(ColumnProblem::Duplicate {
                    name,
                    column: i + 1,
                });
            }
        }
        let wanted = csv_landmark_columns(scheme);
        // In header order, so the error names the first unknown column.
        for (i, raw) in header.iter().enumerate() {
            let name = field_text(raw);
            if name != "image" && name != "image_height" && !wanted.contains(&name) {
                return Err(ColumnProblem::Unknown {
                    name,
                    column: i + 1,
                    scheme: scheme.name.clone(),
                });
            }
        }
        let find = |name: &str| {
            by_name
                .get(name)
                .copied()
                .ok_or_else(|| ColumnProblem::Missing {
                    name: name.to_string(),
                    scheme: scheme.name.clone(),
                })
        };
        let image = find("image")?;
        let mut landmarks = Vec::with_capacity(scheme.len());
        for l in &scheme.landmarks {
            landmarks.push((
                find(&format!("{}_x", l.name))?,
                find(&format!("{}_y", l.name))?,
            ));
        }
        Ok(Self {
            fields: header.len(),
            image,
            height: by_name.get("image_height").copied(),
            landmarks,
            names: wanted,
        })
    }
}

/// One row of the project's CSV.
pub(crate) fn csv_row(
    record: &csv::ByteRecord,
    file: &Arc<Path>,
    columns: &CsvColumns,
    option_height: Option<f64>,
) -> InputRow {
    let line = line_of(record);
    let image = record
        .get(columns.image)
        .map(field_text)
        .unwrap_or_default();
    let fail = |field: Option<String>, message: String| RowFailure {
        file: file.to_path_buf(),
        line,
        field,
        message,
    };
    let mut height = fallback_height(option_height);
    let points = (|| {
        if record.len() != columns.fields {
            return Err(fail(
                None,
                format!("expected {} fields, found {}", columns.fields, record.len()),
            ));
        }
        if let Some(col) = columns.height {
            let cell = &record[col];
            if !cell.iter().all(u8::is_ascii_whitespace) {
                let h = parse_height(cell)
                    .map_err(|m| fail(Some(format!("field {} (image_height)", col + 1)), m))?;
                height = (Some(h), HeightSource::Column);
            }
        }
        let mut points = Vec::with_capacity(columns.landmarks.len());
        for (j, &(cx, cy)) in columns.landmarks.iter().enumerate() {
            let cells = [&record[cx], &record[cy]];
            let empty = cells.map(|c| c.iter().all(u8::is_ascii_whitespace));
            let name = |c: usize| &columns.names[2 * j + c];
            let col = |c: usize| if c == 0 { cx } else { cy };
            match empty {
                [true, true] => points.push(None),
                [false, false] => {
                    let mut xy = [0.0; 2];
                    for c in 0..2 {
                        xy[c] = parse_number(cells[c]).map_err(|m| {
                            fail(Some(format!("field {} ({})", col(c) + 1, name(c))), m)
                        })?;
                    }
                    points.push(Some(xy));
                }
                _ => {
                    let c = if empty[0] { 0 } else { 1 };
                    return Err(fail(
                        Some(format!("field {} ({})", col(c) + 1, name(c))),
                        format!("empty while {} is given", name(1 - c)),
                    ));
                }
            }
        }
        Ok(points)
    })();
    InputRow {
        file: Arc::clone(file),
        line,
        image,
        height: height.0,
        height_source: height.1,
        points,
    }
}
