//! `cargo xtask shape`: write one shape S(α) (eq. 2) of a model as OBJ, PLY or GLB.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use cafm::mesh::{self, MeshFormat};
use cafm::model::{MorphableModel, Spread};

use crate::guard::{check_extension, check_output, with_model};
use crate::ui::{self, errln};

/// Arguments of `shape`.
#[derive(clap::Args)]
pub struct Args {
    /// A CAFM release folder or a cafm model file.
    #[arg(long)]
    model: PathBuf,
    /// Coefficients α, comma-separated (missing trailing ones are 0).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "sample"
    )]
    alpha: Option<Vec<f64>>,
    /// Draw α from this seed instead (see --spread).
    #[arg(long)]
    sample: Option<u64>,
    /// Spread of --sample: `sigma` (αᵢ ~ N(0, σᵢ²)) or a number s (αᵢ ~ N(0, s²)).
    /// Default: the model's plausible spread: `sigma` for models built by cafm, 1/√50 for
    /// the CAFM release, whose σ only scales the regulariser of eq. 8.
    #[arg(long, allow_hyphen_values = true)]
    spread: Option<String>,
    /// Output file: .obj, .ply (binary; .ascii.ply for ASCII) or .glb.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `shape`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // The format (so the extension) is checked before anything is read or written.
    check_extension("--out", &args.out, &["obj", "ply", "glb"])?;
    let format = if args.out.to_string_lossy().ends_with(".ascii.ply") {
        MeshFormat::PlyAscii
    } else {
        MeshFormat::from_path(&args.out)?
    };
    check_output(&with_model(&args.model), "--out", &args.out)?;
    let model = MorphableModel::load(&args.model).context("loading the model")?;
    let alpha = match (&args.alpha, args.sample) {
        (Some(alpha), _) => alpha.clone(),
        (None, Some(seed)) => model.sample(seed, spread_for(&model, args.spread.as_deref())?),
        (None, None) => Vec::new(),
    };
    let mesh = model.mesh(&alpha)?;
    mesh::write(&args.out, &mesh, format)?;
    ui::after_work(ExitCode::SUCCESS, || {
        errln!(
            "wrote {} ({} vertices, {} triangles, {} non-zero coefficients)",
            args.out.display(),
            mesh.positions.len(),
            mesh.triangles.len(),
            alpha.iter().filter(|a| **a != 0.0).count()
        )
    })
}

fn spread_for(model: &MorphableModel, spread: Option<&str>) -> anyhow::Result<Spread> {
    Ok(match spread {
        Some("sigma") => Spread::Sigma,
        Some(s) => match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Spread::Isotropic(v),
            _ => bail!(
                "--spread must be `sigma` or a non-negative number, got {}",
                cafm::dataset::quoted(s)
            ),
        },
        None => model.plausible_spread(),
    })
}
