//! The rows an evaluation reads: one annotated image in pixels.

use std::path::PathBuf;

use cafm_dataset::{DatasetError, InputRow};

use crate::error::EvalError;

/// One annotated image, in pixels (origin top-left, y down), as a reader yields it.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Image name.
    pub image: String,
    /// The file the row came from.
    pub file: PathBuf,
    /// 1-based line in that file.
    pub line: u64,
    /// Image height, if known (for the y-up frame; errors do not depend on it).
    pub height: Option<f64>,
    /// One entry per scheme landmark (`None` = missing), or why the row is malformed.
    pub points: Result<Vec<Option<[f64; 2]>>, String>,
}

impl From<InputRow> for Sample {
    fn from(r: InputRow) -> Self {
        Self {
            image: r.image,
            file: r.file.to_path_buf(),
            line: r.line,
            height: r.height,
            points: r.points.map_err(|f| f.to_string()),
        }
    }
}

/// Reads every row of a landmark reader (`cafm_dataset::LandmarkReader`) into memory.
/// Malformed rows are kept with their reason; a read error of the input is fatal.
pub fn read_samples(
    reader: impl Iterator<Item = Result<InputRow, DatasetError>>,
) -> Result<Vec<Sample>, EvalError> {
    reader
        .map(|r| r.map(Sample::from).map_err(EvalError::from))
        .collect()
}
