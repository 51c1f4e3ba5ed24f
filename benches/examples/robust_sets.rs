//! Landmark sets with one landmark moved far off, and cafm's plain, Cauchy and Huber fits
//! of them, for the scipy reference (`benches/python/robust_reference.py`):
//! `CAFM_MODEL_DIR=… cargo run --release -p cafm-benches --example robust_sets -- [LAMBDA] [SETS] [OUT]`
//! (default λ = 50, 200 sets, `$TMPDIR/cafm_robust_sets_50.txt`).
//!
//! The sets are the released model's cafm13 landmarks with α from the prior eq. 8 implies
//! for λ and 1 px noise (αⱼ ~ N(0, σⱼ²/λ)), random poses, 1 px noise, and one landmark moved
//! 30–80 px. One line per set, numbers separated by spaces: true α, f, R (row-major), t;
//! the clean and the corrupted points (x, y per landmark); then α, f, R, t of the plain,
//! Cauchy and Huber fits (default scale).

use std::io::Write as _;

use cafm::camera::WeakPerspective;
use cafm::fit::{FitResult, Fitter, Landmarks, Loss};
use cafm_benches::Setup;
use cafm_benches::robust::{move_one, options, prior_sets};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    if let Err(e) = run() {
        eprintln!("robust_sets: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::var_os("CAFM_MODEL_DIR").is_none() {
        return Err(
            "set CAFM_MODEL_DIR to the released model (the scipy reference reads it)".into(),
        );
    }
    let mut args = std::env::args().skip(1);
    let lambda: f64 = args.next().map_or(Ok(50.0), |s| s.parse())?;
    let count: usize = args.next().map_or(Ok(200), |s| s.parse())?;
    let out = args.next().map_or_else(
        || std::env::temp_dir().join(format!("cafm_robust_sets_{lambda}.txt")),
        Into::into,
    );
    let setup = Setup::from_env()?;
    let fitter = Fitter::new(&setup.model, &setup.scheme, options(lambda, Loss::Squared))?;
    let mut rng = ChaCha8Rng::seed_from_u64(28);
    let mut text = String::new();
    for (clean, alpha, camera) in prior_sets(&setup, count, 28, lambda) {
        let mut bad = clean.clone();
        move_one(&mut bad, &mut rng);
        let fits = [Loss::Squared, Loss::CAUCHY, Loss::HUBER]
            .map(|loss| fitter.fit_with(&bad, &options(lambda, loss)))
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        text.push_str(&dump_line(&alpha, &camera, [&clean, &bad], &fits));
    }
    std::fs::File::create(&out)?.write_all(text.as_bytes())?;
    println!("{count} sets at λ = {lambda}: {}", out.display());
    Ok(())
}

/// One line of numbers per corrupted set for the scipy reference
/// (`benches/python/robust_reference.py`): true α, f, R (row-major), t; the clean and the
/// corrupted points (x, y per landmark); then α, f, R, t of the plain, Cauchy and Huber fits.
fn dump_line(
    alpha: &[f64],
    cam: &WeakPerspective,
    sets: [&Landmarks; 2],
    fits: &[FitResult],
) -> String {
    let mut v: Vec<f64> = Vec::new();
    let camera = |a: &[f64], c: &WeakPerspective, v: &mut Vec<f64>| {
        v.extend_from_slice(a);
        v.push(c.scale);
        v.extend(c.rotation.rows().iter().flatten());
        v.extend(c.translation);
    };
    camera(alpha, cam, &mut v);
    for lm in sets {
        v.extend(lm.points.iter().flat_map(|p| p.unwrap_or([f64::NAN; 2])));
    }
    for r in fits {
        camera(&r.alpha, &r.camera, &mut v);
    }
    let cells: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    cells.join(" ") + "\n"
}
