//! A whole run: read a landmark input in chunks, fit each chunk in parallel, write the outputs
//! in input order, rename them into place, and summarise.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use cafm_fit::{BatchWorkspace, FitError, FitResult, Fitter, Landmarks};
use cafm_model::{LandmarkScheme, MorphableModel};
use rayon::prelude::*;
use sha2::Digest;

use crate::error::DatasetError;
use crate::estimate::OutputEstimate;
use crate::generation::Commit;
use crate::grouping::GroupedInput;
use crate::input::{InputFormat, InputRow, LandmarkReader, csv_scheme_from_header};
use crate::options::{Progress, RunOptions, SchemeChoice};
use crate::output::{MeshNamer, WriterSpec, Writers, push_field};
use crate::row::{
    RowContext, RowOutput, UNCERTAINTY_COLUMNS, extend_line, landmarks_header, params_header,
    weight_columns,
};
use crate::summary::{ModelRecord, OptionsRecord, Summary, Tally, Timing, rmse_stats};

/// The last column of `params.csv` in a `--group-by` run: the row's group cell.
pub const GROUP_COLUMN: &str = "group";
/// Rows per chunk when only small per-row outputs are written.
const CHUNK_ROWS: usize = 4096;
/// Rows per chunk when a per-vertex output is written (about 80 kB per row for CAFM).
const CHUNK_ROWS_SHAPES: usize = 256;
/// The first chunk's rows: the workers wait for it, so it is small, and each later chunk
/// doubles up to the run's chunk size (a first chunk of 4096 rows kept a one-thread job's
/// worker idle for its first 20 ms, an eighth of a 10,000-row `--outputs params` job).
const FIRST_CHUNK_ROWS: usize = 128;
/// Rows per lane-batched fit call (a worker's unit of work; rows with the same landmark
/// mask within it share SIMD batches of eight).
const LANE_ROWS: usize = 64;

/// Where a run's rows come from.
enum Input {
    /// Streamed in chunks (every run without `--group-by`).
    Stream(LandmarkReader),
    /// Read whole, with each row's group (`--group-by`).
    Grouped {
        column: String,
        header: String,
        input: GroupedInput,
    },
}

impl Input {
    fn total_rows(&self) -> Option<u64> {
        match self {
            Input::Stream(r) => r.total_rows(),
            Input::Grouped { input, .. } => Some(input.rows.len() as u64),
        }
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
    input: Input,
    fitter: Fitter,
    pool: rayon::ThreadPool,
    total_bytes: Option<u64>,
    expected: OutputEstimate,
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
        let group = match &options.group_by {
            Some(column) => {
                check_group_options(&options)?;
                Some((column, crate::grouping::group_column(path, format, column)?))
            }
            None => None,
        };
        let (scheme, scheme_file) = match &options.scheme {
            SchemeChoice::File(file) => (
                LandmarkScheme::read(file, model.vertex_count())?,
                Some(file.clone()),
            ),
            SchemeChoice::Named(name) => (named_scheme(model, name)?, None),
            SchemeChoice::Default => match (format.default_scheme(), &group) {
                (Some(name), _) => (named_scheme(model, name)?, None),
                (None, Some((_, (header, index)))) => (
                    crate::grouping::scheme_from_header(path, header, *index, model.schemes())?
                        .clone(),
                    None,
                ),
                (None, None) => (csv_scheme_from_header(path, model.schemes())?.clone(), None),
            },
        };
        let input = match group {
            Some((column, (_, index))) => Input::Grouped {
                column: column.clone(),
                header: GROUP_COLUMN.to_string(),
                input: crate::grouping::read_grouped(path, index, &scheme, options.image_height)?,
            },
            None => Input::Stream(LandmarkReader::open(
                path,
                format,
                &scheme,
                options.image_height,
            )?),
        };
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
        let model_path = model.provenance().path.clone();
        let mut inputs: Vec<(&str, &Path)> = vec![("landmark input", path.as_path())];
        if let Some(p) = &model_path {
            inputs.push(("model", p.as_path()));
        }
        if let Some(p) = &scheme_file {
            inputs.push(("scheme file", p.as_path()));
        }
        crate::generation::check_not_inputs(&options.out, &inputs)?;
        let expected = crate::estimate::check_space(
            model,
            scheme.len(),
            &options.outputs,
            input.total_rows(),
            path,
            &options.out,
        )?;
        Ok(Self {
            model,
            options,
            format,
            scheme,
            scheme_file,
            input,
            fitter,
            pool,
            total_bytes,
            expected,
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
        self.input.total_rows()
    }

    /// The expected size of the outputs, checked against the free space by [`Job::prepare`];
    /// [`OutputEstimate::describe`] is the line to print before running.
    pub fn expected_output(&self) -> &OutputEstimate {
        &self.expected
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
        lines.push(match &self.input {
            Input::Stream(reader) => reader.header_description(),
            Input::Grouped { column, input, .. } => format!(
                "first line: a header; grouped by column {column:?}: {} rows in {} groups, one \
                 shape per group (read whole before fitting)",
                input.rows.len(),
                input.groups.len()
            ),
        });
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
        let iterations = match o.fit.method {
            cafm_fit::Method::Paper => format!("{} Algorithm 1 iterations", o.fit.iterations),
            _ => format!(
                "Newton steps from {} Algorithm 1 iteration{}",
                o.fit.start_iterations,
                if o.fit.start_iterations == 1 { "" } else { "s" }
            ),
        };
        lines.push(format!(
            "fit: method {}, λ = {}, {iterations}, {} threads",
            o.fit.method,
            self.fitter.lambda(&o.fit),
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
        let mut params_header = params_header(k);
        if outputs.uncertainty {
            let cells: String = UNCERTAINTY_COLUMNS
                .iter()
                .map(|c| format!(",{c}"))
                .collect();
            extend_line(&mut params_header, &cells);
        }
        if let Input::Grouped { header, .. } = &self.input {
            extend_line(&mut params_header, &format!(",{header}"));
        }
        let mut landmarks_header = landmarks_header(&self.scheme);
        if !self.options.fit.loss.is_squared() {
            extend_line(&mut landmarks_header, &weight_columns(&self.scheme));
        }
        let spec = WriterSpec {
            params_header: &params_header,
            projected_vertices: outputs.projected.then_some(n),
            landmarks_header: outputs.landmarks.then_some(landmarks_header.as_str()),
            cafm_vertices: outputs.cafm.then_some(n),
            meshes: outputs.meshes,
            vertex_sigma_vertices: outputs.uncertainty.then_some(n),
            overlays: outputs.overlays,
        };
        let commit = Commit::begin(&self.options.out, &spec.names())?;
        let mut writers = Writers::create(commit.dir(), &spec)?;
        let chunk_rows = if outputs.needs_shape() || outputs.uncertainty {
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
            #[cfg(feature = "overlays")]
            overlay: writers
                .overlay_dir()
                .map(|dir| crate::overlay::OverlayTarget {
                    dir: dir.to_path_buf(),
                    format: self.format,
                    images: self.options.images.clone(),
                }),
        };
        let mut namer = (outputs.meshes.is_some() || outputs.overlays).then(MeshNamer::default);
        let mut tally = Tally::default();
        let mut groups = None;
        match &mut self.input {
            Input::Stream(reader) => stream_rows(
                &self.pool,
                reader,
                self.total_bytes,
                &ctx,
                chunk_rows,
                &mut namer,
                &mut writers,
                &mut tally,
                progress,
            )?,
            Input::Grouped { input, .. } => {
                groups = Some(input.groups.len() as u64);
                grouped_rows(
                    &self.pool,
                    input,
                    &ctx,
                    chunk_rows,
                    &mut namer,
                    &mut writers,
                    &mut tally,
                    progress,
                )?
            }
        }
        #[cfg(feature = "overlays")]
        if let Some(dir) = writers.overlay_dir() {
            crate::overlay::write_contact_sheet(dir, std::mem::take(&mut tally.sheet))?;
        }
        let Tally {
            rows,
            failures,
            warnings,
            mut rmse,
            heights,
            not_converged,
            fixed_iterations,
            ..
        } = tally;

        let o = &self.options;
        let provenance = model.provenance();
        let mut summary = Summary {
            run: commit.run().to_string(),
            rows,
            fitted: rmse.len() as u64,
            not_converged,
            fixed_iterations,
            groups,
            failed: failures.len() as u64,
            failures,
            warnings,
            height_sources: heights,
            rmse_px: rmse_stats(&mut rmse),
            options: OptionsRecord {
                landmarks: o.landmarks.clone(),
                format: self.format.to_string(),
                scheme: self.scheme.name.clone(),
                scheme_file: self.scheme_file.clone(),
                method: o.fit.method.to_string(),
                lambda: self.fitter.lambda(&o.fit),
                iterations: o.fit.iterations,
                outputs: o.outputs.to_string(),
                image_height: o.image_height,
                group_by: o.group_by.clone(),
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
            expected_output: self.expected.clone(),
            timing: Timing {
                wall_seconds: 0.0,
                fits_per_second: 0.0,
                threads: self.threads(),
            },
        };
        let started = self.started;
        let files = commit.finish(writers, |names| {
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

pub(crate) fn named_scheme(
    model: &MorphableModel,
    name: &str,
) -> Result<LandmarkScheme, DatasetError> {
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

/// A fitted chunk: its rows and what each contributes.
pub(crate) type FittedChunk = (
    Vec<(InputRow, Option<String>)>,
    Vec<Result<RowOutput, DatasetError>>,
);

/// Streams a run's rows: reads chunks, fits each on the pool, writes them in input order.
#[allow(clippy::too_many_arguments)]
fn stream_rows(
    pool: &rayon::ThreadPool,
    reader: &mut LandmarkReader,
    total_bytes: Option<u64>,
    ctx: &RowContext<'_>,
    chunk_rows: usize,
    namer: &mut Option<MeshNamer>,
    writers: &mut Writers,
    tally: &mut Tally,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(), DatasetError> {
    let mut read: u64 = 0;
    // A two-stage pipeline: while the pool fits chunk k, this thread reads chunk k + 1 and
    // then writes chunk k, so reading and writing do not leave the workers idle. At most
    // two chunks are in flight.
    pool.in_place_scope(|scope| -> Result<(), DatasetError> {
        let mut in_flight: Option<mpsc::Receiver<FittedChunk>> = None;
        let mut size = chunk_rows.min(FIRST_CHUNK_ROWS);
        loop {
            let mut chunk: Vec<(InputRow, Option<String>)> = Vec::with_capacity(size);
            for row in reader.by_ref().take(size) {
                let row = row?;
                let name = namer.as_mut().map(|nm| nm.name(&row.image, read));
                read += 1;
                chunk.push((row, name));
            }
            size = (2 * size).min(chunk_rows);
            let next = (!chunk.is_empty()).then(|| {
                let (tx, rx) = mpsc::channel();
                scope.spawn(move |_| {
                    // Parts of LANE_ROWS rows fitted by the lane-batched path (results
                    // bit-identical to one by one); one scratch workspace per worker.
                    let results = chunk
                        .par_chunks(LANE_ROWS)
                        .map_init(
                            || (BatchWorkspace::new(), Vec::new(), Vec::new()),
                            |(ws, observed, fits), part| {
                                observed.clear();
                                observed.extend(part.iter().map(|(row, _)| {
                                    ctx.observed(row)
                                        .unwrap_or_else(|| Landmarks::new(Vec::new()))
                                }));
                                let options = ctx.fitter.options();
                                ctx.fitter.fit_many_into(observed, options, ws, fits);
                                part.iter()
                                    .zip(fits.iter())
                                    .map(|((row, name), fit)| {
                                        ctx.output(row, name.as_deref(), fit.as_ref())
                                    })
                                    .collect::<Vec<_>>()
                            },
                        )
                        .flatten_iter()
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
                    tally.add(writers, row, result?)?;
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
    })
}

/// Fits every group of a `--group-by` input on the pool (one α per group), then formats
/// and writes the rows in input order, `chunk_rows` at a time; each `params.csv` line gains
/// the row's group cell.
#[allow(clippy::too_many_arguments)]
fn grouped_rows(
    pool: &rayon::ThreadPool,
    input: &GroupedInput,
    ctx: &RowContext<'_>,
    chunk_rows: usize,
    namer: &mut Option<MeshNamer>,
    writers: &mut Writers,
    tally: &mut Tally,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(), DatasetError> {
    let rows = &input.rows;
    let fitted: Vec<Vec<(usize, Result<FitResult, FitError>)>> = pool.install(|| {
        input
            .groups
            .par_iter()
            .map(|members| fit_members(ctx, rows, members))
            .collect()
    });
    let mut fits: Vec<Option<Result<FitResult, FitError>>> =
        (0..rows.len()).map(|_| None).collect();
    for (i, fit) in fitted.into_iter().flatten() {
        fits[i] = Some(fit);
    }
    let total_rows = Some(rows.len() as u64);
    let mut start = 0;
    while start < rows.len() {
        let end = (start + chunk_rows).min(rows.len());
        let names: Vec<Option<String>> = (start..end)
            .map(|i| namer.as_mut().map(|nm| nm.name(&rows[i].image, i as u64)))
            .collect();
        let outputs: Vec<Result<RowOutput, DatasetError>> = pool.install(|| {
            (start..end)
                .into_par_iter()
                .zip(names.par_iter())
                .map(|(i, name)| {
                    let missing = FitError::Group {
                        message: "the row was not fitted".into(),
                    };
                    let fit = match &fits[i] {
                        Some(Ok(r)) => Ok(r),
                        Some(Err(e)) => Err(e),
                        None => Err(&missing),
                    };
                    let mut out = ctx.output(&rows[i], name.as_deref(), fit)?;
                    let mut cell = String::from(",");
                    push_field(&mut cell, &input.keys[i]);
                    extend_line(&mut out.params, &cell);
                    Ok(out)
                })
                .collect()
        });
        for (i, out) in (start..end).zip(outputs) {
            tally.add(writers, &rows[i], out?)?;
            fits[i] = None;
        }
        progress(&Progress {
            rows: tally.rows,
            total_rows,
            bytes: None,
            total_bytes: None,
        });
        start = end;
    }
    Ok(())
}

/// One group's fits, by row index. Rows whose points did not parse are left to
/// [`RowContext::output`] (which writes their failure); a row whose own fit fails (too few
/// landmarks, a degenerate camera) fails with that reason and the group is fitted without it.
fn fit_members(
    ctx: &RowContext<'_>,
    rows: &[InputRow],
    members: &[usize],
) -> Vec<(usize, Result<FitResult, FitError>)> {
    let mut out = Vec::with_capacity(members.len());
    let mut active: Vec<(usize, Landmarks)> = Vec::with_capacity(members.len());
    for &i in members {
        match ctx.observed(&rows[i]) {
            Some(l) => active.push((i, l)),
            None => out.push((
                i,
                Err(FitError::Group {
                    message: "the row's points did not parse".into(),
                }),
            )),
        }
    }
    while !active.is_empty() {
        let sets: Vec<Landmarks> = active.iter().map(|(_, l)| l.clone()).collect();
        match ctx.fitter.fit_group(&sets) {
            Ok(group) => {
                out.extend(
                    active
                        .iter()
                        .map(|(i, _)| *i)
                        .zip(group.images.into_iter().map(Ok)),
                );
                break;
            }
            Err(FitError::GroupImage { image, source }) => {
                let (i, _) = active.remove(image);
                out.push((i, Err(*source)));
            }
            Err(e) => {
                let message = e.to_string();
                out.extend(active.drain(..).map(|(i, _)| {
                    (
                        i,
                        Err(FitError::Group {
                            message: message.clone(),
                        }),
                    )
                }));
            }
        }
    }
    out
}

/// Refuses options a grouped run cannot honour.
fn check_group_options(options: &RunOptions) -> Result<(), DatasetError> {
    let refuse = |what: &str| {
        Err(DatasetError::Options {
            message: format!("--group-by {what}"),
        })
    };
    if options.fit.method != cafm_fit::Method::Exact {
        return refuse("needs --method exact (one shape for several images is a joint fit)");
    }
    if !options.fit.loss.is_squared() {
        return refuse("fits with the squared loss only (a robust group fit is not built yet)");
    }
    if options.outputs.uncertainty {
        return refuse(
            "cannot write the uncertainty output yet (the group posterior is not wired in)",
        );
    }
    Ok(())
}
