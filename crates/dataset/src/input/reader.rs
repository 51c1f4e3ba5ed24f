//! [`LandmarkReader`]: a streaming reader of one landmark input, yielding rows in input order.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use cafm_model::LandmarkScheme;

use super::cafm15::{self, cafm15_row};
use super::cat9::{cat9_row, collect_cat_files};
use super::cells::{check_height, field_text};
use super::header::{self, not_recognised};
use super::lines::line_ends;
use super::project_csv::{CsvColumns, csv_row};
use super::source::{LandmarkInput, MAX_HEADER_BYTES, Source};
use super::{CAT9_POINTS, InputFormat, InputRow};
use crate::error::DatasetError;
use crate::problems::HeaderProblem;

/// A streaming reader of one landmark input, yielding rows in input order.
pub struct LandmarkReader {
    path: PathBuf,
    kind: ReaderKind,
    total: Option<u64>,
    header: bool,
}

/// The records of a CSV input (`cafm15` or `csv`).
struct Records {
    csv: csv::Reader<Source>,
    file: Arc<Path>,
    /// The run's fallback image height.
    height: Option<f64>,
    record: csv::ByteRecord,
    /// The first row, read at open time to prove the input is not empty.
    pending: Option<csv::ByteRecord>,
}

impl Records {
    /// The row read at open time, then the CSV's next records (`false` at the end).
    fn next(&mut self) -> csv::Result<bool> {
        match self.pending.take() {
            Some(r) => {
                self.record = r;
                Ok(true)
            }
            None => self.csv.read_byte_record(&mut self.record),
        }
    }
}

/// How a CSV input's records become rows.
enum Layout {
    /// `cafm15`: the pairs per row before the scheme's are skipped.
    Cafm15 { skip: usize },
    /// `csv`: columns by name.
    Project(CsvColumns),
}

enum ReaderKind {
    Csv {
        records: Records,
        layout: Layout,
    },
    Cat9 {
        root: PathBuf,
        files: std::vec::IntoIter<PathBuf>,
        height: Option<f64>,
    },
}

impl fmt::Debug for LandmarkReader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LandmarkReader")
            .field("path", &self.path)
            .field("total", &self.total)
            .finish_non_exhaustive()
    }
}

/// A CSV reader over `source` (through [`line_ends`]); the first line is read as a record
/// like any other (the readers decide whether it is a header).
fn csv_reader(source: Source) -> csv::Reader<Source> {
    let filtered: Source = Box::new(line_ends(source));
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .buffer_capacity(1 << 16)
        .from_reader(filtered)
}

/// The fatal error of a CSV parser's failure.
pub(crate) fn csv_error(path: &Path, e: csv::Error) -> DatasetError {
    let line = e.position().map(|p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(source) => DatasetError::io(path, source),
        csv::ErrorKind::Utf8 { pos, err } => DatasetError::NotUtf8 {
            path: path.to_path_buf(),
            line: pos.map_or(0, |p| p.line()),
            field: err.field() + 1,
        },
        other => DatasetError::MalformedCsv {
            path: path.to_path_buf(),
            line,
            detail: format!("{other:?}"),
        },
    }
}

impl LandmarkInput {
    /// The reader of the input as `format` for fitting with `scheme` (see
    /// [`LandmarkReader::open`]).
    pub fn reader(
        self,
        format: InputFormat,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<LandmarkReader, DatasetError> {
        check_height(image_height)?;
        if format == InputFormat::Cat9 {
            return LandmarkReader::open_cat9(self.path(), scheme, image_height);
        }
        let (path, source) = self.into_source()?;
        LandmarkReader::from_source(&path, source, format, scheme, image_height)
    }
}

impl LandmarkReader {
    /// Opens `path` as `format` for fitting with `scheme`. Header problems (unknown, missing or
    /// duplicate columns, a header that does not fit the format), a scheme that does not fit
    /// the format, an empty input (no rows: an empty file, a header only, a folder without
    /// `.cat` files) or an unreadable file are fatal here, before anything is written;
    /// problems of single rows are reported per row. `image_height` is the fallback height
    /// (the run's `image_height` option).
    ///
    /// A `cafm15` file may or may not have a header line: the first line is a row when its
    /// 30 coordinates are all numbers, else a header ([`Self::has_header`] says which).
    ///
    /// To detect the format or choose the scheme of a pipe first, read it through
    /// [`LandmarkInput`] instead.
    pub fn open(
        path: &Path,
        format: InputFormat,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        LandmarkInput::open(path)?.reader(format, scheme, image_height)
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
            None => header::classify(&bytes[..bytes.len().min(MAX_HEADER_BYTES)])
                .map_err(|p| not_recognised(name, p))?,
        };
        if format == InputFormat::Cat9 {
            return Err(DatasetError::Cat9NotAByteStream);
        }
        Self::from_source(
            name,
            Box::new(io::Cursor::new(bytes)),
            format,
            scheme,
            image_height,
        )
    }

    pub(crate) fn from_source(
        path: &Path,
        source: Source,
        format: InputFormat,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        check_height(image_height)?;
        let file: Arc<Path> = Arc::from(path);
        let mut csv = csv_reader(source);
        let mut first = csv::ByteRecord::new();
        if !csv
            .read_byte_record(&mut first)
            .map_err(|e| csv_error(path, e))?
        {
            return Err(not_recognised(path, HeaderProblem::Empty));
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
                Err(DatasetError::NoRows {
                    path: path.to_path_buf(),
                })
            }
        };
        let (layout, header, pending) = match format {
            InputFormat::Cafm15 => {
                let (skip, header) = cafm15::layout(path, &fields, scheme)?;
                let pending = if header { next_row(&mut csv)? } else { first };
                (Layout::Cafm15 { skip }, header, pending)
            }
            InputFormat::Cat9 => return Err(DatasetError::Cat9NotAByteStream),
            InputFormat::Csv => {
                if !fields.iter().any(|f| f == "image" || f.ends_with("_x")) {
                    return Err(not_recognised(
                        path,
                        HeaderProblem::NoImageColumn(header::found(&fields)),
                    ));
                }
                let columns = CsvColumns::from_header(&first, scheme).map_err(|problem| {
                    DatasetError::Column {
                        path: path.to_path_buf(),
                        problem,
                    }
                })?;
                (Layout::Project(columns), true, next_row(&mut csv)?)
            }
        };
        let records = Records {
            csv,
            file,
            height: image_height,
            record: csv::ByteRecord::new(),
            pending: Some(pending),
        };
        Ok(Self {
            path: path.to_path_buf(),
            kind: ReaderKind::Csv { records, layout },
            total: None,
            header,
        })
    }

    pub(crate) fn open_cat9(
        path: &Path,
        scheme: &LandmarkScheme,
        image_height: Option<f64>,
    ) -> Result<Self, DatasetError> {
        check_height(image_height)?;
        if scheme.len() != CAT9_POINTS {
            return Err(DatasetError::SchemeDoesNotFit {
                path: path.to_path_buf(),
                format: InputFormat::Cat9,
                given: CAT9_POINTS,
                scheme: scheme.name.clone(),
                landmarks: scheme.len(),
            });
        }
        let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
        let (root, files) = if meta.is_dir() {
            let mut files = Vec::new();
            collect_cat_files(path, &mut files)?;
            if files.is_empty() {
                return Err(DatasetError::NoCatFiles {
                    path: path.to_path_buf(),
                });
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
            ReaderKind::Csv { records, .. } => Some(records.csv.position().byte()),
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
            ReaderKind::Csv {
                layout: Layout::Cafm15 { .. },
                ..
            } => InputFormat::Cafm15,
            ReaderKind::Csv { .. } => InputFormat::Csv,
            ReaderKind::Cat9 { .. } => InputFormat::Cat9,
        }
    }
}

impl Iterator for LandmarkReader {
    type Item = Result<InputRow, DatasetError>;

    fn next(&mut self) -> Option<Self::Item> {
        let read = match &mut self.kind {
            ReaderKind::Csv { records, layout } => records.next().map(|more| {
                more.then(|| {
                    let (r, file, h) = (&records.record, &records.file, records.height);
                    match layout {
                        Layout::Cafm15 { skip } => cafm15_row(r, file, *skip, h),
                        Layout::Project(columns) => csv_row(r, file, columns, h),
                    }
                })
            }),
            ReaderKind::Cat9 {
                root,
                files,
                height,
            } => return files.next().map(|f| Ok(cat9_row(root, &f, *height))),
        };
        match read {
            Err(e) => Some(Err(csv_error(&self.path, e))),
            Ok(row) => row.map(Ok),
        }
    }
}
