//! Landmark readers: the released dataset's CSV (`cafm15`), the CAT dataset's `.jpg.cat` files
//! (`cat9`) and the project's own CSV (`csv`). Each yields rows in input order with landmark
//! positions in image pixels (origin top-left, y down); a malformed row becomes a
//! [`RowFailure`], never a fatal error.

use std::collections::HashMap;
use std::fmt;
use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::{Arc, Mutex};

use cafm_model::LandmarkScheme;

use crate::error::{DatasetError, RowFailure};
use crate::jpeg::{jpeg_size, jpeg_size_from};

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
    /// `image` column and some `*_x` column is `csv`; a CSV whose first line has the 31
    /// fields of `cafm15` (a header, or already a data row) is `cafm15`. Anything else (an
    /// empty file, UTF-16, tab-separated or upper-case columns, …) is an error saying that
    /// the header was not recognised and what was expected.
    ///
    /// On a pipe (`--landmarks <(cat f.csv)`) the bytes read here are kept and handed to
    /// the next reader of the same path, so detection consumes nothing.
    pub fn detect(path: &Path) -> Result<Self, DatasetError> {
        let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
        if meta.is_dir() || path.extension().is_some_and(|e| e == "cat") {
            return Ok(Self::Cat9);
        }
        let lines = peek_lines(path, 2)?;
        classify(&lines).map_err(|m| not_recognised(path, &m))
    }
}

/// What the readers expect, shown when a header is not recognised.
const EXPECTED_HEADERS: &str = "expected a comma-separated UTF-8 header: \
    `image,<landmark>_x,<landmark>_y,…[,image_height]` (format csv, lower-case landmark \
    names of the scheme) or the 31 fields `image,x1,y1,…,x15,y15` of format cafm15 \
    (a header line or directly the first row)";

fn not_recognised(path: &Path, found: &str) -> DatasetError {
    DatasetError::Input {
        path: path.to_path_buf(),
        message: format!("the header was not recognised ({found}); {EXPECTED_HEADERS}"),
    }
}

/// The fields of a first line: UTF-8 (a BOM dropped), split at commas, trimmed, or why
/// it cannot be a header.
fn header_fields(line: &[u8]) -> Result<Vec<String>, String> {
    if line.is_empty() {
        return Err("the file is empty".into());
    }
    if line.starts_with(&[0xFF, 0xFE]) || line.starts_with(&[0xFE, 0xFF]) || line.contains(&0) {
        return Err("the file looks like UTF-16; save it as UTF-8".into());
    }
    let line = line.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(line);
    let text = std::str::from_utf8(line).map_err(|_| "the first line is not UTF-8".to_string())?;
    let text = text.trim_end_matches(['\r', '\n']);
    if text.trim().is_empty() {
        return Err("the first line is empty".into());
    }
    Ok(text.split(',').map(|f| f.trim().to_string()).collect())
}

/// Whether header fields name the project's CSV columns.
fn is_ours(fields: &[String]) -> bool {
    fields.iter().any(|h| h == "image") && fields.iter().any(|h| h.ends_with("_x"))
}

/// Whether a cafm15 first line is a data row: 31 fields, all but the first numbers.
fn is_cafm15_data(fields: &[String]) -> bool {
    fields.len() == 1 + 2 * CAFM15_PAIRS && fields[1..].iter().all(|f| f.parse::<f64>().is_ok())
}

/// The format the first lines announce (see [`InputFormat::detect`]): the project's
/// columns are `csv`; a first line of 31 fields, or a header of another width followed
/// by a 31-field row of numbers, is `cafm15`.
fn classify(prefix: &[u8]) -> Result<InputFormat, String> {
    let mut lines = prefix.split_inclusive(|&b| b == b'\n');
    let fields = header_fields(lines.next().unwrap_or_default())?;
    if is_ours(&fields) {
        return Ok(InputFormat::Csv);
    }
    if fields.len() == 1 + 2 * CAFM15_PAIRS {
        return Ok(InputFormat::Cafm15);
    }
    if let Some(second) = lines.next()
        && header_fields(second).is_ok_and(|f| is_cafm15_data(&f))
    {
        return Ok(InputFormat::Cafm15);
    }
    Err(describe_fields(&fields))
}

/// The first 120 characters of header fields, comma-joined.
fn shown_fields(fields: &[String]) -> String {
    fields.join(",").chars().take(120).collect()
}

/// What a first line holds, with a hint for the usual mistakes.
fn describe_fields(fields: &[String]) -> String {
    let hint = if fields.len() == 1 && fields[0].contains('\t') {
        "; the fields are separated by tabs, not commas"
    } else if fields
        .iter()
        .any(|f| f.eq_ignore_ascii_case("image") && f != "image")
    {
        "; column names are lower-case"
    } else {
        ""
    };
    format!(
        "found {} field(s): {:?}{hint}",
        fields.len(),
        shown_fields(fields)
    )
}

/// Longest first line read while looking for the header: a real header is a few hundred
/// bytes, and `/dev/zero` has no newline at all.
const MAX_HEADER_BYTES: usize = 1 << 20;

/// Longest line any CSV reader accepts (a row is a few hundred bytes); longer is an error
/// instead of a buffer growing without bound.
const MAX_LINE_BYTES: usize = 16 << 20;

/// Largest `.cat` file read (one is about 60 bytes).
const MAX_CAT_BYTES: u64 = 64 << 10;

/// A landmark input opened for reading.
type Source = Box<dyn Read + Send>;

/// Bytes already read from a pipe (by [`InputFormat::detect`] or
/// [`csv_scheme_from_header`]) with the rest of the pipe, waiting for the next reader
/// of the same path. Regular files are simply opened again; a pipe cannot be.
struct Pending {
    path: PathBuf,
    prefix: Vec<u8>,
    rest: File,
}

static PENDING: Mutex<Vec<Pending>> = Mutex::new(Vec::new());

fn take_pending(path: &Path) -> Option<Pending> {
    let mut list = PENDING.lock().unwrap_or_else(|e| e.into_inner());
    let i = list.iter().position(|p| p.path == path)?;
    Some(list.swap_remove(i))
}

fn put_pending(p: Pending) {
    PENDING.lock().unwrap_or_else(|e| e.into_inner()).push(p);
}

/// Opens a CSV input: a regular file, or a pipe or device (with what detection already
/// read from it in front). A folder is an error.
fn open_source(path: &Path) -> Result<Source, DatasetError> {
    let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
    if meta.is_dir() {
        return Err(DatasetError::Input {
            path: path.to_path_buf(),
            message: "is a folder; a folder is read as format cat9 (*.jpg.cat files)".into(),
        });
    }
    if !meta.is_file()
        && let Some(p) = take_pending(path)
    {
        return Ok(Box::new(io::Cursor::new(p.prefix).chain(p.rest)));
    }
    let file = File::open(path).map_err(|e| DatasetError::io(path, e))?;
    Ok(Box::new(file))
}

/// The first `lines` lines of `path` (with their newlines; at most [`MAX_HEADER_BYTES`]).
/// From a pipe, everything read is kept for the next reader ([`Pending`]).
fn peek_lines(path: &Path, lines: usize) -> Result<Vec<u8>, DatasetError> {
    let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
    let regular = meta.is_file();
    let (mut buf, mut src) = match (!regular).then(|| take_pending(path)).flatten() {
        Some(p) => (p.prefix, p.rest),
        None => (
            Vec::new(),
            File::open(path).map_err(|e| DatasetError::io(path, e))?,
        ),
    };
    // Counted as bytes arrive, so a long first line costs one pass.
    let mut newlines = buf.iter().filter(|&&c| c == b'\n').count();
    let mut chunk = [0u8; 4096];
    let mut result = Ok(());
    while newlines < lines && buf.len() < MAX_HEADER_BYTES {
        match src.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => {
                newlines += chunk[..n].iter().filter(|&&c| c == b'\n').count();
                buf.extend_from_slice(&chunk[..n]);
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                result = Err(DatasetError::io(path, e));
                break;
            }
        }
    }
    let end = buf
        .iter()
        .enumerate()
        .filter(|(_, c)| **c == b'\n')
        .nth(lines - 1)
        .map_or(buf.len(), |(i, _)| i + 1);
    let head = buf[..end].to_vec();
    if !regular {
        put_pending(Pending {
            path: path.to_path_buf(),
            prefix: buf,
            rest: src,
        });
    }
    result?;
    if !head.contains(&b'\n') && head.len() >= MAX_HEADER_BYTES {
        return Err(not_recognised(
            path,
            &format!("no line break in the first {MAX_HEADER_BYTES} bytes"),
        ));
    }
    Ok(head)
}

/// A reader that fails (rather than buffering without bound) when a line grows longer
/// than [`MAX_LINE_BYTES`], as a file without newlines or `/dev/zero` would.
struct LineCap<R> {
    inner: R,
    since_newline: usize,
}

impl<R: Read> Read for LineCap<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        match buf[..n].iter().rposition(|&b| b == b'\n') {
            Some(i) => self.since_newline = n - 1 - i,
            None => self.since_newline += n,
        }
        if self.since_newline > MAX_LINE_BYTES {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("a line longer than {MAX_LINE_BYTES} bytes"),
            ));
        }
        Ok(n)
    }
}

impl InputFormat {
    /// Every format, in the order of [`InputFormat::NAMES`].
    pub const ALL: [InputFormat; 3] = [Self::Cafm15, Self::Cat9, Self::Csv];
    /// The names of [`InputFormat::ALL`] (`--format`, Python's `format=`).
    pub const NAMES: [&'static str; 3] = [Self::Cafm15.name(), Self::Cat9.name(), Self::Csv.name()];

    /// `cafm15`, `cat9` or `csv`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Cafm15 => "cafm15",
            Self::Cat9 => "cat9",
            Self::Csv => "csv",
        }
    }
}

impl fmt::Display for InputFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for InputFormat {
    type Err = DatasetError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| DatasetError::Options {
                message: format!("unknown format {s:?} (expected {})", Self::NAMES.join(", ")),
            })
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
    header: bool,
}

enum ReaderKind {
    Cafm15 {
        csv: csv::Reader<Source>,
        file: Arc<Path>,
        skip: usize,
        height: Option<f64>,
        record: csv::ByteRecord,
        /// The first row, read at open time to prove the input is not empty.
        pending: Option<csv::ByteRecord>,
    },
    Csv {
        csv: csv::Reader<Source>,
        file: Arc<Path>,
        columns: CsvColumns,
        height: Option<f64>,
        record: csv::ByteRecord,
        pending: Option<csv::ByteRecord>,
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

/// A CSV reader over `source`; the first line is read as a record like any other (the
/// readers decide whether it is a header).
fn csv_reader(source: Source) -> csv::Reader<Source> {
    let capped: Source = Box::new(LineCap {
        inner: source,
        since_newline: 0,
    });
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .buffer_capacity(1 << 16)
        .from_reader(capped)
}

fn csv_error(path: &Path, e: csv::Error) -> DatasetError {
    let line = e.position().map(|p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(source) => DatasetError::io(path, source),
        csv::ErrorKind::Utf8 { pos, err } => DatasetError::Input {
            path: path.to_path_buf(),
            message: format!(
                "line {}: field {} is not UTF-8",
                pos.map_or(0, |p| p.line()),
                err.field() + 1
            ),
        },
        other => DatasetError::Input {
            path: path.to_path_buf(),
            message: match line {
                Some(l) => format!("line {l}: malformed CSV ({other:?})"),
                None => format!("malformed CSV ({other:?})"),
            },
        },
    }
}

/// The header of a CSV file, trimmed, or "not recognised" when it is not one.
fn read_header(path: &Path) -> Result<Vec<String>, DatasetError> {
    let line = peek_lines(path, 1)?;
    header_fields(&line).map_err(|m| not_recognised(path, &m))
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
    if !header.iter().any(|h| h == "image" || h.ends_with("_x")) {
        return Err(not_recognised(
            path,
            &format!("no `image` column; {}", describe_fields(&header)),
        ));
    }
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
    /// duplicate columns, a header that does not fit the format), a scheme that does not fit
    /// the format, an empty input (no rows: an empty file, a header only, a folder without
    /// `.cat` files) or an unreadable file are fatal here, before anything is written;
    /// problems of single rows are reported per row. `image_height` is the fallback height
    /// (`--image-height`).
    ///
    /// A `cafm15` file may or may not have a header line: the first line is a row when its
    /// 30 coordinates are all numbers, else a header ([`Self::has_header`] says which).
    pub fn open(
        path: &Path,
        format: InputFormat,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        check_height(image_height)?;
        match format {
            InputFormat::Cafm15 | InputFormat::Csv => {
                let source = open_source(path)?;
                Self::from_source(path, source, format, scheme, image_height)
            }
            InputFormat::Cat9 => Self::open_cat9(path, scheme, image_height),
        }
    }

    /// A `csv` or `cafm15` input held in memory, read exactly as [`Self::open`] reads a file
    /// (`name` stands for the file in rows and errors). `format: None` detects it from the
    /// first line as [`InputFormat::detect`] does. The entry point of the CSV fuzz targets.
    pub fn from_bytes(
        name: &Path,
        bytes: Vec<u8>,
        format: Option<InputFormat>,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        check_height(image_height)?;
        let format = match format {
            Some(f) => f,
            None => classify(&bytes[..bytes.len().min(MAX_HEADER_BYTES)])
                .map_err(|m| not_recognised(name, &m))?,
        };
        if format == InputFormat::Cat9 {
            return Err(DatasetError::Options {
                message: "format cat9 is a folder of .cat files, not one byte stream; use \
                          InputRow::from_cat9_bytes"
                    .into(),
            });
        }
        Self::from_source(
            name,
            Box::new(io::Cursor::new(bytes)),
            format,
            scheme,
            image_height,
        )
    }

    fn from_source(
        path: &Path,
        source: Source,
        format: InputFormat,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        let input_err = |message: String| DatasetError::Input {
            path: path.to_path_buf(),
            message,
        };
        let file: Arc<Path> = Arc::from(path);
        let mut csv = csv_reader(source);
        let mut first = csv::ByteRecord::new();
        if !csv
            .read_byte_record(&mut first)
            .map_err(|e| csv_error(path, e))?
        {
            return Err(not_recognised(path, "the file is empty"));
        }
        let fields: Vec<String> = first.iter().map(field_text).collect();
        // The first data row: read now, so an input without rows fails before any output.
        let next_row = |csv: &mut csv::Reader<Source>| -> Result<csv::ByteRecord, DatasetError> {
            let mut r = csv::ByteRecord::new();
            if csv
                .read_byte_record(&mut r)
                .map_err(|e| csv_error(path, e))?
            {
                Ok(r)
            } else {
                Err(input_err(
                    "has a header but no rows: nothing to fit".to_string(),
                ))
            }
        };
        let (kind, header) = match format {
            InputFormat::Cafm15 => {
                if scheme.len() > CAFM15_PAIRS || scheme.is_empty() {
                    return Err(input_err(format!(
                        "cafm15 rows give {CAFM15_PAIRS} landmarks; scheme {} has {}",
                        scheme.name,
                        scheme.len()
                    )));
                }
                if is_ours(&fields) {
                    return Err(input_err(format!(
                        "the header names the project's csv columns ({}), which do not fit \
                         the format cafm15 (31 fields: image and 15 x,y pairs); use --format \
                         csv, or leave --format out to detect it",
                        shown_fields(&fields)
                    )));
                }
                // A first line of another width is a header (the released files' header
                // is not specified); its rows are checked one by one.
                let header = !is_cafm15_data(&fields);
                let pending = if header { next_row(&mut csv)? } else { first };
                let kind = ReaderKind::Cafm15 {
                    csv,
                    file,
                    skip: CAFM15_PAIRS - scheme.len(),
                    height: image_height,
                    record: csv::ByteRecord::new(),
                    pending: Some(pending),
                };
                (kind, header)
            }
            InputFormat::Csv => {
                if !fields.iter().any(|f| f == "image" || f.ends_with("_x")) {
                    return Err(not_recognised(
                        path,
                        &format!("no `image` column; {}", describe_fields(&fields)),
                    ));
                }
                let columns = CsvColumns::from_header(&first, scheme).map_err(input_err)?;
                let pending = next_row(&mut csv)?;
                let kind = ReaderKind::Csv {
                    csv,
                    file,
                    columns,
                    height: image_height,
                    record: csv::ByteRecord::new(),
                    pending: Some(pending),
                };
                (kind, true)
            }
            InputFormat::Cat9 => unreachable!("cat9 is opened by open_cat9"),
        };
        Ok(Self {
            path: path.to_path_buf(),
            kind,
            total: None,
            header,
        })
    }

    fn open_cat9(
        path: &Path,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        let input_err = |message: String| DatasetError::Input {
            path: path.to_path_buf(),
            message,
        };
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
            if files.is_empty() {
                return Err(input_err(
                    "the folder holds no .cat files (searched recursively): nothing to fit".into(),
                ));
            }
            // Sorted by path so every run sees the same order.
            files.sort_unstable();
            (path.to_path_buf(), files)
        } else {
            let root = path.parent().map(Path::to_path_buf).unwrap_or_default();
            (root, vec![path.to_path_buf()])
        };
        let total = files.len() as u64;
        Ok(Self {
            path: path.to_path_buf(),
            kind: ReaderKind::Cat9 {
                root,
                files: files.into_iter(),
                height: image_height,
            },
            total: Some(total),
            header: false,
        })
    }

    /// Whether the input's first line is a header (`false` for a headerless `cafm15` file,
    /// whose first line is already a row, and for `cat9`).
    pub fn has_header(&self) -> bool {
        self.header
    }

    /// One line for a run's description saying how the first line was taken, e.g.
    /// `first line: a header` or `first line: a row (no header: its 30 coordinates are
    /// numbers)`.
    pub fn header_description(&self) -> String {
        match (&self.kind, self.header) {
            (ReaderKind::Cat9 { .. }, _) => "one .cat file per row, no header".to_string(),
            (_, true) => "first line: a header".to_string(),
            (_, false) => {
                "first line: a row (no header: its 30 coordinates are numbers)".to_string()
            }
        }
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

    /// The format the input is read as (given, or detected by [`Self::from_bytes`]).
    pub fn format(&self) -> InputFormat {
        match &self.kind {
            ReaderKind::Cafm15 { .. } => InputFormat::Cafm15,
            ReaderKind::Csv { .. } => InputFormat::Csv,
            ReaderKind::Cat9 { .. } => InputFormat::Cat9,
        }
    }
}

/// Every `*.cat` entry under `dir`, recursively. Entries are listed whatever their type
/// (symlinks are followed when the tree is walked, not when listed), so that a FIFO or
/// device named `x.jpg.cat` becomes a failed row saying what it is, rather than being
/// opened (which would block on a FIFO) or silently dropped.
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
        return Err(format!(
            "{} bytes; a .cat file is one short line (at most {limit} bytes read)",
            meta.len()
        ));
    }
    let file = File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    file.take(limit)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    Ok(bytes)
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
                pending,
            } => match next_record(csv, record, pending) {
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
                pending,
            } => match next_record(csv, record, pending) {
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

/// The row read at open time, then the CSV's next records.
fn next_record(
    csv: &mut csv::Reader<Source>,
    record: &mut csv::ByteRecord,
    pending: &mut Option<csv::ByteRecord>,
) -> csv::Result<bool> {
    match pending.take() {
        Some(r) => {
            *record = r;
            Ok(true)
        }
        None => csv.read_byte_record(record),
    }
}

fn check_height(image_height: Option<f64>) -> Result<(), DatasetError> {
    match image_height {
        Some(h) if !(h.is_finite() && h > 0.0) => Err(DatasetError::Options {
            message: format!("--image-height must be a positive number, got {h}"),
        }),
        _ => Ok(()),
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
            Err(format!(
                "{} bytes; a .cat file is one short line (at most {MAX_CAT_BYTES} bytes read)",
                cat_bytes.len()
            ))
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
        let text = std::str::from_utf8(&bytes).map_err(|_| fail(None, "not UTF-8 text".into()))?;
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
