//! Writes synthetic landmark rows with known truth, for benchmarks and demos:
//!
//! `cargo run --release -p cafm-dataset --example synthetic_rows -- MODEL ROWS OUT.csv
//! [--format csv|cafm15] [--scheme NAME] [--seed S] [--noise PX] [--missing P]`

use std::path::PathBuf;
use std::process::ExitCode;

use cafm_dataset::{InputFormat, SyntheticSpec, synthetic_rows, write_synthetic};
use cafm_model::{MorphableModel, Spread};

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn real_main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: synthetic_rows MODEL ROWS OUT [--format csv|cafm15] [--scheme NAME] \
                 [--seed S] [--noise PX] [--missing P]";
    let [model, rows, out] = [0, 1, 2].map(|i| args.get(i).cloned());
    let (Some(model), Some(rows), Some(out)) = (model, rows, out) else {
        return Err(usage.into());
    };
    let mut format = InputFormat::Csv;
    let mut scheme = "cafm13".to_string();
    let mut spec = SyntheticSpec {
        rows: rows.parse()?,
        ..SyntheticSpec::default()
    };
    let mut rest = args[3..].iter();
    while let Some(flag) = rest.next() {
        let value = rest.next().ok_or(usage)?;
        match flag.as_str() {
            "--format" => format = value.parse()?,
            "--scheme" => scheme = value.clone(),
            "--seed" => spec.seed = value.parse()?,
            "--noise" => spec.noise_px = value.parse()?,
            "--missing" => spec.missing_probability = value.parse()?,
            _ => return Err(usage.into()),
        }
    }
    let model_path = PathBuf::from(model);
    let model = MorphableModel::load(&model_path)?;
    // A release folder's σ is only the regulariser's scale (see the model README); a project
    // model file's σ is its data spread.
    if model_path.is_dir() {
        spec.spread = Spread::Isotropic(cafm_model::CAFM_PLAUSIBLE_SPREAD);
    } else {
        spec.spread = Spread::Sigma;
    }
    let scheme = model
        .scheme(&scheme)
        .ok_or_else(|| format!("the model has no scheme {scheme}"))?
        .clone();
    let rows = synthetic_rows(&model, &scheme, spec)?;
    let n = write_synthetic(&PathBuf::from(&out), format, &scheme, rows)?;
    eprintln!("wrote {n} rows to {out}");
    Ok(())
}
