//! `cargo xtask fit-dataset`: thin CLI glue over `cafm::dataset` (which documents the formats).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use cafm::dataset::{
    InputFormat, Job, Outputs, OverlayFormat, Progress, RunOptions, SchemeChoice, Summary,
};
use cafm::fit::{FitOptions, LossKind, Method};
use cafm::model::{MorphableModel, SigmaMeaning};

use crate::arg::{self, LossScale};
use crate::flags::dataset_error;
use crate::ui::{self, errln};

/// The demo model and landmarks that `cafm-demo` ships.
const DEMO_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/demo");

/// Arguments of `fit-dataset`.
#[derive(clap::Args)]
#[command(after_help = "\
Without --model and --landmarks it fits the demo landmarks (fixtures/demo/landmarks.csv) with the \
demo model (fixtures/demo/model.cafm).

Outputs (in --out): params.csv and summary.json always; projected.npy, fitted_landmarks.csv, the \
reference's Scaler/Rotation/Angles/Translation/generated_Shape/transformed_Shape.npy (cafm), and \
meshes/NAME.obj|ply|glb as chosen. Files are written under temporary names and renamed at the end.

Exit status: 0 if every row was fitted, 2 if some rows failed (see summary.json), 1 on a fatal \
error (unreadable model or landmark file, bad header, bad option, no rows, an output that \
would replace an input); nothing is written then. If the reader of a pipe on stderr goes away \
(`2>&1 | head`), the run stops quietly: 141 with nothing written if the outputs were not yet \
complete, else the run's status.")]
pub struct Args {
    /// Model: a released CAFM folder or a project model file [default: the demo model].
    #[arg(long, value_name = "DIR|FILE")]
    model: Option<PathBuf>,
    /// Landmark input: a CSV file or a folder of .jpg.cat files [default: the demo landmarks].
    #[arg(long, value_name = "PATH")]
    landmarks: Option<PathBuf>,
    /// Input format [default: detected: folder → cat9, CSV with image and *_x columns → csv,
    /// else cafm15].
    #[arg(long, value_parser = arg::named::<InputFormat>(&InputFormat::NAMES))]
    format: Option<InputFormat>,
    /// Landmark scheme: a scheme of the model by name, or a scheme file (.json/.toml)
    /// [default: cafm13 for cafm15, cat9 for cat9, the header's for csv].
    #[arg(long, value_name = "cafm13|cat9|FILE")]
    scheme: Option<String>,
    /// Output folder [default: out].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Minimiser of eq. 8: exact (a stationary point) or paper (Algorithm 1 as published).
    #[arg(long, default_value = "exact", value_parser = arg::named::<Method>(&Method::NAMES))]
    method: Method,
    /// Regularisation weight λ of eq. 8 [default: the paper's 3000 for the CAFM release,
    /// whose σ only scales the regulariser; 1 (= σ_noise² for 1 px noise) for models built
    /// by cafm, whose σ is the data's spread]. Accepted range: 1e-12 to 1e9.
    #[arg(long, value_name = "L", value_parser = arg::lambda, allow_hyphen_values = true)]
    lambda: Option<f64>,
    /// Algorithm 1 iterations of `--method paper` (at least 1; exact starts from one).
    #[arg(long, default_value_t = 10, value_name = "N", value_parser = arg::at_least_one)]
    iterations: usize,
    /// Worker threads (at least 1; at most one per row and 4 per core) [default: all
    /// cores].
    #[arg(long, value_name = "N", value_parser = arg::at_least_one)]
    threads: Option<usize>,
    /// Comma list of params, projected, landmarks, cafm, uncertainty (vertex_sigma.npy and
    /// sd columns in params.csv; PLY/GLB meshes coloured white to red by the posterior
    /// sd), meshes-obj|meshes-ply|meshes-glb, overlays
    /// (overlays/NAME.png per fitted row and overlays/contact_sheet.png), texture
    /// (textures/NAME.png from each photo, RGBA in the model's UV atlas; GLB and OBJ meshes
    /// then carry it; one texture per group with --group-by).
    #[arg(long, default_value = "params,cafm", value_name = "LIST")]
    outputs: String,
    /// Loss on each landmark's residual: squared (eq. 8), or robust huber|cauchy|geman-mcclure
    /// (IRLS; needs --method exact); the final weights go to fitted_landmarks.csv.
    #[arg(long, default_value = "squared", value_parser = arg::named::<LossKind>(&LossKind::NAMES))]
    loss: LossKind,
    /// Scale of the robust loss in pixels, or auto: a first pass fits every row with the
    /// squared loss, the landmark noise σ̂ is estimated from their residuals (MAD of the
    /// studentised residuals) and the scale is 3σ̂ (5σ̂ for geman-mcclure; recorded in
    /// summary.json; the input is read twice, so not a pipe; a dataset too small to
    /// estimate from is an error) [default: 3, 5 for geman-mcclure].
    #[arg(long, value_name = "PX|auto", value_parser = arg::loss_scale)]
    loss_scale: Option<LossScale>,
    /// Check every fitted row for swapped labels: refit it with each mirror pair of the
    /// scheme exchanged (eyes, ears, the whole face); rows whose swapped fit has an
    /// objective below half their own are listed in swaps.csv (image,line,swap,objective,
    /// swapped_objective,rmse,swapped_rmse) and counted in summary.json's swap_flags. No
    /// row's fit is replaced. Needs a scheme with pairs (cafm13, cat9, or a file's `pairs`).
    #[arg(long)]
    check_swaps: bool,
    /// Picture format of the overlays drawn on photos: png, or jpeg (overlays/NAME.jpg,
    /// quality 85, several times smaller). Rows drawn on a blank canvas (no photo) and the
    /// contact sheet are always PNG.
    #[arg(long, default_value = "png", value_parser = arg::named::<OverlayFormat>(&OverlayFormat::NAMES))]
    overlay_format: OverlayFormat,
    /// Image height H in pixels for the flip y ↦ H − y when the input gives none
    /// [default: flip about 0].
    #[arg(long, value_name = "H", value_parser = arg::positive, allow_hyphen_values = true)]
    image_height: Option<f64>,
    /// Photos for `overlays` and `texture` of csv/cafm15 input: this folder joined with the image column
    /// (cat9 photos are found beside their .jpg.cat files).
    #[arg(long, value_name = "DIR")]
    images: Option<PathBuf>,
    /// csv input: rows sharing this column's value are one face in several photos, fitted
    /// with one shape and a camera each (params.csv gains a `group` column; needs --method
    /// exact and --loss squared; the input is read whole, at most 200,000 rows).
    #[arg(long, value_name = "COLUMN")]
    group_by: Option<String>,
    /// Side of each texture of the `texture` output, in texels (512 to 8192).
    #[arg(long, default_value_t = 1024, value_name = "TEXELS")]
    texture_size: u32,
}

fn demo(file: &str, what: &str, flag: &str) -> anyhow::Result<PathBuf> {
    let path = Path::new(DEMO_DIR).join(file);
    // Print `…/fixtures/demo/…` rather than `…/xtask/../fixtures/…`.
    let path = path.canonicalize().unwrap_or(path);
    anyhow::ensure!(
        path.exists(),
        "no {flag} given and the demo {what} {} does not exist; pass {flag}",
        path.display()
    );
    Ok(path)
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Option values first: a typo is reported before anything is read.
    let format = args.format;
    let outputs = args.outputs.parse::<Outputs>().map_err(dataset_error)?;
    let (model_path, landmarks) = match (args.model, args.landmarks) {
        (Some(m), Some(l)) => (m, l),
        (Some(m), None) => (m, demo("landmarks.csv", "landmarks", "--landmarks")?),
        (None, l) => {
            let m = demo("model.cafm", "model", "--model")?;
            let l = match l {
                Some(l) => l,
                None => demo("landmarks.csv", "landmarks", "--landmarks")?,
            };
            errln!("using the demo model {}", m.display())?;
            (m, l)
        }
    };
    let scheme = args
        .scheme
        .as_deref()
        .map_or(SchemeChoice::Default, SchemeChoice::parse);
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out"));
    let model = MorphableModel::load(&model_path).context("loading the model")?;
    errln!(
        "model: {} ({} vertices, {} components)",
        model_path.display(),
        model.vertex_count(),
        model.component_count()
    )?;
    let lambda_default = FitOptions::model_lambda(&model);
    if args.lambda.is_none() {
        errln!(
            "λ = {lambda_default} ({})",
            match model.sigma_meaning() {
                SigmaMeaning::RegulariserScale =>
                    "the paper's, for a model whose σ only scales the regulariser",
                _ => "σ is the data's spread: λ = σ_noise² for 1 px landmark noise",
            }
        )?;
    }
    let out_given = args.out.is_some();
    let auto_scale = args.loss_scale == Some(LossScale::Auto);
    if auto_scale && args.loss == LossKind::Squared {
        errln!(
            "--loss-scale auto: the squared loss has no scale; pass --loss huber, cauchy or geman-mcclure"
        )?;
    } else if auto_scale {
        errln!("loss scale auto: a first pass of plain fits over every row…")?;
    }
    let options = RunOptions {
        landmarks,
        format,
        scheme,
        out,
        fit: FitOptions {
            method: args.method,
            lambda: args.lambda,
            iterations: args.iterations,
            loss: args.loss.with_scale(match args.loss_scale {
                Some(LossScale::Fixed(px)) => px,
                _ => args.loss.default_scale(),
            }),
            ..FitOptions::for_model(&model)
        },
        threads: args.threads,
        outputs,
        image_height: args.image_height,
        images: args.images,
        group_by: args.group_by,
        texture_size: args.texture_size,
        auto_loss_scale: auto_scale,
        check_swaps: args.check_swaps,
        overlay_format: args.overlay_format,
    };
    // The library refuses an output folder over one of the run's inputs, naming both.
    let job = Job::prepare(&model, options).map_err(dataset_error)?;
    if job.total_rows() == Some(0) {
        anyhow::bail!("{}: no landmark rows to fit", job.landmarks().display());
    }
    for line in job.describe() {
        errln!("{line}")?;
    }
    errln!("{}", job.expected_output().describe())?;
    if !out_given {
        errln!("(no --out given: writing to out/)")?;
    }

    // indicatif ignores failed draws in the calls made here (set_position, set_message,
    // finish_and_clear); `suspend` and `set_tab_width` would panic on them and are not used.
    let bar = std::io::stderr().is_terminal().then(|| progress_bar(&job));
    let mut on_progress = |p: &Progress| {
        if let Some(bar) = &bar {
            match (p.total_rows, p.bytes) {
                (Some(_), _) => bar.set_position(p.rows),
                (None, Some(b)) => bar.set_position(b),
                _ => {}
            }
            bar.set_message(format!("{} rows", p.rows));
        }
    };
    let job_landmarks = job.landmarks().to_owned();
    let summary = job.run(&mut on_progress);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let summary = summary.map_err(dataset_error)?;
    let landmarks = job_landmarks;
    if summary.rows == 0 {
        anyhow::bail!("{}: no landmark rows to fit", landmarks.display());
    }
    // The outputs are committed: from here a closed pipe loses only these lines.
    ui::after_work(ExitCode::from(summary.exit_code()), || {
        errln!("{}", closing_line(&summary))?;
        if let Some(line) = scale_line(&summary) {
            errln!("{line}")?;
        }
        if let Some(n) = summary.swap_flags {
            errln!(
                "label-swap check: {n} row(s) fit far better with a mirror pair swapped (swaps.csv)"
            )?;
            for f in summary.swaps.iter().take(10) {
                errln!(
                    "  row {} ({}): {} swapped, objective {:.1} → {:.1}, RMSE {:.2} → {:.2} px",
                    f.row,
                    f.image,
                    f.swap,
                    f.objective,
                    f.swapped_objective,
                    f.rmse,
                    f.swapped_rmse
                )?;
            }
            if summary.swaps.len() > 10 {
                errln!("  … {} more in swaps.csv", summary.swaps.len() - 10)?;
            }
        }
        for f in summary.failures.iter().take(10) {
            errln!("  failed row {} ({}): {}", f.row, f.image, f.reason)?;
        }
        if summary.failures.len() > 10 {
            errln!("  … {} more in summary.json", summary.failures.len() - 10)?;
        }
        Ok(())
    })
}

/// The line that ends a run: rows, how many were fitted and how (`Exact` rows whose
/// convergence test did not pass, `Paper` rows that ran a fixed number of iterations), how
/// many failed, the landmark error and the speed.
fn closing_line(s: &Summary) -> String {
    let mut how = Vec::new();
    if s.not_converged > 0 || s.fixed_iterations == 0 {
        how.push(format!("{} did not converge", s.not_converged));
    }
    if s.fixed_iterations > 0 {
        how.push(format!(
            "{} by Algorithm 1's fixed {} iterations, no convergence test",
            s.fixed_iterations, s.options.iterations
        ));
    }
    let groups = s
        .groups
        .map_or_else(String::new, |g| format!(" in {g} groups"));
    format!(
        "{} rows{groups}: {} fitted ({}), {} failed; RMSE mean {} px, p95 {} px; {:.3} s, {:.0} fits/s",
        s.rows,
        s.fitted,
        how.join("; "),
        s.failed,
        fmt_opt(s.rmse_px.mean),
        fmt_opt(s.rmse_px.p95),
        s.timing.wall_seconds,
        s.timing.fits_per_second
    )
}

/// A robust run's line on its scale: chosen (`auto`) with the estimate behind it, or given,
/// and the share of points the fit let go.
fn scale_line(s: &Summary) -> Option<String> {
    let scale = s.options.loss_scale?;
    let share = s.robust_weights.map_or(0.0, |w| 100.0 * w.share_below());
    let low = cafm::dataset::LOW_WEIGHT;
    Some(match &s.noise_estimate {
        Some(n) => format!(
            "loss scale auto: {:.0} × σ̂ = {scale:.3} px (σ̂ = {:.3} px from {} residuals, {:.0} dof); \
             {share:.1} % of points weighted below {low}",
            scale / n.sigma,
            n.sigma,
            n.residuals,
            n.dof
        ),
        None => format!("loss scale {scale} px; {share:.1} % of points weighted below {low}"),
    })
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.3}"))
}

fn progress_bar(job: &Job<'_>) -> indicatif::ProgressBar {
    let (len, template) = match job.total_rows() {
        Some(rows) => (
            rows,
            "{bar:40} {pos}/{len} rows {elapsed_precise} eta {eta}",
        ),
        None => (
            std::fs::metadata(job.landmarks()).map_or(0, |m| m.len()),
            "{bar:40} {bytes}/{total_bytes} {msg} {elapsed_precise} eta {eta}",
        ),
    };
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(template) {
        bar.set_style(style);
    }
    bar
}
