//! `build-model`, `model-report`, `export-gltf` and `build-demo`: thin wrappers over
//! cafm-learn (paper §2.1–2.2).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use cafm::learn::{
    self, Alignment, BuildOptions, Components, MeshSet, QualityOptions, build_model, quality_report,
};
use cafm::model::MorphableModel;

use crate::flags;
use crate::guard::{add_model, check_extension, check_output, with_model};
use crate::ui::{self, outln};

/// What `MeshSet::read_dir` reads: OBJ, PLY, glTF and GLB files directly in the folder.
fn is_mesh_file(p: &Path) -> bool {
    p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        ["obj", "ply", "gltf", "glb"]
            .iter()
            .any(|m| e.eq_ignore_ascii_case(m))
    })
}

/// Arguments of build-model.
#[derive(clap::Args)]
pub struct BuildArgs {
    /// Folder of meshes in dense correspondence (OBJ, PLY, glTF/GLB; read in name order).
    #[arg(long)]
    meshes: PathBuf,
    /// The model file to write (`.cafm`).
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
    /// Also write the report as JSON to this `.json` file (`-` for standard output instead of
    /// the table).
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
    let alignment: Alignment = args.align.parse().map_err(flags::learn_error)?;
    let components = match (args.components, args.variance) {
        (Some(k), _) => Components::Count(k),
        (None, Some(v)) => Components::Variance(v),
        (None, None) => Components::default(),
    };
    check_extension("--out", &args.out, &["cafm"])?;
    let mut inputs = cafm::atomic::Inputs::new();
    inputs.dir("training mesh", &args.meshes, false, &is_mesh_file);
    check_output(&inputs, "--out", &args.out)?;
    let set = MeshSet::read_dir(&args.meshes)?;
    let (model, summary) = build_model(
        &set,
        &BuildOptions {
            alignment,
            components,
        },
    )
    .map_err(flags::learn_error)?;
    model.write_model_file(&args.out)?;
    ui::after_work(ExitCode::SUCCESS, || {
        outln!(
            "{}: {} meshes × {} vertices, {} alignment, {} components keeping {:.2} % of the variance",
            args.out.display(),
            summary.meshes,
            summary.vertices,
            summary.alignment,
            summary.components,
            100.0 * summary.variance_kept
        )
    })
}

/// model-report: compactness, generalisation, specificity as a table (and JSON).
pub fn report(args: ReportArgs) -> anyhow::Result<ExitCode> {
    let json_file = args.json.as_deref().filter(|p| *p != Path::new("-"));
    if let Some(p) = json_file {
        check_extension("--json", p, &["json"])?;
        let mut inputs = cafm::atomic::Inputs::new();
        add_model(&mut inputs, &args.model);
        if let Some(meshes) = &args.meshes {
            inputs.dir("training mesh", meshes, false, &is_mesh_file);
        }
        check_output(&inputs, "--json", p)?;
    }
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
    let report = quality_report(&model, set.as_ref(), &options).map_err(flags::learn_error)?;
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(p) = json_file {
        crate::write::file(p, (json.clone() + "\n").as_bytes())?;
    }
    // The report is computed: a reader that stops reading it early ends the command quietly.
    ui::after_work(ExitCode::SUCCESS, || {
        if args.json.is_some() && json_file.is_none() {
            outln!("{json}")
        } else {
            ui::write(ui::Stream::Out, format_args!("{}", report.table()))
        }
    })
}

/// export-gltf: the mean mesh with one morph target per component (one plausible sd).
pub fn export(args: ExportArgs) -> anyhow::Result<ExitCode> {
    check_extension("--out", &args.out, &["glb"])?;
    check_output(&with_model(&args.model), "--out", &args.out)?;
    let model = MorphableModel::load(&args.model)?;
    if let Some(k) = args.components {
        let available = model.component_count();
        anyhow::ensure!(
            (1..=available).contains(&k),
            "--components {k}: {} has {available} components; choose 1 to {available}",
            args.model.display()
        );
    }
    let k = learn::export_gltf(&model, &args.out, args.components)?;
    ui::after_work(ExitCode::SUCCESS, || {
        outln!(
            "{}: mean mesh with {k} morph targets (PC01 … = one plausible sd of each component, the scale in each name)",
            args.out.display()
        )
    })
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
    ui::after_work(ExitCode::SUCCESS, || {
        outln!(
            "{}: {} vertices, {} components; {}: {} rows",
            model_path.display(),
            model.vertex_count(),
            model.component_count(),
            csv_path.display(),
            cafm::demo::DEMO_LANDMARK_ROWS
        )
    })
}
