//! Quick timing.
use cafm_benches::Setup;
use cafm_fit::{FitOptions, FitResult, FitWorkspace, Fitter, Method};
fn main() {
    let s = Setup::from_env().unwrap();
    println!("{}", s.describe());
    let sets = s.sets(2000, 1);
    let fitter = Fitter::new(&s.model, &s.scheme, FitOptions::default()).unwrap();
    let mut ws = FitWorkspace::new();
    let mut out = FitResult::empty();
    for m in [Method::Paper, Method::Exact] {
        let o = FitOptions { method: m, ..FitOptions::default() };
        let t = std::time::Instant::now();
        let mut sum = 0.0; let mut it = 0;
        for (lm, _, _) in &sets { fitter.fit_into(lm, &o, &mut ws, &mut out).unwrap(); sum += out.objective; it += out.iterations; }
        let dt = t.elapsed().as_secs_f64() / sets.len() as f64;
        println!("{m:?}: {:.2} us/fit, mean L {:.1}, mean it {:.1}", dt * 1e6, sum / sets.len() as f64, it as f64 / sets.len() as f64);
    }
}
