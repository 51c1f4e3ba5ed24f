//! `cargo xtask evaluate` and `cargo xtask calibrate-scheme`: thin CLI glue over
//! `cafm::eval` (which documents the measures).

use crate::arg;
use crate::flags::dataset_error;
use crate::guard::{add_model, check_output};
use crate::ui::{errln, outln};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cafm::atomic::Inputs;
use cafm::dataset::{InputFormat, LandmarkInput, LandmarkReader};
use cafm::eval::{
    CalibrateOptions, EvalOptions, EvalReport, Normaliser, Sample, calibrate, check_swaps,
    cross_validate, evaluate, evaluate_samples, read_samples, scheme_json, swaps_csv,
};
use cafm::fit::{FitOptions, Method};
use cafm::model::{LandmarkNoise, LandmarkScheme, MorphableModel, Symmetry};

/// What both commands read: model, landmarks, scheme, fit options.
#[derive(clap::Args)]
pub struct Input {
    /// Model: a released CAFM folder or a project model file.
    #[arg(long, value_name = "DIR|FILE")]
    model: PathBuf,
    /// Landmark input: a CSV file or a folder of .jpg.cat files.
    #[arg(long, value_name = "PATH")]
    landmarks: PathBuf,
    /// Input format [default: detected: folder → cat9, CSV with image and *_x columns → csv,
    /// else cafm15].
    #[arg(long, value_parser = arg::named::<InputFormat>(&InputFormat::NAMES))]
    format: Option<InputFormat>,
    /// Landmark scheme: a scheme of the model or a built-in one by name (cafm13, cat9,
    /// cat9-vertex), or a scheme file (.json/.toml); a file's `noise` is used as fit weights
    /// [default: cafm13 for cafm15, cat9 for cat9, the header's for csv].
    #[arg(long, value_name = "NAME|FILE")]
    scheme: Option<String>,
    /// Minimiser of eq. 8.
    #[arg(long, default_value = "exact", value_parser = arg::named::<Method>(&Method::NAMES))]
    method: Method,
    /// Regularisation weight λ of eq. 8 [default: 3000 for the CAFM release, 1 for models
    /// built by cafm]. Accepted range: 1e-12 to 1e9.
    #[arg(long, value_name = "L", value_parser = arg::lambda, allow_hyphen_values = true)]
    lambda: Option<f64>,
    /// What errors are divided by: `A,B` (two landmark names), `bbox`, or `auto` (the
    /// inter-ocular distance when the scheme has left_eye and right_eye, else bbox).
    #[arg(long, default_value = "auto", value_name = "A,B|bbox|auto")]
    normalise: String,
    /// Image height H for the flip y ↦ H − y when the input gives none.
    #[arg(long, value_name = "H", value_parser = arg::positive, allow_hyphen_values = true)]
    image_height: Option<f64>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N", value_parser = arg::at_least_one)]
    threads: Option<usize>,
}

struct Loaded {
    model: MorphableModel,
    scheme: LandmarkScheme,
    noise: Option<LandmarkNoise>,
    /// The scheme's symmetric pairs: a file's `pairs`, or a built-in scheme's own.
    symmetry: Option<Symmetry>,
    fit: FitOptions,
    normaliser: Normaliser,
}

impl Input {
    /// What the command reads: the model, the landmark file (or a CAT folder's `.cat` files
    /// and JPEGs), a scheme file.
    fn inputs(&self) -> Inputs {
        let mut inputs = Inputs::new();
        add_model(&mut inputs, &self.model);
        if self.landmarks.is_dir() {
            inputs.dir("landmark input", &self.landmarks, true, &|p| {
                p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    ["cat", "jpg", "jpeg"]
                        .iter()
                        .any(|x| e.eq_ignore_ascii_case(x))
                })
            });
        } else {
            inputs.file("landmark input", &self.landmarks);
        }
        if let Some(s) = &self.scheme {
            inputs.file("scheme file", Path::new(s));
        }
        inputs
    }

    /// Refuses the outputs (files, or `-` for standard output) that would replace an input.
    fn check_outputs(&self, outputs: &[(&str, Option<&Path>)]) -> anyhow::Result<()> {
        let inputs = self.inputs();
        for (flag, path) in outputs {
            if let Some(p) = path.filter(|p| *p != Path::new("-")) {
                check_output(&inputs, flag, p)?;
            }
        }
        Ok(())
    }
}

/// The model, scheme and options, and the rows: read through the input opened once, so a
/// pipe is read whole although the format and scheme were taken from its first lines.
fn load(input: &Input) -> anyhow::Result<(Loaded, LandmarkReader)> {
    let model = MorphableModel::load(&input.model).context("loading the model")?;
    let mut landmarks = LandmarkInput::open(&input.landmarks).map_err(dataset_error)?;
    let format = match input.format {
        Some(f) => f,
        None => landmarks.detect().map_err(dataset_error)?,
    };
    let mut symmetry = None;
    let (scheme, noise) = match input.scheme.as_deref().or(format.default_scheme()) {
        Some(name) if !name.ends_with(".json") && !name.ends_with(".toml") => {
            let builtin = LandmarkScheme::builtin_with_noise(name);
            match (model.scheme(name), builtin) {
                // The model's copy of a built-in scheme: the built-in's noise goes with it.
                (Some(s), Some((b, noise))) if *s == b => (b, noise),
                (Some(s), _) => (s.clone(), None),
                (None, Some((b, noise))) => {
                    b.validate(model.vertex_count()).with_context(|| {
                        format!("the built-in scheme {name} does not fit this model")
                    })?;
                    (b, noise)
                }
                (None, None) => {
                    let names: Vec<&str> =
                        model.schemes().iter().map(|s| s.name.as_str()).collect();
                    anyhow::bail!(
                        "no scheme named {}: the model has {}; built-in: {}; or pass a .json/.toml file",
                        cafm::dataset::quoted(name),
                        names.join(", "),
                        cafm::model::BUILTIN_SCHEMES.join(", ")
                    );
                }
            }
        }
        Some(file) => {
            let read = LandmarkScheme::read_full(Path::new(file), model.vertex_count())?;
            symmetry = read.symmetry;
            (read.scheme, read.noise)
        }
        None => (
            landmarks
                .scheme_from_header(model.schemes())
                .map_err(dataset_error)?
                .clone(),
            None,
        ),
    };
    let mut fit = FitOptions::for_model(&model);
    fit.method = input.method;
    if let Some(l) = input.lambda {
        fit.lambda = Some(l);
    }
    let normaliser = Normaliser::parse(&input.normalise).context("--normalise")?;
    let rows = landmarks
        .reader(format, &scheme, input.image_height)
        .map_err(dataset_error)?;
    let symmetry = symmetry.or_else(|| Symmetry::builtin(&scheme));
    let loaded = Loaded {
        model,
        scheme,
        noise,
        symmetry,
        fit,
        normaliser,
    };
    Ok((loaded, rows))
}

/// Writes `text` to `path` atomically (`crate::write::file`), or to standard output for `-`.
fn write_out(path: &Path, text: &str) -> anyhow::Result<()> {
    if path == Path::new("-") {
        let mut out = std::io::stdout().lock();
        return match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
            // A closed pipe (`| head`) is the reader's choice, not an error.
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
            other => other.context("writing to standard output"),
        };
    }
    crate::write::file(path, text.as_bytes())
}

/// Arguments of `evaluate`.
#[derive(clap::Args)]
#[command(after_help = "\
Leave-one-landmark-out: each annotated landmark of each row is predicted from a fit to the \
row's other landmarks; errors are divided by the normaliser. Prints a table (mean, median, \
p90 per landmark and overall). Rows that cannot be evaluated are counted and listed in the JSON \
with their reason. Files are written under temporary names and renamed when complete.

Exit status: 0 if every annotated landmark was evaluated, 2 if some were not, 1 on a fatal \
error (nothing is written then).")]
pub struct EvaluateArgs {
    #[command(flatten)]
    input: Input,
    /// Write the full report (per landmark, per row) as JSON to FILE, or `-` for stdout.
    #[arg(long, value_name = "FILE|-")]
    json: Option<PathBuf>,
    /// Flag annotations whose error exceeds K × that landmark's median (annotation QC).
    #[arg(long, value_name = "K")]
    flag: Option<f64>,
    /// Where the flags go, as CSV (image,landmark,error,predicted_x,predicted_y).
    #[arg(long, default_value = "flags.csv", value_name = "FILE|-")]
    flag_out: PathBuf,
    /// With --flag and a scheme with symmetric pairs: where the rows far better with a
    /// label swap (eyes, ears, mirror) go, as CSV (image,line,swap,objective,
    /// swapped_objective,rmse,swapped_rmse) [default: swaps.csv beside --flag-out].
    #[arg(long, value_name = "FILE")]
    swap_out: Option<PathBuf>,
}

/// Runs `evaluate`.
pub fn run_evaluate(args: EvaluateArgs) -> anyhow::Result<ExitCode> {
    let stdout_used = [
        args.json.as_deref(),
        args.flag.map(|_| args.flag_out.as_path()),
    ]
    .iter()
    .filter(|p| **p == Some(Path::new("-")))
    .count();
    anyhow::ensure!(
        stdout_used <= 1,
        "only one of --json and --flag-out can be `-`"
    );
    if let Some(k) = args.flag {
        anyhow::ensure!(k.is_finite() && k > 0.0, "--flag must be > 0, got {k}");
    }
    let swap_out = args.flag.map(|_| match &args.swap_out {
        Some(p) => p.clone(),
        None if args.flag_out == Path::new("-") => PathBuf::from("swaps.csv"),
        None => args.flag_out.with_file_name("swaps.csv"),
    });
    args.input.check_outputs(&[
        ("--json", args.json.as_deref()),
        ("--flag-out", args.flag.map(|_| args.flag_out.as_path())),
        ("--swap-out", swap_out.as_deref()),
    ])?;
    let (l, reader) = load(&args.input)?;
    let opts = EvalOptions {
        fit: l.fit,
        normaliser: l.normaliser.clone(),
        noise: l.noise.clone(),
        threads: args.input.threads,
    };
    let start = Instant::now();
    // The swap check needs the rows again: with --flag they are read into memory once.
    let (report, swaps) = match (args.flag, &l.symmetry) {
        (Some(_), Some(symmetry)) => {
            let samples = read_samples(reader)?;
            let report = evaluate_samples(&l.model, &l.scheme, &samples, &opts)?;
            let swaps = check_swaps(&l.model, &l.scheme, symmetry, &samples, &opts)?;
            (report, Some(swaps))
        }
        _ => (evaluate(&l.model, &l.scheme, reader, &opts)?, None),
    };
    let wall = start.elapsed().as_secs_f64();
    let flags = args.flag.map(|k| report.flagged(k));
    // Everything is computed before anything is written.
    let json = args
        .json
        .as_ref()
        .map(|_| serde_json::to_string_pretty(&report).map(|s| s + "\n"))
        .transpose()?;
    let summary = describe(&report, wall);
    if stdout_used == 0 {
        crate::ui::write(crate::ui::Stream::Out, format_args!("{summary}"))?;
    } else {
        crate::ui::write(crate::ui::Stream::Err, format_args!("{summary}"))?;
    }
    if let (Some(path), Some(text)) = (&args.json, &json) {
        write_out(path, text)?;
    }
    if let (Some(k), Some(flags)) = (args.flag, &flags) {
        write_out(&args.flag_out, &EvalReport::flags_csv(flags))?;
        errln!(
            "{} annotations above {k} × their landmark's median → {}",
            flags.len(),
            args.flag_out.display()
        )?;
    }
    if let (Some(swaps), Some(path)) = (&swaps, &swap_out) {
        write_out(path, &swaps_csv(swaps))?;
        let named: Vec<String> = swaps
            .iter()
            .map(|s| format!("{} ({})", s.image, s.swap))
            .collect();
        errln!(
            "{} rows far better with a label swap{}{} → {}",
            swaps.len(),
            if named.is_empty() { "" } else { ": " },
            named.join(", "),
            path.display()
        )?;
    }
    let skipped = report.per_row.iter().filter(|r| r.reason.is_some()).count();
    Ok(if skipped == 0 && report.not_evaluated == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

fn describe(r: &EvalReport, wall: f64) -> String {
    let skipped: Vec<&cafm::eval::RowEval> = r
        .per_row
        .iter()
        .filter(|row| row.reason.is_some())
        .collect();
    let mut s = format!(
        "scheme {}, {} rows ({} evaluated), {} fits, λ = {}, errors / {}\n",
        r.scheme, r.rows, r.evaluated_rows, r.method, r.lambda, r.normaliser
    );
    s += &r.table();
    if !skipped.is_empty() || r.not_evaluated > 0 {
        s += &format!(
            "not evaluated: {} rows, {} more landmarks",
            skipped.len(),
            r.not_evaluated
        );
        if let Some(first) = skipped.first() {
            s += &format!(
                " (first: {}: {})",
                first.image,
                first.reason.as_deref().unwrap_or_default()
            );
        }
        s += "\n";
    }
    s += &format!("wall time {wall:.3} s\n");
    s
}

/// Arguments of `calibrate-scheme`.
#[derive(clap::Args)]
#[command(after_help = "\
For each landmark of --scheme, learns the point on the mesh surface (a triangle and barycentric \
weights) that best predicts the annotations of --landmarks when that landmark is left out, \
alternating leave-one-out fits and least-squares moves (one point at a time, the most helpful \
significant move first) until the training error stops falling. \
The output is a scheme file (usable with --scheme) with a `calibration` record: training set, \
size, options, training error before and after. With --folds K it cross-validates instead \
(calibrate on K−1 parts, evaluate the held-out part) and writes nothing unless --json is given.")]
pub struct CalibrateArgs {
    #[command(flatten)]
    input: Input,
    /// Output scheme file (.json).
    #[arg(long, value_name = "FILE.json", required_unless_present = "folds")]
    out: Option<PathBuf>,
    /// Mirror pairs (e.g. the two ears) move as mirror images; midline points stay
    /// symmetric.
    #[arg(long)]
    symmetric: bool,
    /// How far a point may move on the mean shape, in model units [default: 4 vertex
    /// spacings (median edge lengths)].
    #[arg(long, value_name = "D")]
    max_move: Option<f64>,
    /// Estimate each landmark's noise and write it into the scheme (fit weight 1/σ²).
    #[arg(long)]
    noise: bool,
    /// Candidate λ values (comma list), chosen by the training error [default: --lambda].
    #[arg(long, value_name = "L1,L2,…", value_delimiter = ',')]
    lambdas: Vec<f64>,
    /// Most moves, in multiples of the number of landmarks.
    #[arg(long, default_value_t = 10, value_name = "N")]
    max_sweeps: usize,
    /// A point moves only if its training cost falls by more than S × (cost / rows), the
    /// average decrease two free parameters buy on pure noise.
    #[arg(long, default_value_t = cafm::eval::DEFAULT_SIGNIFICANCE, value_name = "S")]
    significance: f64,
    /// Cross-validate over K folds instead of writing a scheme.
    #[arg(long, value_name = "K")]
    folds: Option<usize>,
    /// With --folds: write the cross-validation result as JSON (FILE or `-`).
    #[arg(long, value_name = "FILE|-")]
    json: Option<PathBuf>,
    /// The name of the calibrated scheme [default: the input scheme's].
    #[arg(long, value_name = "NAME")]
    name: Option<String>,
}

/// Runs `calibrate-scheme`.
pub fn run_calibrate(args: CalibrateArgs) -> anyhow::Result<ExitCode> {
    if let Some(out) = &args.out {
        anyhow::ensure!(
            out.extension().is_some_and(|e| e == "json"),
            "--out {} must be a .json file",
            out.display()
        );
    }
    args.input.check_outputs(&[
        ("--out", args.out.as_deref()),
        ("--json", args.json.as_deref()),
    ])?;
    let (l, rows) = load(&args.input)?;
    let samples: Vec<Sample> = read_samples(rows)?;
    let options = CalibrateOptions {
        fit: l.fit,
        normaliser: l.normaliser.clone(),
        symmetric: args.symmetric,
        max_move: args.max_move,
        noise: args.noise,
        lambdas: args.lambdas.clone(),
        max_sweeps: args.max_sweeps,
        significance: args.significance,
        threads: args.input.threads,
    };
    let start = Instant::now();
    if let Some(k) = args.folds {
        let cv = cross_validate(&l.model, &l.scheme, l.noise.as_ref(), &samples, k, &options)?;
        let wall = start.elapsed().as_secs_f64();
        let mut s = format!(
            "{k}-fold cross-validation of calibrate-scheme on {} rows (held-out LOLO error, {})\n{:<16} {:>8} {:>8}\n",
            samples.len(),
            "mean",
            "landmark",
            "before",
            "after"
        );
        for ((name, b), (_, a)) in cv.before.per_landmark.iter().zip(&cv.after.per_landmark) {
            s += &format!("{name:<16} {b:>8.4} {a:>8.4}\n");
        }
        s += &format!(
            "{:<16} {:>8.4} {:>8.4}\nλ per fold: {:?}\nwall time {wall:.2} s\n",
            "overall", cv.before.mean, cv.after.mean, cv.lambdas
        );
        let to_stdout = args.json.as_deref() == Some(Path::new("-"));
        if to_stdout {
            crate::ui::write(crate::ui::Stream::Err, format_args!("{s}"))?;
        } else {
            crate::ui::write(crate::ui::Stream::Out, format_args!("{s}"))?;
        }
        if let Some(path) = &args.json {
            write_out(path, &(serde_json::to_string_pretty(&cv)? + "\n"))?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    let cal = calibrate(&l.model, &l.scheme, l.noise.as_ref(), &samples, &options)?;
    let wall = start.elapsed().as_secs_f64();
    let mut scheme = cal.scheme.clone();
    if let Some(name) = &args.name {
        scheme.name = name.clone();
    }
    // The set's name, not its path: a committed scheme must not carry a local path.
    let training = args.input.landmarks.file_name().map_or_else(
        || args.input.landmarks.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let record = cal.record(&training, &options);
    let text = scheme_json(&scheme, cal.noise.as_ref(), Some(&record));
    let out = args.out.as_ref().context("--out is required")?;
    write_out(out, &text)?;
    outln!(
        "calibrated {} on {} rows: training LOLO {:.4} → {:.4} (λ = {}), {wall:.2} s → {}",
        l.scheme.name,
        cal.rows,
        cal.before.mean,
        cal.after.mean,
        cal.lambda,
        out.display()
    )?;
    outln!(
        "{:<16} {:>8} {:>8} {:>8}",
        "landmark",
        "before",
        "after",
        "moved"
    )?;
    for (((name, b), (_, a)), m) in cal
        .before
        .per_landmark
        .iter()
        .zip(&cal.after.per_landmark)
        .zip(&cal.moved)
    {
        outln!("{name:<16} {b:>8.4} {a:>8.4} {m:>8.4}")?;
    }
    Ok(ExitCode::SUCCESS)
}
