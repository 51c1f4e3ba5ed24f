//! Project commands, run as `cargo xtask COMMAND` (an alias that builds optimised).

use std::io::Write as _;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod arg;
mod evaluate;
mod fit_dataset;
mod flags;
mod guard;
mod model_cmds;
mod render;
mod shape;
mod ui;
mod view;
mod write;

/// CAFM project commands.
#[derive(Parser)]
#[command(
    name = "cargo xtask",
    bin_name = "cargo xtask",
    version,
    about,
    after_help = "Exit status: 0 on success; 1 on an error (bad option, unreadable input, an \
output that would replace an input, a full disk); fit-dataset: 2 if some rows failed. When \
a pipe's reader closes early (`| head`), a command stops quietly: status 0 if its work was \
done, else 141."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write one shape S(α) of a model as OBJ, PLY or GLB.
    Shape(shape::Args),
    /// Fit every row of a landmark dataset: meshes and camera parameters out (paper §3.2).
    FitDataset(fit_dataset::Args),
    /// Build a morphable model from meshes in dense correspondence (paper §2.1–2.2).
    BuildModel(model_cmds::BuildArgs),
    /// Compactness, generalisation and specificity of a model.
    ModelReport(model_cmds::ReportArgs),
    /// The mean mesh with one glTF morph target per component.
    ExportGltf(model_cmds::ExportArgs),
    /// Regenerate the demo model and landmarks (fixtures/demo) from the procedural generator.
    BuildDemo(model_cmds::DemoArgs),
    /// Leave-one-landmark-out error of fits on a landmark dataset, and annotation QC.
    Evaluate(evaluate::EvaluateArgs),
    /// Learn where a dataset's annotations sit on the mesh surface: a calibrated scheme.
    CalibrateScheme(evaluate::CalibrateArgs),
    /// The mean shape and ±kσ of the first components, front and side (paper Fig. 7), as PNG.
    RenderModel(render::ModelArgs),
    /// One picture of a mesh (OBJ, PLY, glTF/GLB) as PNG.
    RenderMesh(render::MeshArgs),
    /// Regenerate (or --check) the README's pictures in docs/ from the demo model.
    RenderDocs(render::DocsArgs),
    /// Browse a fitted run in the browser: every row, sortable, each fit in 3D.
    View(view::Args),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => return usage(&err),
    };
    let result = match cli.command {
        Command::Shape(args) => shape::run(args),
        Command::FitDataset(args) => fit_dataset::run(args),
        Command::BuildModel(args) => model_cmds::build(args),
        Command::ModelReport(args) => model_cmds::report(args),
        Command::ExportGltf(args) => model_cmds::export(args),
        Command::BuildDemo(args) => model_cmds::build_demo(args),
        Command::Evaluate(args) => evaluate::run_evaluate(args),
        Command::CalibrateScheme(args) => evaluate::run_calibrate(args),
        Command::RenderModel(args) => render::model(args),
        Command::RenderMesh(args) => render::mesh(args),
        Command::RenderDocs(args) => render::docs(args),
        Command::View(args) => view::run(args),
    };
    result.unwrap_or_else(|err| ui::fail(&err))
}

/// `--help` and `--version` (exit 0) or a command-line error (exit 1: clap's own 2 is
/// fit-dataset's "some rows failed").
fn usage(err: &clap::Error) -> ExitCode {
    let code = if err.use_stderr() { 1 } else { 0 };
    // clap does not flush; a help text lost to a full disk must be seen here.
    match err.print().and_then(|()| std::io::stdout().flush()) {
        Ok(()) => ExitCode::from(code),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::from(code),
        Err(source) => {
            let stream = if err.use_stderr() {
                ui::Stream::Err
            } else {
                ui::Stream::Out
            };
            ui::fail(&ui::OutputError { stream, source }.into())
        }
    }
}
