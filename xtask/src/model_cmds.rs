//! `build-model`, `model-report`, `export-gltf` and `build-demo`: thin wrappers over
//! cafm-learn (paper §2.1–2.2).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use cafm::learn::{
    self, Alignment, BuildOptions, Components, MeshSet, QualityOptions, build_model, quality_report,
};
use cafm::model::MorphableModel;

/// Arguments of build-model.
#[derive(clap::Args)]
pub struct BuildArgs {
    /// Folder of meshes in dense correspondence (OBJ, PLY, glTF/GLB; read in name order).
    #[arg(long)]
    meshes: PathBuf,
    /// The model file to write.
    #[arg(long)]
    out: PathBuf,
    /// Keep exactly this many principal components.
    #[arg(long, conflicts_with = "variance")]
    components: Option<usize>,
    /// Keep the fewest components explaining this fraction of the variance (default 0.98).
    #[arg(long)]
    variance: Option<f64>,
    /// Alignment before PCA: similarity (normalises size, as the paper), rigid or none.
    #[arg(long, default_value = "similarity")]
    align: String,
}

/// Arguments of model-report.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// The model (project model file or CAFM release folder).
    #[arg(long)]
    model: PathBuf,
    /// Training meshes: enables generalisation and specificity (else only compactness).
    #[arg(long)]
    meshes: Option<PathBuf>,
    /// Alignment for the mesh-based measures (default: the one the model records, else similarity).
    #[arg(long)]
    align: Option<String>,
    /// Random samples per component count for specificity.
    #[arg(long, default_value_t = 200)]
    samples: usize,
    /// Seed of the specificity samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also write the report as JSON to this file (`-` for standard output instead of the table).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Arguments of export-gltf.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The model (project model file or CAFM release folder).
    #[arg(long)]
    model: PathBuf,
    /// The `.glb` file to write.
    #[arg(long)]
    out: PathBuf,
    /// Morph targets for the first K components (default: all).
    #[arg(long)]
    components: Option<usize>,
}

/// Arguments of build-demo.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// Folder to write `model.cafm` and `landmarks.csv` to [default: the repository's fixtures/demo].
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/demo"), hide_default_value = true)]
    out: PathBuf,
}

/// build-model: read, check, align, PCA, write.
pub fn build(args: BuildArgs) -> anyhow::Result<ExitCode> {
    let alignment: Alignment = args.align.parse()?;
    let components = match (args.components, args.variance) {
        (Some(k), _) => Components::Count(k),
        (None, Some(v)) => Components::Variance(v),
        (None, None) => Components::default(),
    };
    let set = MeshSet::read_dir(&args.meshes)?;
    let (model, summary) = build_model(
        &set,
        &BuildOptions {
            alignment,
            components,
        },
    )?;
    model.write_model_file(&args.out)?;
    println!(
        "{}: {} meshes × {} vertices, {} alignment, {} components keeping {:.2} % of the variance",
        args.out.display(),
        summary.meshes,
        summary.vertices,
        summary.alignment,
        summary.components,
        100.0 * summary.variance_kept
    );
    Ok(ExitCode::SUCCESS)
}

/// model-report: compactness, generalisation, specificity as a table (and JSON).
pub fn report(args: ReportArgs) -> anyhow::Result<ExitCode> {
    let model = MorphableModel::load(&args.model)?;
    let set = args.meshes.as_deref().map(MeshSet::read_dir).transpose()?;
    let alignment = args
        .align
        .as_deref()
        .map(str::parse::<Alignment>)
        .transpose()?;
    let options = QualityOptions {
        alignment,
        samples: args.samples,
        seed: args.seed,
    };
    let report = quality_report(&model, set.as_ref(), &options)?;
    let json = serde_json::to_string_pretty(&report)?;
    match args.json.as_deref() {
        Some(p) if p == Path::new("-") => println!("{json}"),
        Some(p) => {
            std::fs::write(p, json + "\n").with_context(|| format!("writing {}", p.display()))?;
            print!("{}", report.table());
        }
        None => print!("{}", report.table()),
    }
    Ok(ExitCode::SUCCESS)
}

/// export-gltf: the mean mesh with one morph target (+1σ) per component.
pub fn export(args: ExportArgs) -> anyhow::Result<ExitCode> {
    let model = MorphableModel::load(&args.model)?;
    let k = learn::export_gltf(&model, &args.out, args.components)?;
    println!(
        "{}: mean mesh with {k} morph targets (PC01 … = +1σ of each component)",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// build-demo: regenerates the demo model and landmark file (`fixtures/demo`).
// Dispatched from main.rs by the coordinator (`build-demo`); until then unused.
pub fn build_demo(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let model = cafm::demo::demo_model()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let model_path = args.out.join("model.cafm");
    model.write_model_file(&model_path)?;
    let csv_path = args.out.join("landmarks.csv");
    cafm::demo::write_demo_landmarks(&model, &csv_path)?;
    println!(
        "{}: {} vertices, {} components; {}: {} rows",
        model_path.display(),
        model.vertex_count(),
        model.component_count(),
        csv_path.display(),
        cafm::demo::DEMO_LANDMARK_ROWS
    );
    Ok(ExitCode::SUCCESS)
}
