//! The Rust side of `Model.fit_batch`'s overhead measurement: the rows of a raw float64
//! file (`ROWS × 13 × 2` pixels, y down, as `benches/python/bench_fit.py`'s `make_sets`
//! writes them with `tofile`) fitted through `Fitter::fit_many_into` on one thread with the
//! options `fit_batch(points, method=METHOD, image_height=500)` uses, nothing else, so that
//! `valgrind --tool=callgrind` on two row counts gives the library's own instructions per
//! row on exactly the inputs of the Python call:
//! `fit_batch_rows FILE ROWS [exact|paper] [REPS] [CHUNK]` (CHUNK: rows per
//! `fit_many_into` call, each into a fresh result vector, default all of them in one).
//! Prints the fastest pass's µs per row and Σ objective (to check against the Python call's).

use cafm::camera::ImageFrame;
use cafm::fit::{BatchWorkspace, FitOptions, Fitter, Landmarks, Method};
use cafm_benches::Setup;

type Error = Box<dyn std::error::Error>;

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: fit_batch_rows FILE ROWS [exact|paper] [REPS] [CHUNK]";
    let (Some(file), Some(rows)) = (args.get(1), args.get(2)) else {
        return Err(usage.into());
    };
    let rows: usize = rows.parse()?;
    let method: Method = args.get(3).map_or("exact", String::as_str).parse()?;
    let reps: usize = args.get(4).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let chunk: usize = args.get(5).map(|s| s.parse()).transpose()?.unwrap_or(rows);
    let setup = Setup::from_env()?;
    if !setup.real {
        return Err("set CAFM_MODEL_DIR: the Python bench fits the released model".into());
    }
    let n = setup.scheme.len();
    let bytes = std::fs::read(file)?;
    let values: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().unwrap_or_default()))
        .collect();
    if values.len() < rows * 2 * n {
        return Err(format!("{file} has fewer than {rows} rows of {n} points").into());
    }
    // As the Python package: the model's options, pixels flipped about H = 500.
    let base = FitOptions::for_model(&setup.model);
    let fitter = Fitter::new(&setup.model, &setup.scheme, base)?;
    let options = FitOptions {
        method,
        lambda: None,
        ..base
    };
    let frame = ImageFrame {
        height: Some(500.0),
    };
    let sets: Vec<Landmarks> = values[..rows * 2 * n]
        .chunks_exact(2 * n)
        .map(|row| {
            Landmarks::new(
                row.chunks_exact(2)
                    .map(|p| Some(frame.from_pixel([p[0], p[1]])))
                    .collect(),
            )
        })
        .collect();
    // Each pass as one `fit_batch` call: a fresh workspace and result vector; the fastest
    // pass is reported (other work on the machine only slows passes down).
    let mut best = f64::INFINITY;
    let mut out = Vec::new();
    for _ in 0..reps.max(1) {
        let start = std::time::Instant::now();
        let mut ws = BatchWorkspace::new();
        out = Vec::with_capacity(rows);
        for c in sets.chunks(chunk.max(1)) {
            let mut part = Vec::with_capacity(c.len());
            fitter.fit_many_into(c, &options, &mut ws, &mut part);
            out.append(&mut part);
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    let per = best * 1e6 / rows.max(1) as f64;
    let objective: f64 = out.iter().flatten().map(|r| r.objective).sum();
    println!(
        "rust {method:?} rows {rows} reps {reps}: {per:.2} us/row, sum objective {objective:.17e}"
    );
    Ok(())
}
