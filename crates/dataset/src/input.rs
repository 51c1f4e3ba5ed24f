//! Landmark readers: the released dataset's CSV (`cafm15`), the CAT dataset's `.jpg.cat` files
//! (`cat9`) and the project's own CSV (`csv`). Each yields rows in input order with landmark
//! positions in image pixels (origin top-left, y down); a malformed row becomes a
//! [`RowFailure`], never a fatal error.

use std::collections::HashMap;
use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;

use cafm_model::LandmarkScheme;

use crate::error::{DatasetError, RowFailure};
use crate::jpeg::jpeg_size;

/// Number of landmark pairs in a row of the released dataset's CSV.
pub const CAFM15_PAIRS: usize = 15;
/// Number of points in a CAT dataset `.cat` file.
pub const CAT9_POINTS: usize = 9;

/// The layout of a landmark input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum InputFormat {
    /// The released CAFM dataset's CSV: a header, then `image,x1,y1,…,x15,y15` in pixels
    /// (y down); a landmark given as `0,0` is missing. The last m pairs are fitted with an
    /// m-landmark scheme (by default the last 13 with `cafm13`, as the reference does).
    Cafm15,
    /// A folder (searched recursively) of CAT dataset `NAME.jpg.cat` files, one line
    /// `9 x1 y1 … x9 y9`, fitted with `cat9`.
    Cat9,
    /// The project's CSV: `image,<name>_x,<name>_y,…` for the scheme's landmark names in any
    /// order, an optional `image_height` column; an empty cell is a missing landmark.
    Csv,
}

impl InputFormat {
    /// The scheme this format is fitted with unless the user chooses one (`None` for `csv`,
    /// whose scheme is the one its header names).
    pub fn default_scheme(self) -> Option<&'static str> {
        match self {
            Self::Cafm15 => Some("cafm13"),
            Self::Cat9 => Some("cat9"),
            Self::Csv => None,
        }
    }

    /// Guesses the format: a folder or a `.cat` file is `cat9`; a CSV whose header has an
    /// `image` column and some `*_x` column is `csv`; any other file is `cafm15`.
    pub fn detect(path: &Path) -> Result<Self, DatasetError> {
        let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
        if meta.is_dir() || path.extension().is_some_and(|e| e == "cat") {
            return Ok(Self::Cat9);
        }
        let header = read_header(path)?;
        let ours = header.iter().any(|h| h == "image") && header.iter().any(|h| h.ends_with("_x"));
        Ok(if ours { Self::Csv } else { Self::Cafm15 })
    }
}

impl fmt::Display for InputFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Cafm15 => "cafm15",
            Self::Cat9 => "cat9",
            Self::Csv => "csv",
        })
    }
}

impl FromStr for InputFormat {
    type Err = DatasetError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cafm15" => Ok(Self::Cafm15),
            "cat9" => Ok(Self::Cat9),
            "csv" => Ok(Self::Csv),
            _ => Err(DatasetError::Options {
                message: format!("unknown format {s:?} (expected cafm15, cat9 or csv)"),
            }),
        }
    }
}

/// Where a row's image height (used for the pixel ↔ y-up flip `y ↦ H − y`) came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum HeightSource {
    /// The SOF header of the JPEG beside a `.cat` file.
    Jpeg,
    /// The row's `image_height` column.
    Column,
    /// The run's `--image-height` option.
    Option,
    /// None known: y is flipped about 0 (`y ↦ −y`).
    None,
}

impl HeightSource {
    /// The name written to `params.csv` and `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Jpeg => "jpeg",
            Self::Column => "column",
            Self::Option => "option",
            Self::None => "none",
        }
    }
}

/// One input row: its origin, image name, height and landmark positions in pixels (y down).
#[derive(Debug, Clone, PartialEq)]
pub struct InputRow {
    /// The file the row came from.
    pub file: Arc<Path>,
    /// 1-based line in that file.
    pub line: u64,
    /// Image file name (for `cat9`, the path of the JPEG relative to the folder, `/`-separated).
    pub image: String,
    /// Image height in pixels, if known.
    pub height: Option<f64>,
    /// Where [`Self::height`] came from.
    pub height_source: HeightSource,
    /// One entry per scheme landmark (`None` = missing), or why the row is malformed.
    pub points: Result<Vec<Option<[f64; 2]>>, RowFailure>,
}

/// A streaming reader of one landmark input, yielding rows in input order.
pub struct LandmarkReader {
    path: PathBuf,
    kind: ReaderKind,
    total: Option<u64>,
}

enum ReaderKind {
    Cafm15 {
        csv: csv::Reader<File>,
        file: Arc<Path>,
        skip: usize,
        height: Option<f64>,
        record: csv::ByteRecord,
    },
    Csv {
        csv: csv::Reader<File>,
        file: Arc<Path>,
        columns: CsvColumns,
        height: Option<f64>,
        record: csv::ByteRecord,
    },
    Cat9 {
        root: PathBuf,
        files: std::vec::IntoIter<PathBuf>,
        height: Option<f64>,
    },
}

/// Column positions of the project's CSV, by scheme landmark.
struct CsvColumns {
    fields: usize,
    image: usize,
    height: Option<usize>,
    /// `(x column, y column)` per scheme landmark.
    landmarks: Vec<(usize, usize)>,
    names: Vec<String>,
}

impl fmt::Debug for LandmarkReader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LandmarkReader")
            .field("path", &self.path)
            .field("total", &self.total)
            .finish_non_exhaustive()
    }
}

fn csv_reader(path: &Path) -> Result<csv::Reader<File>, DatasetError> {
    let file = File::open(path).map_err(|e| DatasetError::io(path, e))?;
    Ok(csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .buffer_capacity(1 << 16)
        .from_reader(file))
}

fn csv_error(path: &Path, e: csv::Error) -> DatasetError {
    match e.into_kind() {
        csv::ErrorKind::Io(source) => DatasetError::io(path, source),
        other => DatasetError::Input {
            path: path.to_path_buf(),
            message: format!("{other:?}"),
        },
    }
}

/// The header of a CSV file, trimmed.
fn read_header(path: &Path) -> Result<Vec<String>, DatasetError> {
    let mut csv = csv_reader(path)?;
    let header = csv.byte_headers().map_err(|e| csv_error(path, e))?;
    Ok(header
        .iter()
        .map(|h| String::from_utf8_lossy(h).trim().to_string())
        .collect())
}

/// The names of the columns the project's CSV has for `scheme`: `<name>_x`, `<name>_y`.
pub fn csv_landmark_columns(scheme: &LandmarkScheme) -> Vec<String> {
    scheme
        .landmarks
        .iter()
        .flat_map(|l| [format!("{}_x", l.name), format!("{}_y", l.name)])
        .collect()
}

/// The first of `schemes` whose landmark columns are exactly those of the CSV at `path`
/// (used when a `csv` input is given without a scheme).
pub fn csv_scheme_from_header<'a>(
    path: &Path,
    schemes: &'a [LandmarkScheme],
) -> Result<&'a LandmarkScheme, DatasetError> {
    let header = read_header(path)?;
    let mut cols: Vec<&str> = header
        .iter()
        .map(String::as_str)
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
    let names: Vec<&str> = schemes.iter().map(|s| s.name.as_str()).collect();
    Err(DatasetError::Input {
        path: path.to_path_buf(),
        message: format!(
            "the header's landmark columns match none of the model's schemes ({}); pass --scheme",
            names.join(", ")
        ),
    })
}

fn parse_number(bytes: &[u8]) -> Result<f64, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "not UTF-8".to_string())?;
    let text = text.trim();
    let v: f64 = text
        .parse()
        .map_err(|_| format!("not a number: {text:?}"))?;
    if !v.is_finite() {
        return Err(format!("not finite: {text:?}"));
    }
    Ok(v)
}

fn field_text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).trim().to_string()
}

fn parse_height(bytes: &[u8]) -> Result<f64, String> {
    let h = parse_number(bytes)?;
    if h <= 0.0 {
        return Err(format!("image height must be positive, got {h}"));
    }
    Ok(h)
}

impl LandmarkReader {
    /// Opens `path` as `format` for fitting with `scheme`. Header problems (unknown, missing or
    /// duplicate columns), a scheme that does not fit the format, or an unreadable file are
    /// fatal here; problems of single rows are reported per row. `image_height` is the fallback
    /// height (`--image-height`).
    pub fn open(
        path: &Path,
        format: InputFormat,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        if let Some(h) = image_height
            && !(h.is_finite() && h > 0.0)
        {
            return Err(DatasetError::Options {
                message: format!("--image-height must be a positive number, got {h}"),
            });
        }
        let input_err = |message: String| DatasetError::Input {
            path: path.to_path_buf(),
            message,
        };
        let file: Arc<Path> = Arc::from(path);
        let (kind, total) = match format {
            InputFormat::Cafm15 => {
                if scheme.len() > CAFM15_PAIRS || scheme.is_empty() {
                    return Err(input_err(format!(
                        "cafm15 rows give {CAFM15_PAIRS} landmarks; scheme {} has {}",
                        scheme.name,
                        scheme.len()
                    )));
                }
                let mut csv = csv_reader(path)?;
                csv.byte_headers().map_err(|e| csv_error(path, e))?;
                let kind = ReaderKind::Cafm15 {
                    csv,
                    file,
                    skip: CAFM15_PAIRS - scheme.len(),
                    height: image_height,
                    record: csv::ByteRecord::new(),
                };
                (kind, None)
            }
            InputFormat::Csv => {
                let mut csv = csv_reader(path)?;
                let header = csv.byte_headers().map_err(|e| csv_error(path, e))?.clone();
                let columns = CsvColumns::from_header(&header, scheme).map_err(input_err)?;
                let kind = ReaderKind::Csv {
                    csv,
                    file,
                    columns,
                    height: image_height,
                    record: csv::ByteRecord::new(),
                };
                (kind, None)
            }
            InputFormat::Cat9 => {
                if scheme.len() != CAT9_POINTS {
                    return Err(input_err(format!(
                        "cat9 files give {CAT9_POINTS} landmarks; scheme {} has {}",
                        scheme.name,
                        scheme.len()
                    )));
                }
                let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
                let (root, files) = if meta.is_dir() {
                    let mut files = Vec::new();
                    collect_cat_files(path, &mut files)?;
                    // Sorted by path so every run sees the same order.
                    files.sort_unstable();
                    (path.to_path_buf(), files)
                } else {
                    let root = path.parent().map(Path::to_path_buf).unwrap_or_default();
                    (root, vec![path.to_path_buf()])
                };
                let total = files.len() as u64;
                let kind = ReaderKind::Cat9 {
                    root,
                    files: files.into_iter(),
                    height: image_height,
                };
                (kind, Some(total))
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            kind,
            total,
        })
    }

    /// The number of rows, when known before reading (a `cat9` folder).
    pub fn total_rows(&self) -> Option<u64> {
        self.total
    }

    /// Size of the input in bytes and how far reading has got, for progress of CSV inputs.
    pub fn byte_progress(&self) -> Option<u64> {
        match &self.kind {
            ReaderKind::Cafm15 { csv, .. } | ReaderKind::Csv { csv, .. } => {
                Some(csv.position().byte())
            }
            ReaderKind::Cat9 { .. } => None,
        }
    }

    /// The input's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

fn collect_cat_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), DatasetError> {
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

impl CsvColumns {
    fn from_header(header: &csv::ByteRecord, scheme: &LandmarkScheme) -> Result<Self, String> {
        let mut by_name: HashMap<String, usize> = HashMap::new();
        for (i, raw) in header.iter().enumerate() {
            let name = field_text(raw);
            if by_name.insert(name.clone(), i).is_some() {
                return Err(format!("duplicate column {name:?} (column {})", i + 1));
            }
        }
        let wanted = csv_landmark_columns(scheme);
        // In header order, so the error names the first unknown column.
        for (i, raw) in header.iter().enumerate() {
            let name = field_text(raw);
            if name != "image" && name != "image_height" && !wanted.contains(&name) {
                return Err(format!(
                    "unknown column {name:?} (column {}): scheme {} has no such landmark",
                    i + 1,
                    scheme.name
                ));
            }
        }
        let find = |name: &str| {
            by_name
                .get(name)
                .copied()
                .ok_or_else(|| format!("missing column {name:?} (scheme {})", scheme.name))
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

impl Iterator for LandmarkReader {
    type Item = Result<InputRow, DatasetError>;

    fn next(&mut self) -> Option<Self::Item> {
        let path = &self.path;
        match &mut self.kind {
            ReaderKind::Cafm15 {
                csv,
                file,
                skip,
                height,
                record,
            } => match csv.read_byte_record(record) {
                Err(e) => Some(Err(csv_error(path, e))),
                Ok(false) => None,
                Ok(true) => Some(Ok(cafm15_row(record, file, *skip, *height))),
            },
            ReaderKind::Csv {
                csv,
                file,
                columns,
                height,
                record,
            } => match csv.read_byte_record(record) {
                Err(e) => Some(Err(csv_error(path, e))),
                Ok(false) => None,
                Ok(true) => Some(Ok(csv_row(record, file, columns, *height))),
            },
            ReaderKind::Cat9 {
                root,
                files,
                height,
            } => files.next().map(|f| Ok(cat9_row(root, &f, *height))),
        }
    }
}

fn line_of(record: &csv::ByteRecord) -> u64 {
    record.position().map_or(0, |p| p.line())
}

fn fallback_height(option: Option<f64>) -> (Option<f64>, HeightSource) {
    match option {
        Some(h) => (Some(h), HeightSource::Option),
        None => (None, HeightSource::None),
    }
}

fn cafm15_row(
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
            let mut xy = [0.0; 2];
            for (c, v) in xy.iter_mut().enumerate() {
                let col = 1 + 2 * pair + c;
                *v = parse_number(&record[col]).map_err(|m| {
                    let axis = if c == 0 { 'x' } else { 'y' };
                    fail(Some(format!("field {} ({axis}{})", col + 1, pair + 1)), m)
                })?;
            }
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

fn csv_row(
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

fn cat9_row(root: &Path, cat: &Path, option_height: Option<f64>) -> InputRow {
    let image_path = cat.with_extension("");
    let image = image_path
        .strip_prefix(root)
        .unwrap_or(&image_path)
        .components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/");
    let fail = |field: Option<String>, message: String| RowFailure {
        file: cat.to_path_buf(),
        line: 1,
        field,
        message,
    };
    let mut height = fallback_height(option_height);
    let points = (|| {
        if image_path.is_file() {
            let (_, h) = jpeg_size(&image_path)
                .map_err(|e| fail(None, format!("image {}: {e}", image_path.display())))?;
            height = (Some(f64::from(h)), HeightSource::Jpeg);
        }
        let text = std::fs::read_to_string(cat).map_err(|e| fail(None, e.to_string()))?;
        let tokens: Vec<&str> = text.split_ascii_whitespace().collect();
        let count = tokens
            .first()
            .ok_or_else(|| fail(None, "empty file".into()))?;
        if *count != "9" {
            return Err(fail(
                Some("field 1 (point count)".into()),
                format!("expected 9, found {count:?}"),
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
            let mut xy = [0.0; 2];
            for (c, v) in xy.iter_mut().enumerate() {
                let i = 1 + 2 * p + c;
                *v = parse_number(tokens[i].as_bytes()).map_err(|m| {
                    let axis = if c == 0 { 'x' } else { 'y' };
                    fail(Some(format!("field {} ({axis}{})", i + 1, p + 1)), m)
                })?;
            }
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
