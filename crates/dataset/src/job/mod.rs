//! A whole run: read a landmark input in chunks, fit each chunk in parallel, write the outputs
//! in input order, rename them into place, and summarise.

mod describe;
mod grouped;
mod stream;
mod workers;

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use cafm_fit::Fitter;
use cafm_model::{LandmarkScheme, MorphableModel, Symmetry};
use sha2::Digest;

use crate::commit::Commit;
use crate::error::DatasetError;
use crate::estimate::OutputEstimate;
use crate::grouping::GroupedInput;
use crate::input::{InputFormat, LandmarkInput, LandmarkReader};
use crate::names::is_replaced_by_a_run;
use crate::noise::NoiseRecord;
use crate::options::{Progress, RunOptions, SchemeChoice};
use crate::output::{MeshNamer, WriterSpec, Writers};
use crate::row::{
    RowContext, UNCERTAINTY_COLUMNS, extend_line, landmarks_header, params_header, weight_columns,
};
use crate::summary::{ModelRecord, OptionsRecord, Summary, Tally, Timing, rmse_stats};
use workers::{Workers, cores};

/// The last column of `params.csv` in a grouped run ([`RunOptions::group_by`]): the row's
/// group cell.
pub const GROUP_COLUMN: &str = "group";
/// Rows per chunk when only small per-row outputs are written.
const CHUNK_ROWS: usize = 4096;
/// Rows per chunk when a per-vertex output is written (about 80 kB per row for CAFM).
const CHUNK_ROWS_SHAPES: usize = 256;

/// Where a run's rows come from.
enum Input {
    /// Streamed in chunks (every run without `group_by`).
    Stream(LandmarkReader),
    /// Read whole, with each row's group (`group_by`).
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
    /// The scheme's pairs, when rows are checked for swapped labels.
    symmetry: Option<Symmetry>,
    /// The first pass's estimate (`auto_loss_scale` with a robust loss).
    noise: Option<NoiseRecord>,
    pool: rayon::ThreadPool,
    workers: Workers,
    total_bytes: Option<u64>,
    expected: OutputEstimate,
    #[cfg(feature = "texture")]
    layout: Option<cafm_texture::Layout>,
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
    /// header, unknown scheme, bad options, an output folder over an input) is reported here,
    /// before any output exists.
    pub fn prepare(model: &'m MorphableModel, options: RunOptions) -> Result<Self, DatasetError> {
        let started = Instant::now();
        let path = &options.landmarks;
        let mut landmarks = LandmarkInput::open(path)?;
        let format = match options.format {
            Some(f) => f,
            None => landmarks.detect()?,
        };
        let group = match &options.group_by {
            Some(column) => {
                grouped::check_group_options(&options)?;
                Some((column, crate::grouping::group_column(path, format, column)?))
            }
            None => None,
        };
        let mut file_symmetry = None;
        let (scheme, scheme_file) = match &options.scheme {
            SchemeChoice::File(file) => {
                // As `LandmarkScheme::read`, keeping the file's pairs for `check_swaps`.
                let read = LandmarkScheme::read_full(file, model.vertex_count())?;
                file_symmetry = read.symmetry;
                (read.scheme, Some(file.clone()))
            }
            SchemeChoice::Named(name) => (named_scheme(model, name)?, None),
            SchemeChoice::Default => match (format.default_scheme(), &group) {
                (Some(name), _) => (named_scheme(model, name)?, None),
                (None, Some((_, (header, index)))) => (
                    crate::grouping::scheme_from_header(path, header, *index, model.schemes())?
                        .clone(),
                    None,
                ),
                (None, None) => (landmarks.scheme_from_header(model.schemes())?.clone(), None),
            },
        };
        let input = match group {
            Some((column, (_, index))) => Input::Grouped {
                column: column.clone(),
                header: GROUP_COLUMN.to_string(),
                input: crate::grouping::read_grouped(path, index, &scheme, options.image_height)?,
            },
            None => Input::Stream(landmarks.reader(format, &scheme, options.image_height)?),
        };
        let symmetry = if options.check_swaps {
            let sym = file_symmetry.or_else(|| Symmetry::builtin(&scheme));
            Some(sym.ok_or_else(|| DatasetError::NoSymmetry {
                scheme: scheme.name.clone(),
            })?)
        } else {
            None
        };
        let auto_scale = options.auto_loss_scale && !options.fit.loss.is_squared();
        if auto_scale && !(path.is_file() || path.is_dir()) {
            return Err(DatasetError::AutoScaleNeedsAFile { path: path.clone() });
        }
        let mut fitter = Fitter::new(model, &scheme, options.fit)?;
        let total_bytes = match format {
            InputFormat::Cat9 => None,
            _ => std::fs::metadata(path).ok().map(|m| m.len()),
        };
        check_output_folder(model, &options, scheme_file.as_deref())?;
        let expected =
            crate::estimate::check_space(model, scheme.len(), &options, input.total_rows())?;
        let workers = Workers::choose(
            options.threads,
            Some((expected.rows, expected.rows_exact)),
            cores(),
        )?;
        #[cfg(feature = "texture")]
        let layout = if options.outputs.texture {
            let threads = workers.threads.unwrap_or_else(cores);
            crate::texture::check_texture_size(options.texture_size, threads)?;
            Some(crate::texture::prepare_layout(model, options.texture_size)?)
        } else {
            None
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers.threads.unwrap_or(0))
            .thread_name(|i| format!("fit-dataset-{i}"))
            .build()
            .map_err(|source| DatasetError::ThreadPool {
                threads: workers.threads.unwrap_or_else(cores),
                source,
            })?;
        let mut options = options;
        let noise = if auto_scale {
            // A second reader of the same file: the run's own is still at its first row.
            let path = &options.landmarks;
            let reader = LandmarkReader::open(path, format, &scheme, options.image_height)?;
            let noise = crate::noise::first_pass(&pool, &fitter, &options.fit, reader, path)?;
            options.fit.loss = options.fit.loss.kind().with_scale(noise.loss_scale);
            fitter = Fitter::new(model, &scheme, options.fit)?;
            Some(noise)
        } else {
            None
        };
        Ok(Self {
            model,
            options,
            format,
            scheme,
            scheme_file,
            input,
            fitter,
            symmetry,
            noise,
            pool,
            workers,
            total_bytes,
            expected,
            #[cfg(feature = "texture")]
            layout,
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

    /// The worker threads asked for, when fewer start ([`Job::threads`]): at most one per row
    /// and a few per core of the machine.
    pub fn threads_asked(&self) -> Option<usize> {
        self.workers.capped.map(|c| c.asked)
    }

    /// Rows in the input, when known before reading.
    pub fn total_rows(&self) -> Option<u64> {
        self.input.total_rows()
    }

    /// The loss the rows are fitted with: the options' own, or with the scale the first
    /// pass chose ([`RunOptions::auto_loss_scale`]).
    pub fn loss(&self) -> cafm_fit::Loss {
        self.options.fit.loss
    }

    /// The first pass's noise estimate and the scale chosen, for a robust run with
    /// [`RunOptions::auto_loss_scale`].
    pub fn noise_estimate(&self) -> Option<&NoiseRecord> {
        self.noise.as_ref()
    }

    /// The expected size of the outputs, checked against the free space by [`Job::prepare`];
    /// [`OutputEstimate::describe`] is the line to print before running.
    pub fn expected_output(&self) -> &OutputEstimate {
        &self.expected
    }

    /// Runs: reads in chunks, fits each chunk on the pool, writes rows in input order, renames
    /// the outputs into place and writes `summary.json`. `progress` is called after every chunk.
    pub fn run(mut self, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, DatasetError> {
        let model = self.model;
        let n = model.vertex_count();
        let outputs = self.options.outputs;
        let robust = !self.options.fit.loss.is_squared();
        let mut params_header = params_header(model.component_count(), robust);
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
            textures: outputs.texture,
            swaps_header: self
                .symmetry
                .is_some()
                .then_some(crate::swaps::SWAPS_HEADER),
        };
        let commit = Commit::begin(&self.options.out, &spec.names())?;
        let shown = commit.shown().clone();
        let (writers, tally, groups) = self
            .write_rows(&commit, &spec, progress)
            .map_err(|e| shown.error(e))?;
        let mut summary = self.summary(commit.run(), tally, groups);
        let started = self.started;
        let rows = summary.rows;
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

    /// Opens the outputs in the generation folder and writes every row into them; returns
    /// the writers (to commit), the tally and the number of groups of a grouped run.
    fn write_rows(
        &mut self,
        commit: &Commit,
        spec: &WriterSpec<'_>,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<(Writers, Tally, Option<u64>), DatasetError> {
        let outputs = self.options.outputs;
        let mut writers = Writers::create(commit.dir(), spec)?;
        let chunk_rows = if outputs.needs_shape() || outputs.uncertainty {
            CHUNK_ROWS_SHAPES
        } else {
            CHUNK_ROWS
        };
        let ctx = RowContext {
            model: self.model,
            scheme: &self.scheme,
            fitter: &self.fitter,
            outputs,
            mesh_dir: writers.mesh_dir().map(|(d, f)| (d.to_path_buf(), f)),
            symmetry: self.symmetry.as_ref(),
            #[cfg(feature = "overlays")]
            overlay: writers
                .overlay_dir()
                .map(|dir| crate::overlay::OverlayTarget {
                    dir: dir.to_path_buf(),
                    format: self.format,
                    images: self.options.images.clone(),
                    encoding: self.options.overlay_format,
                }),
            #[cfg(feature = "texture")]
            texture: match (writers.texture_dir(), self.layout.take()) {
                (Some(dir), Some(layout)) => Some(crate::texture::TextureTarget {
                    dir: dir.to_path_buf(),
                    layout,
                    format: self.format,
                    images: self.options.images.clone(),
                }),
                _ => None,
            },
        };
        let mut namer = (outputs.meshes.is_some() || outputs.overlays || outputs.texture)
            .then(MeshNamer::default);
        let mut tally = Tally::default();
        let mut groups = None;
        let mut sink = stream::Sink {
            namer: &mut namer,
            writers: &mut writers,
            tally: &mut tally,
            progress,
        };
        match &mut self.input {
            Input::Stream(reader) => stream::stream_rows(
                &self.pool,
                reader,
                self.total_bytes,
                &ctx,
                chunk_rows,
                &mut sink,
            )?,
            Input::Grouped { input, .. } => {
                groups = Some(input.groups.len() as u64);
                grouped::grouped_rows(&self.pool, input, &ctx, chunk_rows, &mut sink)?
            }
        }
        #[cfg(feature = "overlays")]
        if let Some(dir) = writers.overlay_dir() {
            crate::overlay::write_contact_sheet(dir, std::mem::take(&mut tally.sheet))?;
        }
        Ok((writers, tally, groups))
    }

    /// The summary of the rows tallied (its `files` and wall time are filled in at the commit).
    fn summary(&self, run: &str, tally: Tally, groups: Option<u64>) -> Summary {
        let Tally {
            rows,
            failures,
            warnings,
            mut rmse,
            heights,
            not_converged,
            fixed_iterations,
            weights,
            swaps,
            ..
        } = tally;
        let robust = !self.options.fit.loss.is_squared();
        let o = &self.options;
        let provenance = self.model.provenance();
        Summary {
            run: run.to_string(),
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
            noise_estimate: self.noise,
            robust_weights: robust.then_some(weights),
            swap_flags: self.symmetry.is_some().then_some(swaps.len() as u64),
            swaps,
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
                loss: robust.then(|| o.fit.loss.kind().to_string()),
                loss_scale: o.fit.loss.scale(),
            },
            model: ModelRecord {
                path: provenance.path.clone(),
                sha256: provenance
                    .sha256
                    .clone()
                    .or_else(|| provenance.path.as_deref().and_then(file_sha256)),
                description: provenance.description.clone(),
                vertices: self.model.vertex_count(),
                components: self.model.component_count(),
            },
            files: Vec::new(),
            expected_output: self.expected.clone(),
            timing: Timing {
                wall_seconds: 0.0,
                fits_per_second: 0.0,
                threads: self.threads(),
                threads_asked: self.threads_asked(),
            },
        }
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
    model
        .scheme(name)
        .cloned()
        .ok_or_else(|| DatasetError::UnknownScheme {
            name: name.to_string(),
            available: model.schemes().iter().map(|s| s.name.clone()).collect(),
        })
}

/// Refuses an output folder that is, or would replace, one of the run's inputs (the landmark
/// file, or a `cat9` folder's `.cat` files and JPEGs; the model, or a release folder's files;
/// the scheme file; the photo folder), and one that exists and is not a folder.
fn check_output_folder(
    model: &MorphableModel,
    options: &RunOptions,
    scheme_file: Option<&Path>,
) -> Result<(), DatasetError> {
    let mut inputs = cafm_atomic::Inputs::new();
    let landmarks = &options.landmarks;
    if landmarks.is_dir() {
        inputs.dir("landmark input", landmarks, true, &|p| {
            p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                ["cat", "jpg", "jpeg"]
                    .iter()
                    .any(|x| e.eq_ignore_ascii_case(x))
            })
        });
    } else {
        inputs.file("landmark input", landmarks);
    }
    if let Some(p) = &model.provenance().path {
        if p.is_dir() {
            inputs.dir("model", p, false, &|f| {
                f.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| cafm_model::CAFM_RELEASE_FILES.contains(&n))
            });
        } else {
            inputs.file("model", p);
        }
    }
    if let Some(p) = scheme_file {
        inputs.file("scheme file", p);
    }
    if let Some(p) = &options.images {
        inputs.file("photo folder", p);
    }
    inputs.check_folder(&options.out, &is_replaced_by_a_run)?;
    // After the input checks: an output folder at an input is better said as such.
    if std::fs::metadata(&options.out).is_ok_and(|m| !m.is_dir()) {
        return Err(DatasetError::OutputNotAFolder {
            path: options.out.clone(),
        });
    }
    Ok(())
}

fn file_sha256(path: &Path) -> Option<String> {
    if !path.is_file() {
        return None;
    }
    let bytes = std::fs::read(path).ok()?;
    let digest = sha2::Sha256::digest(&bytes);
    Some(digest.iter().map(|b| format!("{b:02x}")).collect())
}
