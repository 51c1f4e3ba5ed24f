//! A whole run: read a landmark input in chunks, fit each chunk in parallel, write the outputs
//! in input order, rename them into place, and summarise.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::mpsc;
use std::time::Instant;

use cafm_camera::ImageFrame;
use cafm_fit::{FitOptions, FitResult, FitWorkspace, Fitter, Landmarks, Method};
use cafm_mesh::{MeshFormat, TriMesh};
use cafm_model::{LandmarkScheme, MorphableModel};
use rayon::prelude::*;
use sha2::Digest;

use crate::error::{DatasetError, RowFailure};
use crate::input::{HeightSource, InputFormat, InputRow, LandmarkReader, csv_scheme_from_header};
use crate::output::{CafmRow, MeshNamer, WriterSpec, Writers, push_field, push_num};

/// Rows per chunk when only small per-row outputs are written.
const CHUNK_ROWS: usize = 4096;
/// Rows per chunk when a per-vertex output is written (about 80 kB per row for CAFM).
const CHUNK_ROWS_SHAPES: usize = 256;

/// The optional outputs of a run; `params.csv` and `summary.json` are always written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// `projected.npy`: every vertex of the fitted shape in image pixels.
    pub projected: bool,
    /// `fitted_landmarks.csv`: every scheme landmark's fitted position in pixels.
    pub landmarks: bool,
    /// The reference's arrays (`Scaler.npy`, …, `transformed_Shape.npy`).
    pub cafm: bool,
    /// One mesh per fitted row in `meshes/`, in this format.
    pub meshes: Option<MeshFormat>,
}

impl Default for Outputs {
    /// `params,cafm`.
    fn default() -> Self {
        Self {
            projected: false,
            landmarks: false,
            cafm: true,
            meshes: None,
        }
    }
}

impl Outputs {
    /// Only `params.csv` and `summary.json`.
    pub const PARAMS_ONLY: Outputs = Outputs {
        projected: false,
        landmarks: false,
        cafm: false,
        meshes: None,
    };

    fn needs_shape(&self) -> bool {
        self.projected || self.cafm || self.meshes.is_some()
    }
}

impl FromStr for Outputs {
    type Err = DatasetError;
    /// A comma list of `params`, `projected`, `landmarks`, `cafm`, `meshes-obj`, `meshes-ply`,
    /// `meshes-glb` (`params` is implied).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut o = Outputs::PARAMS_ONLY;
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let mesh = |f| {
                if o.meshes.is_some_and(|m| m != f) {
                    Err(DatasetError::Options {
                        message: "only one meshes-* output may be chosen".into(),
                    })
                } else {
                    Ok(Some(f))
                }
            };
            match item {
                "params" => {}
                "projected" => o.projected = true,
                "landmarks" => o.landmarks = true,
                "cafm" => o.cafm = true,
                "meshes-obj" => o.meshes = mesh(MeshFormat::Obj)?,
                "meshes-ply" => o.meshes = mesh(MeshFormat::PlyBinary)?,
                "meshes-glb" => o.meshes = mesh(MeshFormat::Glb)?,
                _ => {
                    return Err(DatasetError::Options {
                        message: format!(
                            "unknown output {item:?} (expected params, projected, landmarks, \
                             cafm, meshes-obj, meshes-ply or meshes-glb)"
                        ),
                    });
                }
            }
        }
        Ok(o)
    }
}

impl fmt::Display for Outputs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("params")?;
        for (on, name) in [
            (self.projected, "projected"),
            (self.landmarks, "landmarks"),
            (self.cafm, "cafm"),
        ] {
            if on {
                write!(f, ",{name}")?;
            }
        }
        match self.meshes {
            Some(MeshFormat::Obj) => f.write_str(",meshes-obj"),
            Some(MeshFormat::Glb) => f.write_str(",meshes-glb"),
            Some(_) => f.write_str(",meshes-ply"),
            None => Ok(()),
        }
    }
}

fn mesh_extension(format: MeshFormat) -> &'static str {
    match format {
        MeshFormat::Obj => "obj",
        MeshFormat::Glb => "glb",
        _ => "ply",
    }
}

/// Which landmark scheme to fit with.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum SchemeChoice {
    /// The input format's default (`cafm13` for cafm15, `cat9` for cat9, the header's for csv).
    #[default]
    Default,
    /// A scheme the model carries, by name.
    Named(String),
    /// A scheme file (JSON or TOML, see `LandmarkScheme::read`).
    File(PathBuf),
}

impl SchemeChoice {
    /// `cafm13`/`cat9`/any bare name is a model scheme; anything with a path separator or a
    /// `.json`/`.toml` extension is a file.
    pub fn parse(s: &str) -> Self {
        let p = Path::new(s);
        let is_file =
            s.contains(['/', '\\']) || p.extension().is_some_and(|e| e == "json" || e == "toml");
        if is_file {
            Self::File(p.to_path_buf())
        } else {
            Self::Named(s.to_string())
        }
    }
}

/// Everything a run needs besides the model.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The landmark file or folder.
    pub landmarks: PathBuf,
    /// Its format; `None` detects it ([`InputFormat::detect`]).
    pub format: Option<InputFormat>,
    /// The scheme.
    pub scheme: SchemeChoice,
    /// The output folder (created if needed).
    pub out: PathBuf,
    /// Fitting options (method, λ, iterations).
    pub fit: FitOptions,
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// Optional outputs.
    pub outputs: Outputs,
    /// Fallback image height in pixels for the y flip.
    pub image_height: Option<f64>,
}

impl RunOptions {
    /// The defaults of `cargo xtask fit-dataset` for `landmarks`: detected format, the format's
    /// scheme, `out/`, `Exact` with the model's λ, every core, `params,cafm`.
    pub fn new(landmarks: impl Into<PathBuf>) -> Self {
        Self {
            landmarks: landmarks.into(),
            format: None,
            scheme: SchemeChoice::Default,
            out: PathBuf::from("out"),
            fit: FitOptions::default(),
            threads: None,
            outputs: Outputs::default(),
            image_height: None,
        }
    }
}

/// How far a run has got, reported after every chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Rows processed so far.
    pub rows: u64,
    /// All rows, when known in advance (a cat9 folder).
    pub total_rows: Option<u64>,
    /// Bytes of a CSV input read so far.
    pub bytes: Option<u64>,
    /// Size of a CSV input.
    pub total_bytes: Option<u64>,
}

/// One failed row in the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FailureRecord {
    /// 0-based row index: the row of `params.csv` (after its header) and of every `.npy`.
    pub row: u64,
    /// The file the row came from.
    pub file: PathBuf,
    /// 1-based line in that file.
    pub line: u64,
    /// The image name.
    pub image: String,
    /// Why it failed: file, line, field and what is wrong.
    pub reason: String,
}

/// How many rows took their image height from where.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct HeightCounts {
    /// From the JPEG beside a `.cat` file.
    pub jpeg: u64,
    /// From the `image_height` column.
    pub column: u64,
    /// From `--image-height`.
    pub option: u64,
    /// None: y flipped about 0.
    pub none: u64,
}

/// Mean and 95th percentile (nearest rank) of the landmark RMSE of the fitted rows, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RmseStats {
    /// Mean; `None` when nothing was fitted.
    pub mean: Option<f64>,
    /// 95th percentile, nearest rank: the `⌈0.95·n⌉`-th smallest.
    pub p95: Option<f64>,
}

/// The run's options as recorded in `summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OptionsRecord {
    /// The landmark input as given.
    pub landmarks: PathBuf,
    /// Its format.
    pub format: String,
    /// The scheme's name.
    pub scheme: String,
    /// The scheme's file, when read from one.
    pub scheme_file: Option<PathBuf>,
    /// `exact` or `paper`.
    pub method: String,
    /// λ of eq. 8.
    pub lambda: f64,
    /// Algorithm 1 iterations.
    pub iterations: usize,
    /// The outputs, as a `--outputs` list.
    pub outputs: String,
    /// `--image-height`, if given.
    pub image_height: Option<f64>,
}

/// The model as recorded in `summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelRecord {
    /// Where it was loaded from.
    pub path: Option<PathBuf>,
    /// SHA-256 of its bytes (see `Provenance::sha256`).
    pub sha256: Option<String>,
    /// Its provenance text.
    pub description: String,
    /// Vertex count n.
    pub vertices: usize,
    /// Component count K.
    pub components: usize,
}

/// Machine-dependent fields: the only part of `summary.json` that differs between two runs of
/// the same input (for instance with 1 and N threads).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Wall time from preparing the run to the last rename, seconds.
    pub wall_seconds: f64,
    /// Rows processed per wall second.
    pub fits_per_second: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Rows read.
    pub rows: u64,
    /// Rows fitted (`status = ok`).
    pub fitted: u64,
    /// Rows failed.
    pub failed: u64,
    /// Every failure, in row order.
    pub failures: Vec<FailureRecord>,
    /// Where the image heights came from.
    pub height_sources: HeightCounts,
    /// Landmark RMSE of the fitted rows.
    pub rmse_px: RmseStats,
    /// The options.
    pub options: OptionsRecord,
    /// The model.
    pub model: ModelRecord,
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
    /// Wall time, speed and threads (machine-dependent).
    pub timing: Timing,
}

impl Summary {
    /// The process exit code of the run: 0 if every row was fitted, 2 if some failed
    /// (fatal errors, which return `Err` instead, are 1).
    pub fn exit_code(&self) -> u8 {
        if self.failed == 0 { 0 } else { 2 }
    }
}

/// A prepared run: the input is open, the scheme chosen and the fitter built; nothing has been
/// written yet. [`Job::describe`] says what will be used, [`Job::run`] does it.
pub struct Job<'m> {
    model: &'m MorphableModel,
    options: RunOptions,
    format: InputFormat,
    scheme: LandmarkScheme,
    scheme_file: Option<PathBuf>,
    reader: LandmarkReader,
    fitter: Fitter,
    pool: rayon::ThreadPool,
    total_bytes: Option<u64>,
    started: Instant,
}

impl fmt::Debug for Job<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Job")
            .field("options", &self.options)
            .field("format", &self.format)
            .field("scheme", &self.scheme.name)
            .finish_non_exhaustive()
    }
}

impl<'m> Job<'m> {
    /// Opens the input and prepares the fit. Every fatal input problem (unreadable file, bad
    /// header, unknown scheme, bad options) is reported here, before any output exists.
    pub fn prepare(model: &'m MorphableModel, options: RunOptions) -> Result<Self, DatasetError> {
        let started = Instant::now();
        let path = &options.landmarks;
        let format = match options.format {
            Some(f) => f,
            None => InputFormat::detect(path)?,
        };
        let (scheme, scheme_file) = match &options.scheme {
            SchemeChoice::File(file) => (
                LandmarkScheme::read(file, model.vertex_count())?,
                Some(file.clone()),
            ),
            SchemeChoice::Named(name) => (named_scheme(model, name)?, None),
            SchemeChoice::Default => match format.default_scheme() {
                Some(name) => (named_scheme(model, name)?, None),
                None => (csv_scheme_from_header(path, model.schemes())?.clone(), None),
            },
        };
        let reader = LandmarkReader::open(path, format, &scheme, options.image_height)?;
        let fitter = Fitter::new(model, &scheme, options.fit)?;
        if options.threads == Some(0) {
            return Err(DatasetError::Options {
                message: "--threads must be at least 1".into(),
            });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(options.threads.unwrap_or(0))
            .thread_name(|i| format!("fit-dataset-{i}"))
            .build()
            .map_err(|e| DatasetError::Options {
                message: format!("cannot start worker threads: {e}"),
            })?;
        let total_bytes = match format {
            InputFormat::Cat9 => None,
            _ => std::fs::metadata(path).ok().map(|m| m.len()),
        };
        Ok(Self {
            model,
            options,
            format,
            scheme,
            scheme_file,
            reader,
            fitter,
            pool,
            total_bytes,
            started,
        })
    }

    /// The input format used.
    pub fn format(&self) -> InputFormat {
        self.format
    }

    /// The landmark input.
    pub fn landmarks(&self) -> &Path {
        &self.options.landmarks
    }

    /// The scheme used.
    pub fn scheme(&self) -> &LandmarkScheme {
        &self.scheme
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Rows in the input, when known before reading.
    pub fn total_rows(&self) -> Option<u64> {
        self.reader.total_rows()
    }

    /// Human-readable lines saying what the run uses: input, format, scheme, y-flip, fit, outputs.
    pub fn describe(&self) -> Vec<String> {
        let o = &self.options;
        let mut lines = vec![format!(
            "landmarks: {} (format {}{})",
            o.landmarks.display(),
            self.format,
            if o.format.is_none() { ", detected" } else { "" }
        )];
        let scheme_from = match (&self.scheme_file, &o.scheme) {
            (Some(f), _) => format!("from {}", f.display()),
            (None, SchemeChoice::Named(_)) => "chosen".to_string(),
            _ if self.format == InputFormat::Csv => "the one the header names".to_string(),
            _ => "the format's default".to_string(),
        };
        let mut scheme_line = format!(
            "scheme: {} ({} landmarks, {scheme_from})",
            self.scheme.name,
            self.scheme.len()
        );
        if self.format == InputFormat::Cafm15 {
            scheme_line.push_str(&format!(
                "; fitting the last {} of the {} pairs per row",
                self.scheme.len(),
                crate::input::CAFM15_PAIRS
            ));
        }
        lines.push(scheme_line);
        let fallback = match o.image_height {
            Some(h) => format!("y flipped as H − y with --image-height H = {h}"),
            None => "y flipped about 0 (no --image-height)".to_string(),
        };
        lines.push(match self.format {
            InputFormat::Cafm15 => format!("image height: {fallback}"),
            InputFormat::Cat9 => format!(
                "image height: from the JPEG beside each .cat file when present, else {fallback}"
            ),
            InputFormat::Csv => {
                format!("image height: from the image_height column when given, else {fallback}")
            }
        });
        lines.push(format!(
            "fit: method {}, λ = {}, {} iterations, {} threads",
            method_name(o.fit.method),
            self.fitter.lambda(&o.fit),
            o.fit.iterations,
            self.threads()
        ));
        lines.push(format!("outputs: {} in {}", o.outputs, o.out.display()));
        lines
    }

    /// Runs: reads in chunks, fits each chunk on the pool, writes rows in input order, renames
    /// the outputs into place and writes `summary.json`. `progress` is called after every chunk.
    pub fn run(mut self, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, DatasetError> {
        let model = self.model;
        let n = model.vertex_count();
        let k = model.component_count();
        let outputs = self.options.outputs;
        let params_header = params_header(k);
        let landmarks_header = landmarks_header(&self.scheme);
        let spec = WriterSpec {
            params_header: &params_header,
            projected_vertices: outputs.projected.then_some(n),
            landmarks_header: outputs.landmarks.then_some(landmarks_header.as_str()),
            cafm_vertices: outputs.cafm.then_some(n),
            meshes: outputs.meshes,
        };
        let mut writers = Writers::create(&self.options.out, &spec)?;
        let chunk_rows = if outputs.needs_shape() {
            CHUNK_ROWS_SHAPES
        } else {
            CHUNK_ROWS
        };
        let ctx = RowContext {
            model,
            scheme: &self.scheme,
            fitter: &self.fitter,
            outputs,
            mesh_dir: writers.mesh_dir().map(|(d, f)| (d.to_path_buf(), f)),
        };
        let mut namer = outputs.meshes.map(|_| MeshNamer::default());
        let mut tally = Tally::default();
        let mut read: u64 = 0;
        let reader = &mut self.reader;
        let total_bytes = self.total_bytes;
        let ctx = &ctx;
        // A two-stage pipeline: while the pool fits chunk k, this thread reads chunk k + 1 and
        // then writes chunk k, so reading and writing do not leave the workers idle. At most
        // two chunks are in flight.
        self.pool
            .in_place_scope(|scope| -> Result<(), DatasetError> {
                let mut in_flight: Option<mpsc::Receiver<FittedChunk>> = None;
                loop {
                    let mut chunk: Vec<(InputRow, Option<String>)> = Vec::with_capacity(chunk_rows);
                    for row in reader.by_ref().take(chunk_rows) {
                        let row = row?;
                        let name = namer.as_mut().map(|nm| nm.name(&row.image, read));
                        read += 1;
                        chunk.push((row, name));
                    }
                    let next = (!chunk.is_empty()).then(|| {
                        let (tx, rx) = mpsc::channel();
                        scope.spawn(move |_| {
                            // One scratch workspace per worker: fits allocate nothing after the first.
                            let results = chunk
                                .par_iter()
                                .map_init(
                                    || (FitWorkspace::new(), FitResult::empty()),
                                    |(ws, result), (row, name)| {
                                        ctx.process(row, name.as_deref(), ws, result)
                                    },
                                )
                                .collect();
                            // The receiver only goes away when the run already failed.
                            let _ = tx.send((chunk, results));
                        });
                        rx
                    });
                    if let Some(rx) = in_flight.take() {
                        let (chunk, results) = rx.recv().map_err(|_| DatasetError::Options {
                            message: "a worker thread stopped".into(),
                        })?;
                        for ((row, _), result) in chunk.iter().zip(results) {
                            tally.add(&mut writers, row, result?)?;
                        }
                        progress(&Progress {
                            rows: tally.rows,
                            total_rows: reader.total_rows(),
                            bytes: reader.byte_progress(),
                            total_bytes,
                        });
                    }
                    match next {
                        Some(rx) => in_flight = Some(rx),
                        None => return Ok(()),
                    }
                }
            })?;
        let Tally {
            rows,
            failures,
            mut rmse,
            heights,
        } = tally;

        let o = &self.options;
        let provenance = model.provenance();
        let mut summary = Summary {
            rows,
            fitted: rmse.len() as u64,
            failed: failures.len() as u64,
            failures,
            height_sources: heights,
            rmse_px: rmse_stats(&mut rmse),
            options: OptionsRecord {
                landmarks: o.landmarks.clone(),
                format: self.format.to_string(),
                scheme: self.scheme.name.clone(),
                scheme_file: self.scheme_file.clone(),
                method: method_name(o.fit.method).to_string(),
                lambda: self.fitter.lambda(&o.fit),
                iterations: o.fit.iterations,
                outputs: o.outputs.to_string(),
                image_height: o.image_height,
            },
            model: ModelRecord {
                path: provenance.path.clone(),
                sha256: provenance
                    .sha256
                    .clone()
                    .or_else(|| provenance.path.as_deref().and_then(file_sha256)),
                description: provenance.description.clone(),
                vertices: n,
                components: k,
            },
            files: Vec::new(),
            timing: Timing {
                wall_seconds: 0.0,
                fits_per_second: 0.0,
                threads: self.threads(),
            },
        };
        let started = self.started;
        let files = writers.commit(|names| {
            summary.files = names.to_vec();
            let wall = started.elapsed().as_secs_f64();
            summary.timing.wall_seconds = wall;
            summary.timing.fits_per_second = if wall > 0.0 { rows as f64 / wall } else { 0.0 };
            let mut bytes = serde_json::to_vec_pretty(&summary).unwrap_or_default();
            bytes.push(b'\n');
            bytes
        })?;
        summary.files = files;
        Ok(summary)
    }
}

/// Prepares and runs in one call (see [`Job::prepare`] and [`Job::run`]).
pub fn run(
    model: &MorphableModel,
    options: RunOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Summary, DatasetError> {
    Job::prepare(model, options)?.run(progress)
}

fn named_scheme(model: &MorphableModel, name: &str) -> Result<LandmarkScheme, DatasetError> {
    model.scheme(name).cloned().ok_or_else(|| {
        let names: Vec<&str> = model.schemes().iter().map(|s| s.name.as_str()).collect();
        DatasetError::Options {
            message: format!(
                "the model has no landmark scheme {name:?} (it has: {})",
                names.join(", ")
            ),
        }
    })
}

fn file_sha256(path: &Path) -> Option<String> {
    if !path.is_file() {
        return None;
    }
    let bytes = std::fs::read(path).ok()?;
    let digest = sha2::Sha256::digest(&bytes);
    Some(digest.iter().map(|b| format!("{b:02x}")).collect())
}

fn method_name(m: Method) -> &'static str {
    match m {
        Method::Paper => "paper",
        _ => "exact",
    }
}

fn rmse_stats(values: &mut [f64]) -> RmseStats {
    if values.is_empty() {
        return RmseStats::default();
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    values.sort_unstable_by(f64::total_cmp);
    let rank = (0.95 * values.len() as f64).ceil() as usize;
    RmseStats {
        mean: Some(mean),
        p95: Some(values[rank.clamp(1, values.len()) - 1]),
    }
}

/// The numeric columns of `params.csv` between `reason` and `alpha_0`.
const PARAM_COLUMNS: [&str; 20] = [
    "scale",
    "pitch",
    "yaw",
    "roll",
    "r00",
    "r01",
    "r02",
    "r10",
    "r11",
    "r12",
    "r20",
    "r21",
    "r22",
    "tx",
    "ty",
    "rmse_px",
    "objective",
    "iterations",
    "converged",
    "image_height",
];

fn params_header(k: usize) -> String {
    let mut h = String::from("image,status,reason,");
    h.push_str(&PARAM_COLUMNS.join(","));
    h.push_str(",height_source");
    for j in 0..k {
        h.push_str(&format!(",alpha_{j}"));
    }
    h.push('\n');
    h
}

fn landmarks_header(scheme: &LandmarkScheme) -> String {
    let mut h = String::from("image");
    for c in crate::input::csv_landmark_columns(scheme) {
        h.push(',');
        push_field(&mut h, &c);
    }
    h.push_str(",image_height\n");
    h
}

/// A fitted chunk: its rows and what each contributes.
type FittedChunk = (
    Vec<(InputRow, Option<String>)>,
    Vec<Result<RowOutput, DatasetError>>,
);

/// What the summary accumulates, row by row, in input order.
#[derive(Default)]
struct Tally {
    rows: u64,
    failures: Vec<FailureRecord>,
    rmse: Vec<f64>,
    heights: HeightCounts,
}

impl Tally {
    /// Writes one row's outputs and counts it.
    fn add(&mut self, w: &mut Writers, row: &InputRow, out: RowOutput) -> Result<(), DatasetError> {
        match row.height_source {
            HeightSource::Jpeg => self.heights.jpeg += 1,
            HeightSource::Column => self.heights.column += 1,
            HeightSource::Option => self.heights.option += 1,
            HeightSource::None => self.heights.none += 1,
        }
        w.write_params(&out.params)?;
        w.write_landmarks(&out.landmarks)?;
        w.write_projected(out.projected.as_deref())?;
        w.write_cafm(out.cafm.as_ref())?;
        match out.failure {
            Some(reason) => self.failures.push(FailureRecord {
                row: self.rows,
                file: row.file.to_path_buf(),
                line: row.line,
                image: row.image.clone(),
                reason,
            }),
            None => self.rmse.push(out.rmse),
        }
        self.rows += 1;
        Ok(())
    }
}

/// Everything one row contributes to the outputs, computed in parallel.
struct RowOutput {
    params: String,
    landmarks: String,
    projected: Option<Vec<f64>>,
    cafm: Option<CafmRow>,
    failure: Option<String>,
    rmse: f64,
}

struct RowContext<'a> {
    model: &'a MorphableModel,
    scheme: &'a LandmarkScheme,
    fitter: &'a Fitter,
    outputs: Outputs,
    mesh_dir: Option<(PathBuf, MeshFormat)>,
}

fn push_height(line: &mut String, row: &InputRow) {
    if let Some(h) = row.height {
        push_num(line, h);
    }
}

impl RowContext<'_> {
    fn failure_output(&self, row: &InputRow, reason: String) -> RowOutput {
        let mut params = String::with_capacity(128);
        push_field(&mut params, &row.image);
        params.push_str(",failed,");
        push_field(&mut params, &reason);
        // Empty numeric cells up to image_height, then the height, its source and empty α.
        params.push_str(&",".repeat(PARAM_COLUMNS.len()));
        push_height(&mut params, row);
        params.push(',');
        params.push_str(row.height_source.as_str());
        params.push_str(&",".repeat(self.model.component_count()));
        params.push('\n');
        let mut landmarks = String::new();
        if self.outputs.landmarks {
            push_field(&mut landmarks, &row.image);
            landmarks.push_str(&",".repeat(2 * self.scheme.len() + 1));
            push_height(&mut landmarks, row);
            landmarks.push('\n');
        }
        RowOutput {
            params,
            landmarks,
            projected: None,
            cafm: None,
            failure: Some(reason),
            rmse: f64::NAN,
        }
    }

    fn process(
        &self,
        row: &InputRow,
        mesh_name: Option<&str>,
        workspace: &mut FitWorkspace,
        result: &mut FitResult,
    ) -> Result<RowOutput, DatasetError> {
        let fail = |message: String| RowFailure {
            file: row.file.to_path_buf(),
            line: row.line,
            field: None,
            message,
        };
        let points = match &row.points {
            Ok(p) => p,
            Err(f) => return Ok(self.failure_output(row, f.to_string())),
        };
        let frame = ImageFrame { height: row.height };
        let observed = Landmarks::new(
            points
                .iter()
                .map(|p| p.map(|q| frame.from_pixel(q)))
                .collect(),
        );
        let options = self.fitter.options();
        if let Err(e) = self.fitter.fit_into(&observed, options, workspace, result) {
            return Ok(self.failure_output(row, fail(format!("fit failed: {e}")).to_string()));
        }
        let result = &*result;
        if !fit_is_finite(result) {
            let reason = fail("degenerate: the fit has a non-finite or non-positive scale".into());
            return Ok(self.failure_output(row, reason.to_string()));
        }
        let shape = if self.outputs.needs_shape() {
            match self.model.shape(&result.alpha) {
                Ok(s) => Some(s),
                Err(e) => return Ok(self.failure_output(row, fail(e.to_string()).to_string())),
            }
        } else {
            None
        };
        let landmarks = if self.outputs.landmarks {
            match result.landmarks(self.model, self.scheme) {
                Ok(l) => {
                    let mut line = String::with_capacity(32 * l.len());
                    push_field(&mut line, &row.image);
                    for p in l {
                        let px = frame.to_pixel(p);
                        line.push(',');
                        push_num(&mut line, px[0]);
                        line.push(',');
                        push_num(&mut line, px[1]);
                    }
                    line.push(',');
                    push_height(&mut line, row);
                    line.push('\n');
                    line
                }
                Err(e) => return Ok(self.failure_output(row, fail(e.to_string()).to_string())),
            }
        } else {
            String::new()
        };
        let cam = &result.camera;
        let projected = match (&shape, self.outputs.projected) {
            (Some(s), true) => Some(
                s.vertices
                    .iter()
                    .flat_map(|&v| frame.to_pixel(cam.project(v)))
                    .collect(),
            ),
            _ => None,
        };
        let cafm = match (&shape, self.outputs.cafm) {
            (Some(s), true) => Some(cafm_row(result, s)),
            _ => None,
        };
        if let (Some(s), Some((dir, format)), Some(name)) = (&shape, &self.mesh_dir, mesh_name) {
            let mesh = TriMesh {
                positions: s.vertices.clone(),
                triangles: self.model.triangles().to_vec(),
            };
            let path = dir.join(format!("{name}.{}", mesh_extension(*format)));
            cafm_mesh::write(&path, &mesh, *format)?;
        }
        Ok(RowOutput {
            params: params_line(row, result),
            landmarks,
            projected,
            cafm,
            failure: None,
            rmse: result.rmse,
        })
    }
}

fn fit_is_finite(r: &FitResult) -> bool {
    let c = &r.camera;
    c.scale.is_finite()
        && c.scale > 0.0
        && c.translation.iter().all(|t| t.is_finite())
        && c.rotation.rows().iter().flatten().all(|v| v.is_finite())
        && r.alpha.iter().all(|a| a.is_finite())
        && r.rmse.is_finite()
        && r.objective.is_finite()
}

fn params_line(row: &InputRow, r: &FitResult) -> String {
    let mut line = String::with_capacity(64 + 24 * (20 + r.alpha.len()));
    push_field(&mut line, &row.image);
    line.push_str(",ok,,");
    let c = &r.camera;
    let a = &r.angles;
    let mut values = vec![c.scale, a.pitch, a.yaw, a.roll];
    values.extend(c.rotation.rows().iter().flatten());
    values.extend([c.translation[0], c.translation[1], r.rmse, r.objective]);
    for v in values {
        push_num(&mut line, v);
        line.push(',');
    }
    line.push_str(&r.iterations.to_string());
    line.push(',');
    line.push_str(r.convergence.as_str());
    line.push(',');
    push_height(&mut line, row);
    line.push(',');
    line.push_str(row.height_source.as_str());
    for &alpha in &r.alpha {
        line.push(',');
        push_num(&mut line, alpha);
    }
    line.push('\n');
    line
}

/// The reference's per-image arrays: f, R, angles, `t = (tx, ty, 1)`, `S(α)` as a column,
/// and `f·R·X + t` with z shifted so its minimum is 0.
fn cafm_row(r: &FitResult, shape: &cafm_model::Shape) -> CafmRow {
    let c = &r.camera;
    let rows = c.rotation.rows();
    let mut rotation = [0.0; 9];
    for (dst, src) in rotation.iter_mut().zip(rows.iter().flatten()) {
        *dst = *src;
    }
    let generated: Vec<f64> = shape.vertices.iter().flatten().copied().collect();
    let posed: Vec<[f64; 3]> = shape.vertices.iter().map(|&v| c.posed(v)).collect();
    let zmin = posed.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    let transformed = posed
        .iter()
        .flat_map(|p| [p[0], p[1], p[2] - zmin])
        .collect();
    CafmRow {
        scale: c.scale,
        rotation,
        angles: [r.angles.pitch, r.angles.yaw, r.angles.roll],
        translation: [c.translation[0], c.translation[1], 1.0],
        generated,
        transformed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_parse_and_print_round_trip() {
        let o: Outputs = "params,projected,landmarks,cafm,meshes-glb"
            .parse()
            .unwrap();
        assert!(o.projected && o.landmarks && o.cafm);
        assert_eq!(o.meshes, Some(MeshFormat::Glb));
        assert_eq!(o.to_string(), "params,projected,landmarks,cafm,meshes-glb");
        assert_eq!(Outputs::default().to_string(), "params,cafm");
        assert_eq!("params".parse::<Outputs>().unwrap(), Outputs::PARAMS_ONLY);
        assert!("params,bogus".parse::<Outputs>().is_err());
        assert!("meshes-obj,meshes-ply".parse::<Outputs>().is_err());
    }

    #[test]
    fn p95_is_the_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = rmse_stats(&mut v);
        assert_eq!(s.p95, Some(95.0));
        assert_eq!(s.mean, Some(50.5));
        assert_eq!(rmse_stats(&mut [7.0]).p95, Some(7.0));
        assert_eq!(rmse_stats(&mut []).mean, None);
    }

    #[test]
    fn scheme_choice_tells_names_from_files() {
        assert_eq!(
            SchemeChoice::parse("cat9"),
            SchemeChoice::Named("cat9".into())
        );
        assert_eq!(
            SchemeChoice::parse("my.toml"),
            SchemeChoice::File("my.toml".into())
        );
        assert_eq!(SchemeChoice::parse("a/b"), SchemeChoice::File("a/b".into()));
    }

    #[test]
    fn params_header_has_the_stated_columns() {
        let h = params_header(3);
        assert_eq!(
            h,
            "image,status,reason,scale,pitch,yaw,roll,r00,r01,r02,r10,r11,r12,r20,r21,r22,tx,ty,\
             rmse_px,objective,iterations,converged,image_height,height_source,alpha_0,alpha_1,\
             alpha_2\n"
        );
    }
}
