//! The errors of a dataset run: [`DatasetError`] (fatal, before anything is written) and
//! [`RowFailure`] (one row, written to `params.csv` as its `reason`).

use std::fmt;
use std::path::PathBuf;

use cafm_atomic::GuardError;
use cafm_fit::FitError;
use cafm_mesh::MeshError;
use cafm_model::ModelError;

use crate::format::InputFormat;
use crate::problems::{ColumnProblem, GroupProblem, HeaderProblem, Occupant};
use crate::quote::quoted;
use crate::run_option::RunOption;

/// What the readers expect, shown when a header is not recognised.
pub(crate) const EXPECTED_HEADERS: &str = "expected a comma-separated UTF-8 header: \
    `image,<landmark>_x,<landmark>_y,…[,image_height]` (format csv, lower-case landmark \
    names of the scheme) or the 31 fields `image,x1,y1,…,x15,y15` of format cafm15 \
    (a header line or directly the first row)";

/// Fatal errors of a dataset run: each stops the run before any output is renamed into place.
///
/// Problems with a single row are not errors of this kind: they become a [`RowFailure`] and the
/// row is reported as `failed` while the rest is fitted. The messages speak of options by
/// their field names ([`RunOption`]); [`DatasetError::options`] says which ones an error is
/// about, so a command line can name its flags.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A CSV input's first line is not a header the readers know.
    #[error("{path}: the header was not recognised ({problem}); {EXPECTED_HEADERS}")]
    HeaderNotRecognised {
        /// The landmark file.
        path: PathBuf,
        /// What was found instead.
        problem: HeaderProblem,
    },
    /// A folder was given where a CSV file is read.
    #[error("{path}: is a folder; a folder is read as format cat9 (*.jpg.cat files)")]
    IsAFolder {
        /// The folder.
        path: PathBuf,
    },
    /// A CSV input has a header and nothing else.
    #[error("{path}: has a header but no rows: nothing to fit")]
    NoRows {
        /// The landmark file.
        path: PathBuf,
    },
    /// A `cat9` folder holds no `.cat` file.
    #[error("{path}: the folder holds no .cat files (searched recursively): nothing to fit")]
    NoCatFiles {
        /// The folder.
        path: PathBuf,
    },
    /// A `csv` header's columns do not fit the scheme.
    #[error("{path}: {problem}")]
    Column {
        /// The landmark file.
        path: PathBuf,
        /// Which column and what is wrong with it.
        problem: ColumnProblem,
    },
    /// A `csv` header's landmark columns are those of none of the model's schemes.
    #[error(
        "{path}: the header's landmark columns{} match none of the model's schemes ({}); \
         choose the scheme",
        if *without_group { " (without the group column)" } else { "" },
        schemes.join(", ")
    )]
    NoSchemeMatches {
        /// The landmark file.
        path: PathBuf,
        /// The model's schemes, by name.
        schemes: Vec<String>,
        /// Whether the group column was left out of the comparison.
        without_group: bool,
    },
    /// The scheme has more landmarks than the format gives (or none).
    #[error(
        "{path}: {format} {} give {given} landmarks; scheme {scheme} has {landmarks}",
        if *format == InputFormat::Cat9 { "files" } else { "rows" }
    )]
    SchemeDoesNotFit {
        /// The landmark input.
        path: PathBuf,
        /// Its format.
        format: InputFormat,
        /// Landmarks per row of the format.
        given: usize,
        /// The scheme's name.
        scheme: String,
        /// The scheme's landmark count.
        landmarks: usize,
    },
    /// A file with the project's csv header read as `cafm15`.
    #[error(
        "{path}: the header names the project's csv columns ({header}), which do not fit the \
         format cafm15 (31 fields: image and 15 x,y pairs); read it as format csv, or let the \
         format be detected"
    )]
    CsvHeaderAsCafm15 {
        /// The landmark file.
        path: PathBuf,
        /// The header's first 120 characters.
        header: String,
    },
    /// A CSV field is not UTF-8.
    #[error("{path}: line {line}: field {field} is not UTF-8")]
    NotUtf8 {
        /// The landmark file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based field.
        field: usize,
    },
    /// The CSV parser gave up on the input.
    #[error(
        "{path}: {}malformed CSV ({detail})",
        line.map(|l| format!("line {l}: ")).unwrap_or_default()
    )]
    MalformedCsv {
        /// The landmark file.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<u64>,
        /// The parser's account.
        detail: String,
    },
    /// `cat9` asked of a reader of one byte stream ([`crate::LandmarkReader::from_bytes`]).
    #[error(
        "invalid options: format cat9 is a folder of .cat files, not one byte stream; use \
         InputRow::from_cat9_bytes"
    )]
    Cat9NotAByteStream,
    /// A format name that is not one of [`InputFormat::NAMES`].
    #[error(
        "invalid options: unknown format {} (expected {})",
        quoted(name),
        InputFormat::NAMES.join(", ")
    )]
    UnknownFormat {
        /// The name given.
        name: String,
    },
    /// An `outputs` item that is not one of the outputs.
    #[error(
        "invalid options: unknown output {} (expected params, projected, landmarks, cafm, \
         uncertainty, meshes-obj, meshes-ply, meshes-glb or overlays)",
        quoted(name)
    )]
    UnknownOutput {
        /// The item given.
        name: String,
    },
    /// Two mesh formats asked for.
    #[error("invalid options: only one meshes-* output may be chosen")]
    TwoMeshOutputs,
    /// The `overlays` output of a build without the feature `overlays`.
    #[error("invalid options: the overlays output needs cafm-dataset's feature `overlays`")]
    OverlaysNotBuilt,
    /// The `texture` output of a build without the feature `texture`.
    #[error("invalid options: the texture output needs cafm-dataset's feature `texture`")]
    TextureNotBuilt,
    /// A texture size outside what a run makes.
    #[error("invalid options: a texture size of {size} texels is outside {min}..={max}")]
    TextureSize {
        /// The size asked for.
        size: u32,
        /// The smallest.
        min: u32,
        /// The largest.
        max: u32,
    },
    /// Textures of this size on this many workers need more memory than the budget.
    #[error(
        "invalid options: {size}×{size} textures on {workers} workers need {} of memory, over \
         the budget of {}; use a smaller texture size or fewer threads",
        human_bytes(*needed),
        human_bytes(*budget)
    )]
    TextureMemory {
        /// The texture side.
        size: u32,
        /// Worker threads.
        workers: usize,
        /// Bytes needed.
        needed: u64,
        /// The budget.
        budget: u64,
    },
    /// The model's atlas or a texture could not be made.
    #[error("texture: {message}")]
    Texture {
        /// Why.
        message: String,
    },
    /// The model has no scheme of that name.
    #[error(
        "invalid options: the model has no landmark scheme {} (it has: {})",
        quoted(name),
        available.join(", ")
    )]
    UnknownScheme {
        /// The name asked for.
        name: String,
        /// The model's schemes.
        available: Vec<String>,
    },
    /// `image_height` is not a positive number.
    #[error("invalid options: image_height must be a positive number, got {value}")]
    ImageHeight {
        /// The value given.
        value: f64,
    },
    /// `threads` is 0.
    #[error("invalid options: threads must be at least 1")]
    NoThreads,
    /// The worker threads could not be started.
    #[error("cannot start {threads} worker threads: {source}")]
    ThreadPool {
        /// How many were asked of the system.
        threads: usize,
        /// Why they did not start.
        source: rayon::ThreadPoolBuildError,
    },
    /// A grouped run's reader gave fewer rows than the file has records (a bug).
    #[error("{path}: line {line}: the reader lost a row")]
    RowsLost {
        /// The landmark file.
        path: PathBuf,
        /// The line of the record without a row.
        line: u64,
    },
    /// A worker thread stopped before handing back its rows.
    #[error("a worker thread stopped")]
    WorkerStopped,
    /// A `group_by` run cannot be done as asked.
    #[error("{path}: {problem}")]
    Group {
        /// The landmark input.
        path: PathBuf,
        /// What stands in the way.
        problem: GroupProblem,
    },
    /// Synthetic rows were asked with a noise that is not a finite number.
    #[error("invalid options: the synthetic rows' noise_px must be finite, got {noise_px}")]
    SyntheticNoise {
        /// The noise given.
        noise_px: f64,
    },
    /// Synthetic rows cannot be written in that format for that scheme.
    #[error("invalid options: cannot write synthetic rows as {format} for scheme {scheme}")]
    SyntheticFormat {
        /// The format asked for.
        format: InputFormat,
        /// The scheme's name.
        scheme: String,
    },
    /// Another run holds the output folder's lock (`.cafm.lock`); this run refuses rather than
    /// wait, so the two never mix their outputs.
    #[error(
        "{path}: another run is writing to this folder (it holds {path}/.cafm.lock); wait for \
         it to finish or choose another output folder"
    )]
    Locked {
        /// The output folder.
        path: PathBuf,
    },
    /// Something that is not one of cafm's outputs sits where an output goes.
    #[error("{path}: is not {expected}; refusing to replace it")]
    OutputOccupied {
        /// The path in the output folder.
        path: PathBuf,
        /// What was expected there.
        expected: Occupant,
    },
    /// The output folder exists and is not a folder (a file, a device such as `/dev/full`).
    #[error("{path}: is not a folder; the outputs are written into a folder")]
    OutputNotAFolder {
        /// The path given as the output folder.
        path: PathBuf,
    },
    /// The output folder is, or would overwrite, one of the run's inputs.
    #[error("{0}; choose another output folder")]
    OutputIsInput(#[from] GuardError),
    /// The disk holding the output folder has less free space than the outputs need.
    #[error(
        "{path}: the outputs need about {needed} bytes ({needed_h}) but only {available} bytes \
         ({available_h}) are free; nothing was written",
        needed_h = human_bytes(*needed),
        available_h = human_bytes(*available)
    )]
    DiskSpace {
        /// The output folder.
        path: PathBuf,
        /// The estimated size of the outputs.
        needed: u64,
        /// Free space for this user, plus what leftovers of a killed run would free.
        available: u64,
    },
    /// An overlay or the contact sheet could not be drawn.
    #[cfg(feature = "overlays")]
    #[error("{path}: {what} not drawn: {source}")]
    Render {
        /// The picture's file.
        path: PathBuf,
        /// `overlay` or `contact sheet`.
        what: &'static str,
        /// Why.
        source: cafm_render::RenderError,
    },
    /// `overlay_format` is not `png` or `jpeg`.
    #[error("invalid options: unknown overlay format {name:?} (expected png or jpeg)")]
    UnknownOverlayFormat {
        /// The name given.
        name: String,
    },
    /// `auto_loss_scale` on an input that cannot be read twice.
    #[error(
        "{path}: auto_loss_scale reads the input twice (a first pass of plain fits); give a \
         file or a folder, not a pipe, or a fixed loss scale"
    )]
    AutoScaleNeedsAFile {
        /// The landmark input.
        path: PathBuf,
    },
    /// `auto_loss_scale`: the first pass's fits leave too few residuals to estimate the noise.
    #[error(
        "{path}: auto_loss_scale: the plain fits of {rows} row(s) leave {dof:.1} residual \
         degrees of freedom, fewer than the {needed} needed to estimate the landmark noise; \
         give a fixed loss scale or more rows"
    )]
    TooFewResiduals {
        /// The landmark input.
        path: PathBuf,
        /// Rows fitted in the first pass.
        rows: usize,
        /// Their residual degrees of freedom.
        dof: f64,
        /// Needed ([`cafm_fit::MIN_NOISE_DOF`]).
        needed: f64,
    },
    /// `check_swaps` with a scheme that names no symmetric pairs.
    #[error(
        "invalid options: check_swaps needs the scheme's symmetric pairs, and scheme {scheme:?} \
         has none (cafm13 and cat9 have built-in pairs; a scheme file lists them as `pairs`)"
    )]
    NoSymmetry {
        /// The scheme's name.
        scheme: String,
    },
    /// The model or a scheme is unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The fitter could not be prepared for the model and scheme.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// A mesh could not be written.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

impl DatasetError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    /// The options the error is about (empty when it is about a file's content, the model,
    /// …): what a user would change to get past it.
    pub fn options(&self) -> &'static [RunOption] {
        use RunOption as O;
        match self {
            Self::NoSchemeMatches { .. }
            | Self::SchemeDoesNotFit { .. }
            | Self::UnknownScheme { .. } => &[O::Scheme],
            Self::CsvHeaderAsCafm15 { .. }
            | Self::Cat9NotAByteStream
            | Self::UnknownFormat { .. } => &[O::Format],
            Self::UnknownOutput { .. }
            | Self::TwoMeshOutputs
            | Self::OverlaysNotBuilt
            | Self::TextureNotBuilt => &[O::Outputs],
            Self::TextureSize { .. } => &[O::TextureSize],
            Self::UnknownOverlayFormat { .. } => &[O::OverlayFormat],
            Self::AutoScaleNeedsAFile { .. } | Self::TooFewResiduals { .. } => &[O::AutoLossScale],
            Self::NoSymmetry { .. } => &[O::CheckSwaps, O::Scheme],
            Self::TextureMemory { .. } => &[O::TextureSize, O::Threads],
            Self::ImageHeight { .. } => &[O::ImageHeight],
            Self::NoThreads | Self::ThreadPool { .. } => &[O::Threads],
            Self::Group { problem, .. } => problem.options(),
            Self::Locked { .. }
            | Self::OutputOccupied { .. }
            | Self::OutputNotAFolder { .. }
            | Self::OutputIsInput(_)
            | Self::DiskSpace { .. } => &[O::Out],
            _ => &[],
        }
    }

    /// The same error with the paths of outputs shown as `f` maps them (a file staged in a
    /// run's generation folder is shown under the name the user asked for).
    pub(crate) fn map_output_path(self, f: impl Fn(PathBuf) -> PathBuf) -> Self {
        match self {
            Self::Io { path, source } => Self::Io {
                path: f(path),
                source,
            },
            Self::OutputOccupied { path, expected } => Self::OutputOccupied {
                path: f(path),
                expected,
            },
            #[cfg(feature = "overlays")]
            Self::Render { path, what, source } => Self::Render {
                path: f(path),
                what,
                source,
            },
            other => other,
        }
    }
}

impl From<cafm_atomic::AtomicError> for DatasetError {
    fn from(e: cafm_atomic::AtomicError) -> Self {
        let (path, source) = e.into_parts();
        Self::Io { path, source }
    }
}

/// `1.4 GB`, `512 kB`, `12 B` (decimal units).
pub fn human_bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["kB", "MB", "GB", "TB", "PB"];
    if n < 1000 {
        return format!("{n} B");
    }
    let mut x = n as f64 / 1000.0;
    let mut unit = 0;
    while x >= 1000.0 && unit + 1 < UNITS.len() {
        x /= 1000.0;
        unit += 1;
    }
    format!("{x:.1} {}", UNITS[unit])
}

/// Why one row could not be fitted: the file, the 1-based line, the field (when one is to blame)
/// and what is wrong. Its `Display` is the `reason` written to `params.csv` and `summary.json`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowFailure {
    /// The landmark file the row came from.
    pub file: PathBuf,
    /// 1-based line number in that file.
    pub line: u64,
    /// The field to blame, e.g. `field 7 (mouth_x)`, if any.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for RowFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: ", self.file.display(), self.line)?;
        if let Some(field) = &self.field {
            write!(f, "{field}: ")?;
        }
        f.write_str(&self.message)
    }
}
