//! [`LandmarkInput`]: a landmark input opened once. A regular file can be opened again for
//! every look at it; a pipe or device cannot, so what a look reads from it is kept and put
//! in front of the rest for the reader.

use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use cafm_model::LandmarkScheme;

use super::InputFormat;
use super::header::{self, header_fields, not_recognised};
use super::lines::line_end;
use crate::error::DatasetError;
use crate::problems::HeaderProblem;

/// Longest first line read while looking for the header: a real header is a few hundred
/// bytes, and `/dev/zero` has no newline at all.
pub(crate) const MAX_HEADER_BYTES: usize = 1 << 20;

/// A landmark input opened for reading.
pub(crate) type Source = Box<dyn Read + Send>;

/// What the input is.
#[derive(Debug)]
enum Kind {
    /// A folder (format `cat9`).
    Folder,
    /// A regular file: opened afresh for each look.
    File,
    /// A pipe or device, read once: what the looks read (`prefix`) and the rest. Opened at
    /// the first look, so that a FIFO named `x.jpg.cat` is never opened.
    Stream(Option<(Vec<u8>, File)>),
}

/// A landmark input (a file, a folder of `.cat` files, a pipe such as `--landmarks <(cat f)`),
/// opened once: [`LandmarkInput::detect`] and [`LandmarkInput::scheme_from_header`] look at
/// its first lines, and [`LandmarkInput::reader`] reads it from its first byte however much
/// the looks read.
#[derive(Debug)]
pub struct LandmarkInput {
    path: PathBuf,
    kind: Kind,
}

impl LandmarkInput {
    /// The input at `path` (which must exist).
    pub fn open(path: &Path) -> Result<Self, DatasetError> {
        let meta = std::fs::metadata(path).map_err(|e| DatasetError::io(path, e))?;
        let kind = if meta.is_dir() {
            Kind::Folder
        } else if meta.is_file() {
            Kind::File
        } else {
            Kind::Stream(None)
        };
        Ok(Self {
            path: path.to_path_buf(),
            kind,
        })
    }

    /// The input's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Guesses the format: a folder or a `.cat` file is `cat9`; a CSV whose header has an
    /// `image` column and some `*_x` column is `csv`; a CSV whose first line has the 31
    /// fields of `cafm15` (a header, or already a data row) is `cafm15`. Anything else (an
    /// empty file, UTF-16, tab-separated or upper-case columns, …) is an error saying that
    /// the header was not recognised and what was expected.
    pub fn detect(&mut self) -> Result<InputFormat, DatasetError> {
        if matches!(self.kind, Kind::Folder) || self.path.extension().is_some_and(|e| e == "cat") {
            return Ok(InputFormat::Cat9);
        }
        let lines = self.first_lines(2)?;
        header::classify(&lines).map_err(|p| not_recognised(&self.path, p))
    }

    /// The first of `schemes` whose landmark columns are exactly those of this `csv` input's
    /// header (used when a `csv` input is given without a scheme).
    pub fn scheme_from_header<'a>(
        &mut self,
        schemes: &'a [LandmarkScheme],
    ) -> Result<&'a LandmarkScheme, DatasetError> {
        let line = self.first_lines(1)?;
        let fields = header_fields(&line).map_err(|p| not_recognised(&self.path, p))?;
        if !fields.iter().any(|h| h == "image" || h.ends_with("_x")) {
            return Err(not_recognised(
                &self.path,
                HeaderProblem::NoImageColumn(header::found(&fields)),
            ));
        }
        header::scheme_matching(
            &self.path,
            fields.iter().map(String::as_str),
            schemes,
            false,
        )
    }

    /// The input's bytes from its first one (what detection read included), for the reader;
    /// a folder has none.
    pub(crate) fn into_source(self) -> Result<(PathBuf, Source), DatasetError> {
        let source: Source = match self.kind {
            Kind::Folder => return Err(DatasetError::IsAFolder { path: self.path }),
            Kind::Stream(Some((prefix, rest))) => Box::new(io::Cursor::new(prefix).chain(rest)),
            Kind::Stream(None) | Kind::File => {
                Box::new(File::open(&self.path).map_err(|e| DatasetError::io(&self.path, e))?)
            }
        };
        Ok((self.path, source))
    }

    /// The first `lines` lines (with their line ends; at most [`MAX_HEADER_BYTES`]). A line
    /// ends at LF, CRLF or a CR alone. From a pipe, everything read is kept for the reader.
    fn first_lines(&mut self, lines: usize) -> Result<Vec<u8>, DatasetError> {
        let path = &self.path;
        let (mut buf, mut src) = match &mut self.kind {
            Kind::Folder => return Err(DatasetError::IsAFolder { path: path.clone() }),
            Kind::Stream(held) => match held.take() {
                Some(h) => h,
                None => (Vec::new(), open(path)?),
            },
            Kind::File => (Vec::new(), open(path)?),
        };
        let mut chunk = [0u8; 4096];
        let mut result = Ok(());
        while line_end(&buf, lines).is_none() && buf.len() < MAX_HEADER_BYTES {
            match src.read(&mut chunk) {
                Ok(0) => break,
                Ok(n) => buf.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    result = Err(DatasetError::io(path, e));
                    break;
                }
            }
        }
        let end = line_end(&buf, lines).unwrap_or(buf.len());
        let head = buf[..end].to_vec();
        if let Kind::Stream(held) = &mut self.kind {
            *held = Some((buf, src));
        }
        result?;
        if line_end(&head, 1).is_none() && head.len() >= MAX_HEADER_BYTES {
            return Err(not_recognised(
                path,
                HeaderProblem::NoLineBreak {
                    limit: MAX_HEADER_BYTES,
                },
            ));
        }
        Ok(head)
    }
}

fn open(path: &Path) -> Result<File, DatasetError> {
    File::open(path).map_err(|e| DatasetError::io(path, e))
}
