//! Landmark readers: the released dataset's CSV (`cafm15`), the CAT dataset's `.jpg.cat` files
//! (`cat9`) and the project's own CSV (`csv`). Each yields rows in input order with landmark
//! positions in image pixels (origin top-left, y down); a malformed row becomes a
//! [`RowFailure`](crate::RowFailure), never a fatal error.
//!
//! [`LandmarkInput`] opens an input once and holds what looking at its first lines read
//! (format detection, the scheme a header names), so a pipe is read whole by the reader made
//! from it. CSV inputs may be quoted, start with a UTF-8 byte-order mark and end their lines
//! with LF, CRLF or CR alone.

mod cafm15;
mod cat9;
mod cells;
mod header;
mod lines;
mod project_csv;
mod reader;
mod source;

use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;

use crate::error::{DatasetError, RowFailure};
pub use crate::format::InputFormat;

pub(crate) use header::scheme_matching;
pub(crate) use lines::line_ends;
pub use project_csv::csv_landmark_columns;
pub use reader::LandmarkReader;
pub use source::LandmarkInput;

/// Number of landmark pairs in a row of the released dataset's CSV.
pub const CAFM15_PAIRS: usize = 15;
/// Number of points in a CAT dataset `.cat` file.
pub const CAT9_POINTS: usize = 9;

impl InputFormat {
    /// Guesses the format of the input at `path` ([`LandmarkInput::detect`] tells the rules).
    ///
    /// On a pipe the bytes read here are gone for the next reader of the path: open the input
    /// once with [`LandmarkInput::open`] and detect, choose the scheme and read through it.
    pub fn detect(path: &Path) -> Result<Self, DatasetError> {
        LandmarkInput::open(path)?.detect()
    }
}

impl FromStr for InputFormat {
    type Err = DatasetError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| DatasetError::UnknownFormat {
                name: s.to_string(),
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
    /// The run's `image_height` option.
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

impl InputRow {
    /// The row's landmarks in the y-up image frame the fitter sees; `None` when its points
    /// did not parse.
    pub(crate) fn observed(&self) -> Option<cafm_fit::Landmarks> {
        let points = self.points.as_ref().ok()?;
        let frame = cafm_camera::ImageFrame {
            height: self.height,
        };
        Some(cafm_fit::Landmarks::new(
            points
                .iter()
                .map(|p| p.map(|q| frame.from_pixel(q)))
                .collect(),
        ))
    }
}

/// The first of `schemes` whose landmark columns are exactly those of the CSV at `path`
/// (used when a `csv` input is given without a scheme). On a pipe, see
/// [`LandmarkInput::scheme_from_header`].
pub fn csv_scheme_from_header<'a>(
    path: &Path,
    schemes: &'a [cafm_model::LandmarkScheme],
) -> Result<&'a cafm_model::LandmarkScheme, DatasetError> {
    LandmarkInput::open(path)?.scheme_from_header(schemes)
}
