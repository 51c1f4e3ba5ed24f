//! Project commands, run as `cargo xtask COMMAND` (an alias that builds optimised).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod evaluate;
mod fit_dataset;
mod model_cmds;
mod shape;

/// CAFM project commands.
#[derive(Parser)]
#[command(name = "cargo xtask", version, about)]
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Shape(args) => shape::run(args),
        Command::FitDataset(args) => fit_dataset::run(args),
        Command::BuildModel(args) => model_cmds::build(args),
        Command::ModelReport(args) => model_cmds::report(args),
        Command::ExportGltf(args) => model_cmds::export(args),
        Command::BuildDemo(args) => model_cmds::build_demo(args),
        Command::Evaluate(args) => evaluate::run_evaluate(args),
        Command::CalibrateScheme(args) => evaluate::run_calibrate(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(1)
        }
    }
}
