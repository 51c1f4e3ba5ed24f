//! The crate's error type, [`ModelError`], and the typed problems it carries.

use std::fmt;
use std::path::PathBuf;

/// Errors of the model crate; each names the file and what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The path names a folder, FIFO or device: model files are read from regular files
    /// only, so a FIFO cannot block a run and `/dev/zero` cannot fill memory.
    #[error(
        "{path}: not a regular file (a folder, FIFO or device); model files are read from regular files only"
    )]
    NotRegularFile {
        /// The path.
        path: PathBuf,
    },
    /// A `.npy` file is malformed (its header, order or length).
    #[error("{path}: {message}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// What was expected and what was found.
        message: String,
    },
    /// A `.npy` file holds another element type than the model needs.
    #[error("{path}: expected dtype {expected}, found {found}")]
    NpyDtype {
        /// The file.
        path: PathBuf,
        /// The accepted dtypes (`<f8`, `<i4 or <i8`).
        expected: String,
        /// The file's dtype.
        found: String,
    },
    /// A release array has another shape than the release's layout (or the other files)
    /// asks for.
    #[error("{path}: expected shape {expected}, found {found:?}")]
    ArrayShape {
        /// The file.
        path: PathBuf,
        /// The shape expected, in words (`(T, 3) with T ≥ 1`).
        expected: String,
        /// The file's shape.
        found: Vec<u64>,
    },
    /// A release σ is zero or negative.
    #[error("{path}: expected σ > 0, found σ[{index}] = {value}")]
    NonPositiveSigma {
        /// The file.
        path: PathBuf,
        /// The component.
        index: usize,
        /// Its σ.
        value: f64,
    },
    /// An array holds NaN or infinity.
    #[error("{path}: non-finite value at element {index}")]
    NotFinite {
        /// The file (or the name of the array when built in memory).
        path: PathBuf,
        /// Flat element index.
        index: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("{path}: triangle {triangle} has vertex index {index} ≥ vertex count {vertices}")]
    TriangleIndex {
        /// The file.
        path: PathBuf,
        /// Triangle number.
        triangle: usize,
        /// Offending index.
        index: i64,
        /// Number of vertices.
        vertices: usize,
    },
    /// A triangle has a negative vertex index.
    #[error("{path}: triangle {triangle} has negative vertex index {index} (expected 0-based)")]
    NegativeTriangleIndex {
        /// The file.
        path: PathBuf,
        /// Triangle number.
        triangle: usize,
        /// Offending index.
        index: i64,
    },
    /// A project model file is wrong, truncated, or from a future version.
    #[error("{path}: {problem}")]
    ModelFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: ModelFileProblem,
    },
    /// A landmark scheme is invalid.
    #[error("landmark scheme {scheme}{}: {problem}", .path.as_ref().map(|p| format!(" ({})", p.display())).unwrap_or_default())]
    Scheme {
        /// Scheme name.
        scheme: String,
        /// The scheme file, if read from one.
        path: Option<PathBuf>,
        /// What is wrong, naming the landmark.
        problem: SchemeProblem,
    },
    /// More coefficients than the model has components.
    #[error("coefficients: {given} coefficients given, the model has K = {components}")]
    TooManyCoefficients {
        /// Coefficients given.
        given: usize,
        /// The model's component count K.
        components: usize,
    },
    /// A coefficient is NaN or infinite.
    #[error("coefficients: alpha[{index}] = {value}, expected finite")]
    NonFiniteCoefficient {
        /// The coefficient's index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A shape `S(α)` has a coordinate that is not finite or beyond
    /// [`MAX_ABS_COORDINATE`](crate::MAX_ABS_COORDINATE): the coefficients are too large for
    /// any real mesh (and a model could not be learnt back from it).
    #[error(
        "coefficients: vertex {vertex} of S(α) has {} = {value:e}, beyond ±{limit:e} (no real mesh is that large)",
        ["x", "y", "z"][.axis % 3]
    )]
    ShapeOutOfRange {
        /// The vertex.
        vertex: usize,
        /// The coordinate (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// Its value.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
    /// Arrays given to [`MorphableModel::new`](crate::MorphableModel::new) do not fit together.
    #[error("model arrays: {problem}")]
    Arrays {
        /// What is wrong.
        problem: ArrayProblem,
    },
}

impl ModelError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// What is wrong with a project model file ([`ModelError::ModelFile`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelFileProblem {
    /// The file does not start with [`MODEL_FILE_MAGIC`](crate::MODEL_FILE_MAGIC).
    #[error("not a cafm model file (expected the magic bytes \"CAFMMODL\")")]
    NotAModelFile,
    /// The file is shorter than the header.
    #[error("truncated: {bytes} bytes, the header alone needs {header}")]
    TruncatedHeader {
        /// The file's length.
        bytes: usize,
        /// The header's length.
        header: usize,
    },
    /// Written by a newer cafm, in a format version this build cannot read.
    #[error("written by a newer cafm: version {version} > {supported}")]
    NewerVersion {
        /// The file's version.
        version: u32,
        /// The newest version this build reads.
        supported: u32,
    },
    /// The version field is 0.
    #[error("invalid format version 0")]
    ZeroVersion,
    /// The body is shorter than the header announces.
    #[error("truncated: the header announces {announced} body bytes, found {found}")]
    TruncatedBody {
        /// Body bytes announced.
        announced: u64,
        /// Body bytes present.
        found: u64,
    },
    /// Bytes follow the body.
    #[error("{extra} trailing bytes after the {announced}-byte body")]
    TrailingBytes {
        /// Bytes after the body.
        extra: u64,
        /// Body bytes announced.
        announced: u64,
    },
    /// The body does not hash to the header's SHA-256.
    #[error("checksum mismatch: header says {stored}, body hashes to {computed}")]
    Checksum {
        /// The header's checksum (hex).
        stored: String,
        /// The body's hash (hex).
        computed: String,
    },
    /// The body does not decode as a model.
    #[error("the body (checksum correct) is not a cafm model: {reason}")]
    Decode {
        /// Why, in words.
        reason: String,
    },
    /// The decoded model leaves bytes of the body unread.
    #[error("{bytes} unused bytes at the end of the body")]
    UnusedBytes {
        /// Bytes left over.
        bytes: usize,
    },
    /// The stored arrays are not a valid model.
    #[error("invalid model arrays: {0}")]
    InvalidArrays(Box<ModelError>),
    /// A stored scheme is invalid for the stored model.
    #[error("invalid stored scheme: {0}")]
    InvalidScheme(Box<ModelError>),
    /// The model could not be encoded.
    #[error("cannot encode the model: {message}")]
    Encode {
        /// The encoder's message.
        message: String,
    },
}

/// What is wrong with the arrays of a model ([`ModelError::Arrays`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ArrayProblem {
    /// The mean has no vertex.
    #[error("the mean has no vertices")]
    EmptyMean,
    /// The basis is not K·3n long.
    #[error(
        "basis has {values} values, expected K·3n = {components}·{per_component} = {} (K from sigma)",
        .expected.map_or_else(|| "overflow".to_string(), |e| e.to_string())
    )]
    BasisLength {
        /// The basis's length.
        values: usize,
        /// K, from σ.
        components: usize,
        /// 3n, from the mean.
        per_component: usize,
        /// K·3n (`None`: it overflows).
        expected: Option<usize>,
    },
    /// A σ is zero or negative.
    #[error("sigma[{index}] = {value}, expected > 0")]
    NonPositiveSigma {
        /// The component.
        index: usize,
        /// Its σ.
        value: f64,
    },
}

/// One landmark of a scheme, as errors name it: `landmark 3 ("mouth")`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LandmarkAt {
    /// Its position in the scheme.
    pub index: usize,
    /// Its name.
    pub name: String,
}

impl fmt::Display for LandmarkAt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "landmark {} ({:?})", self.index, self.name)
    }
}

/// What is wrong with a landmark scheme ([`ModelError::Scheme`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SchemeProblem {
    /// The text is not a scheme file (the parser's words).
    #[error("{message}")]
    Parse {
        /// The JSON or TOML parser's message.
        message: String,
    },
    /// The file is neither `.json` nor `.toml`.
    #[error("expected a .json or .toml file extension")]
    Extension,
    /// The scheme's name is empty.
    #[error("the scheme name is empty")]
    EmptySchemeName,
    /// A landmark's name is empty.
    #[error("{at}: empty name")]
    EmptyName {
        /// The landmark.
        at: LandmarkAt,
    },
    /// Two landmarks share a name.
    #[error("{at}: duplicate name")]
    DuplicateName {
        /// The second landmark of that name.
        at: LandmarkAt,
    },
    /// A landmark gives both `vertex` and `weights`.
    #[error("{at}: give either `vertex` or `weights`, not both")]
    VertexAndWeights {
        /// The landmark.
        at: LandmarkAt,
    },
    /// A landmark gives neither `vertex` nor `weights`.
    #[error("{at}: missing `vertex` or `weights`")]
    NoVertex {
        /// The landmark.
        at: LandmarkAt,
    },
    /// A landmark's weight list is empty.
    #[error("{at}: empty weights")]
    EmptyWeights {
        /// The landmark.
        at: LandmarkAt,
    },
    /// A vertex index is negative or not below the model's vertex count.
    #[error("{at}: vertex index {vertex} out of range 0..{vertices}")]
    VertexIndex {
        /// The landmark.
        at: LandmarkAt,
        /// The index.
        vertex: i64,
        /// The model's vertex count.
        vertices: usize,
    },
    /// A landmark names a vertex twice.
    #[error("{at}: vertex {vertex} listed twice")]
    RepeatedVertex {
        /// The landmark.
        at: LandmarkAt,
        /// The vertex.
        vertex: u32,
    },
    /// A weight is NaN or infinite.
    #[error("{at}: weight of vertex {vertex} is {weight}, expected finite")]
    NonFiniteWeight {
        /// The landmark.
        at: LandmarkAt,
        /// The vertex.
        vertex: u32,
        /// Its weight.
        weight: f64,
    },
    /// A weight is negative.
    #[error("{at}: weight of vertex {vertex} is {weight}, expected ≥ 0")]
    NegativeWeight {
        /// The landmark.
        at: LandmarkAt,
        /// The vertex.
        vertex: u32,
        /// Its weight.
        weight: f64,
    },
    /// A landmark's weights do not sum to 1 within
    /// [`WEIGHT_SUM_TOLERANCE`](crate::WEIGHT_SUM_TOLERANCE).
    #[error("{at}: weights sum to {sum}, expected 1 (within {tolerance:e})")]
    WeightSum {
        /// The landmark.
        at: LandmarkAt,
        /// The sum.
        sum: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// Some landmarks give `noise` and this one does not.
    #[error("{at}: no `noise`, which other landmarks give (give it for all or none)")]
    PartialNoise {
        /// The first landmark without it.
        at: LandmarkAt,
    },
    /// The noise has another length than the scheme.
    #[error("{noise} noise values for {landmarks} landmarks")]
    NoiseCount {
        /// Noise values.
        noise: usize,
        /// Landmarks.
        landmarks: usize,
    },
    /// A landmark's noise σ is not finite and positive.
    #[error("landmark {name:?}: noise {sigma}, expected finite and > 0")]
    NonPositiveNoise {
        /// The landmark's name.
        name: String,
        /// Its σ.
        sigma: f64,
    },
    /// A symmetric pair (`pairs` of a scheme file) names a landmark the scheme lacks.
    #[error("pair {pair} ({part}): no landmark named {name:?}")]
    PairName {
        /// Index of the pair in `pairs`.
        pair: usize,
        /// The pair's part.
        part: String,
        /// The name given.
        name: String,
    },
    /// A landmark is in two symmetric pairs, or paired with itself.
    #[error("pair {pair} ({part}): landmark {name:?} is already paired")]
    PairRepeats {
        /// Index of the pair in `pairs`.
        pair: usize,
        /// The pair's part.
        part: String,
        /// The landmark paired twice.
        name: String,
    },
    /// A symmetric pair's part name is empty or `mirror` (the name of every part swapped
    /// at once).
    #[error("pair {pair}: part name {part:?} is empty or reserved")]
    PairPart {
        /// Index of the pair in `pairs`.
        pair: usize,
        /// The part name given.
        part: String,
    },
}
