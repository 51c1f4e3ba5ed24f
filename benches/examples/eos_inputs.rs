//! Inputs and Rust timings for `benches/eos/compare.py`.
//!
//! `eos_inputs export DIR [COUNT]` writes the landmark basis of the bench model
//! (`model.txt`: `N K`, then N mean rows, 3N basis rows of K values, one row of K σ) and
//! COUNT seeded landmark sets (`sets.txt`, one row of 2N values each), and the same sets
//! as a `fit-dataset` input (`landmarks.csv`, format csv: `image,<name>_x,<name>_y,…` in
//! pixels with y down, y_pixel = −y so that the default flip about 0 gives back y bit for
//! bit), for `benches/eos/job.py`.
//! `eos_inputs fit DIR [REPS]` fits those sets with both methods (REPS passes, one
//! workspace), prints `rust_us_per_fit METHOD µs` lines and writes `rust_objectives.txt`
//! (`L_paper L_exact` per set).

/// `println!` that ends quietly on a closed stdout (`… | head -1`) instead of panicking.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

use std::io::Write;
use std::path::{Path, PathBuf};

use cafm::atomic::AtomicFile;
use cafm::fit::{FitOptions, FitResult, FitWorkspace, Fitter, Landmarks, Method};
use cafm_benches::Setup;

type Error = Box<dyn std::error::Error>;

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: eos_inputs export DIR [COUNT] | eos_inputs fit DIR [REPS]";
    let (cmd, dir) = match (args.get(1), args.get(2)) {
        (Some(c), Some(d)) => (c.as_str(), PathBuf::from(d)),
        _ => return Err(usage.into()),
    };
    let num = |default: usize| -> Result<usize, Error> {
        Ok(args
            .get(3)
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(default))
    };
    let setup = Setup::from_env()?;
    eprintln!("model: {}", setup.describe());
    match cmd {
        "export" => export(&setup, &dir, num(1000)?),
        "fit" => fit(&setup, &dir, num(5)?),
        _ => Err(usage.into()),
    }
}

fn export(setup: &Setup, dir: &Path, count: usize) -> Result<(), Error> {
    std::fs::create_dir_all(dir)?;
    let lb = setup.model.landmark_basis(&setup.scheme)?;
    let (n, k) = (lb.mean.len(), lb.components);
    let mut m = std::io::BufWriter::new(AtomicFile::create(&dir.join("model.txt"))?);
    writeln!(m, "{n} {k}")?;
    for x in &lb.mean {
        writeln!(m, "{:e} {:e} {:e}", x[0], x[1], x[2])?;
    }
    for row in lb.basis.chunks_exact(k) {
        writeln!(m, "{}", join(row))?;
    }
    writeln!(m, "{}", join(&lb.sigma))?;
    let mut s = std::io::BufWriter::new(AtomicFile::create(&dir.join("sets.txt"))?);
    let mut csv = std::io::BufWriter::new(AtomicFile::create(&dir.join("landmarks.csv"))?);
    write!(csv, "image")?;
    for l in &setup.scheme.landmarks {
        let name = l.name.to_lowercase();
        write!(csv, ",{name}_x,{name}_y")?;
    }
    writeln!(csv)?;
    for (i, (lm, _, _)) in setup.sets(count, 1).into_iter().enumerate() {
        let flat: Vec<f64> = lm
            .points
            .iter()
            .flat_map(|p| p.unwrap_or([f64::NAN; 2]))
            .collect();
        writeln!(s, "{}", join(&flat))?;
        write!(csv, "set_{i:06}")?;
        for p in &lm.points {
            let p = p.unwrap_or([f64::NAN; 2]);
            // `{}` of an f64 is its shortest round-trip form.
            write!(csv, ",{},{}", p[0], -p[1])?;
        }
        writeln!(csv)?;
    }
    for w in [m, s, csv] {
        w.into_inner().map_err(|e| e.into_error())?.commit()?;
    }
    eprintln!(
        "wrote {} landmark sets of {n} landmarks to {}",
        count,
        dir.display()
    );
    Ok(())
}

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn fit(setup: &Setup, dir: &Path, reps: usize) -> Result<(), Error> {
    let text = std::fs::read_to_string(dir.join("sets.txt"))?;
    let mut sets = Vec::new();
    for line in text.lines() {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()?;
        sets.push(Landmarks::new(
            v.chunks_exact(2).map(|p| Some([p[0], p[1]])).collect(),
        ));
    }
    let fitter = Fitter::new(&setup.model, &setup.scheme, FitOptions::default())?;
    let mut ws = FitWorkspace::new();
    let mut out = FitResult::empty();
    let mut objectives = vec![[0.0; 2]; sets.len()];
    for (col, method) in [Method::Paper, Method::Exact].into_iter().enumerate() {
        let opts = FitOptions {
            method,
            ..FitOptions::default()
        };
        let mut iterations = 0;
        let t = std::time::Instant::now();
        for _ in 0..reps.max(1) {
            for (lm, o) in sets.iter().zip(&mut objectives) {
                fitter.fit_into(lm, &opts, &mut ws, &mut out)?;
                o[col] = out.objective;
                iterations += out.iterations;
            }
        }
        let fits = (reps.max(1) * sets.len()) as f64;
        let us = t.elapsed().as_secs_f64() * 1e6 / fits;
        out!("rust_us_per_fit {method:?} {us:.3}");
        out!(
            "rust_mean_iterations {method:?} {:.2}",
            iterations as f64 / fits
        );
    }
    let mut f = std::io::BufWriter::new(AtomicFile::create(&dir.join("rust_objectives.txt"))?);
    for o in &objectives {
        writeln!(f, "{:e} {:e}", o[0], o[1])?;
    }
    f.into_inner().map_err(|e| e.into_error())?.commit()?;
    Ok(())
}
