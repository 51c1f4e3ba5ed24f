//! Quick timing of one fit per method (µs per fit, mean iterations) without criterion, and
//! an optional dump of every result to compare two builds for equality up to rounding:
//! `cargo run --release -p cafm-benches --example fit_timing -- [SECONDS] [DUMP.csv]`.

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
use std::time::{Duration, Instant};

use cafm::atomic::AtomicFile;
use cafm::fit::{FitOptions, FitResult, FitWorkspace, Fitter, Method};
use cafm_benches::Setup;

fn main() {
    let mut args = std::env::args().skip(1);
    let secs: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let dump = args.next();
    let setup = Setup::from_env().expect("bench model");
    out!("bench model: {}", setup.describe());
    let fitter = Fitter::new(&setup.model, &setup.scheme, FitOptions::default()).expect("fitter");
    let sets: Vec<_> = setup.sets(256, 1).into_iter().map(|s| s.0).collect();
    let mut ws = FitWorkspace::new();
    let mut out = FitResult::empty();
    let mut file = dump.map(|p| {
        std::io::BufWriter::new(AtomicFile::create(std::path::Path::new(&p)).expect("dump"))
    });
    for method in [Method::Paper, Method::Exact] {
        let o = FitOptions {
            method,
            ..FitOptions::default()
        };
        let mut iters = 0usize;
        for (i, lm) in sets.iter().enumerate() {
            fitter.fit_into(lm, &o, &mut ws, &mut out).expect("fit");
            iters += out.iterations;
            if let Some(f) = file.as_mut() {
                write!(f, "{method:?},{i},{:e}", out.objective).expect("dump");
                for a in &out.alpha {
                    write!(f, ",{a:e}").expect("dump");
                }
                writeln!(f, ",{:e}", out.camera.scale).expect("dump");
            }
        }
        let budget = Duration::from_secs_f64(secs);
        let start = Instant::now();
        let mut n = 0usize;
        while start.elapsed() < budget {
            for lm in &sets {
                fitter.fit_into(lm, &o, &mut ws, &mut out).expect("fit");
            }
            n += sets.len();
        }
        out!(
            "{method:?}: {:.2} µs/fit, {:.2} iterations/fit",
            start.elapsed().as_secs_f64() * 1e6 / n as f64,
            iters as f64 / sets.len() as f64
        );
    }
    if let Some(f) = file {
        f.into_inner()
            .map_err(|e| e.into_error())
            .expect("dump")
            .commit()
            .expect("dump");
    }
}
