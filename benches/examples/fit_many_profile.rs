//! A profiling target for the lane-batched fits: `fit_many` on COUNT seeded rows of the
//! bench model with one method and instruction set, nothing else (so that `valgrind
//! --tool=callgrind` or `perf record` see only the batch):
//! `cargo run --release -p cafm-benches --example fit_many_profile -- [paper|exact] [COUNT] [ISA] [REPS]`
//! (ISA: `baseline`, `avx2`, default the dispatcher's choice; `single` fits the same rows
//! one by one with `Fitter::fit_into`, the same-run reference).

/// `println!` that ends quietly on a closed stdout (`… | head -1`) instead of panicking.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

use cafm::fit::{
    BatchWorkspace, FitOptions, FitResult, FitWorkspace, Fitter, InstructionSet, Landmarks, Method,
};
use cafm_benches::Setup;

fn main() {
    let mut args = std::env::args().skip(1);
    let method: Method = match args.next().as_deref().unwrap_or("paper").parse() {
        Ok(m) => m,
        Err(e) => {
            eprintln!("fit_many_profile: {e}");
            std::process::exit(2);
        }
    };
    let count: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let isa_name = args.next();
    let single = isa_name.as_deref() == Some("single");
    let isa = isa_name.and_then(|name| {
        InstructionSet::available()
            .into_iter()
            .find(|i| i.name() == name)
    });
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let setup = Setup::from_env().expect("bench model");
    let fitter = Fitter::new(&setup.model, &setup.scheme, FitOptions::default()).expect("fitter");
    let rows: Vec<Landmarks> = setup.sets(count, 2).into_iter().map(|s| s.0).collect();
    let options = FitOptions {
        method,
        ..FitOptions::default()
    };
    let mut ws = match isa {
        Some(isa) => BatchWorkspace::with_instruction_set(isa).expect("available"),
        None => BatchWorkspace::new(),
    };
    let mut out = Vec::new();
    let start = std::time::Instant::now();
    if single {
        single_rows(&fitter, &rows, &options, reps, &mut out);
    } else {
        for _ in 0..reps {
            fitter.fit_many_into(&rows, &options, &mut ws, &mut out);
        }
    }
    let per = start.elapsed().as_secs_f64() * 1e6 / (reps * count) as f64;
    let ok = out.iter().filter(|r| r.is_ok()).count();
    let objective: f64 = out.iter().flatten().map(|r| r.objective).sum();
    let path = if single {
        "single".to_string()
    } else {
        ws.instruction_set().to_string()
    };
    out!(
        "{method:?}/{path}: {count} rows × {reps}, {ok} ok, Σ objective {objective:e}, {per:.2} µs/fit"
    );
    // Lane use of fixed chunks of eight rows (Paper's batches, which all run the same
    // count): a chunk lasts as long as its slowest row. `Exact`'s Newton stream refills a
    // lane as soon as its row ends, so only the tail of a mask group idles there; the
    // figure says what the refill saves.
    let iters: Vec<usize> = out.iter().flatten().map(|r| r.iterations).collect();
    let (mut used, mut paid) = (0, 0);
    for c in iters.chunks(8) {
        used += c.iter().sum::<usize>();
        paid += 8 * c.iter().max().copied().unwrap_or(0);
    }
    out!(
        "iterations per row {:.2}; fixed chunks of 8 would keep the lanes busy {:.1} % \
         (Exact refills them instead)",
        used as f64 / iters.len().max(1) as f64,
        100.0 * used as f64 / paid.max(1) as f64
    );
    let mut hist = std::collections::BTreeMap::new();
    for &i in &iters {
        *hist.entry(i).or_insert(0usize) += 1;
    }
    let hist: Vec<String> = hist.iter().map(|(i, c)| format!("{i}: {c}")).collect();
    out!("rows per iteration count: {}", hist.join(", "));
}

/// The rows one by one through `fit_into` (a name callgrind's `--toggle-collect` can find).
#[inline(never)]
fn single_rows(
    fitter: &Fitter,
    rows: &[Landmarks],
    options: &FitOptions,
    reps: usize,
    out: &mut Vec<Result<FitResult, cafm::fit::FitError>>,
) {
    let mut ws = FitWorkspace::new();
    for _ in 0..reps {
        out.clear();
        for lm in rows {
            let mut res = FitResult::empty();
            let r = fitter
                .fit_into(lm, options, &mut ws, &mut res)
                .map(|()| res);
            out.push(r);
        }
    }
}
