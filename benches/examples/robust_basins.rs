//! Issue 28's measurement of the robust fits' basins, at several λ:
//! `CAFM_MODEL_DIR=… cargo run --release -p cafm-benches --example robust_basins -- [SETS] [LAMBDA…]`
//! (default 1000 sets, λ = 18 50 3000).
//!
//! The sets are the bench model's cafm13 landmarks with α from the prior eq. 8 implies for
//! λ and 1 px noise (αⱼ ~ N(0, σⱼ²/λ)), random poses, 1 px noise; every fifth set also has
//! one landmark moved 30–80 px. Per λ it prints the mean projected-mesh error (px) of the
//! plain, Cauchy (3 px) and Huber (3 px) fits on the corrupted sets as a ratio to the plain
//! fit of the same sets uncorrupted (the bound: Cauchy within 1.3×), and the clean
//! sets' change against the plain fit (bound 1 %). It writes every set with its Cauchy fit
//! to `$TMPDIR/cafm_robust_basins_<λ>.txt` for the scipy multi-start check
//! (`benches/python/robust_multistart.py`): per line, 1 if corrupted else 0; true α, f, R
//! (row-major), t; the 13 observed points; the Cauchy fit's α, f, R, t and its
//! `loss_objective`. With `CAFM_ROBUST_LOSS=geman-mcclure` Geman–McClure (5 px) takes
//! Cauchy's place, and the file is `cafm_robust_basins_geman-mcclure_<λ>.txt`.

use std::io::Write as _;

use cafm::fit::{Fitter, Loss, LossKind};
use cafm_benches::Setup;
use cafm_benches::robust::{mesh_error, move_one, options, prior_sets, projected_mesh};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    if let Err(e) = run() {
        eprintln!("robust_basins: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let count: usize = args.next().map_or(Ok(1000), |s| s.parse())?;
    let mut lambdas: Vec<f64> = args.map(|s| s.parse()).collect::<Result<_, _>>()?;
    if lambdas.is_empty() {
        lambdas = vec![18.0, 50.0, 3000.0];
    }
    let setup = Setup::from_env()?;
    let kind: LossKind = std::env::var("CAFM_ROBUST_LOSS")
        .unwrap_or_else(|_| "cauchy".into())
        .parse()?;
    if !kind.with_scale(1.0).redescends() {
        return Err(format!("CAFM_ROBUST_LOSS: {kind} is not a redescending loss").into());
    }
    let studied = kind.with_scale(kind.default_scale());
    let name = match kind {
        LossKind::Cauchy => "Cauchy",
        _ => "Geman–McClure",
    };
    println!("{}, {count} sets, {studied}", setup.describe());
    for lambda in lambdas {
        let fitter = Fitter::new(&setup.model, &setup.scheme, options(lambda, Loss::Squared))?;
        let losses = [Loss::Squared, studied, Loss::HUBER];
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let (mut corrupted, mut clean) = ([0.0; 3], [0.0; 3]);
        let (mut nc, mut nk) = (0usize, 0usize);
        let mut uncorrupted = 0.0;
        // Corrupted sets: (set, Cauchy error, plain error uncorrupted).
        let mut per_set: Vec<(usize, f64, f64)> = Vec::new();
        let mut text = String::new();
        for (n, (lm, alpha, camera)) in prior_sets(&setup, count, 28, lambda).iter().enumerate() {
            let truth = projected_mesh(&setup.model, alpha, camera);
            let mut row = lm.clone();
            let bad = n % 5 == 0;
            let mut plain_error = 0.0;
            if bad {
                let plain = fitter.fit_with(lm, &options(lambda, Loss::Squared))?;
                plain_error = mesh_error(&setup.model, &plain, &truth);
                uncorrupted += plain_error;
                move_one(&mut row, &mut rng).ok_or("a set without landmarks")?;
            }
            let mut cauchy = None;
            for (l, &loss) in losses.iter().enumerate() {
                let fit = fitter.fit_with(&row, &options(lambda, loss))?;
                let e = mesh_error(&setup.model, &fit, &truth);
                if bad {
                    corrupted[l] += e;
                } else {
                    clean[l] += e;
                }
                if l == 1 {
                    if bad {
                        per_set.push((n, e, plain_error));
                    }
                    cauchy = Some(fit);
                }
            }
            if bad {
                nc += 1;
            } else {
                nk += 1;
            }
            let fit = cauchy.ok_or("no robust fit")?;
            let mut v: Vec<f64> = vec![f64::from(u8::from(bad))];
            let cam = |a: &[f64], c: &cafm::camera::WeakPerspective, v: &mut Vec<f64>| {
                v.extend_from_slice(a);
                v.push(c.scale);
                v.extend(c.rotation.rows().iter().flatten());
                v.extend(c.translation);
            };
            cam(alpha, camera, &mut v);
            v.extend(row.points.iter().flat_map(|p| p.unwrap_or([f64::NAN; 2])));
            cam(&fit.alpha, &fit.camera, &mut v);
            v.push(fit.loss_objective);
            let cells: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            text.push_str(&(cells.join(" ") + "\n"));
        }
        let base = uncorrupted / nc.max(1) as f64;
        let [p, c, h] = corrupted.map(|e| e / nc.max(1) as f64);
        let [kp, kc, kh] = clean.map(|e| e / nk.max(1) as f64);
        println!(
            "λ = {lambda}: {nc} corrupted sets: plain {p:.2} px ({:.2}×), {name} {c:.2} \
             ({:.2}×), Huber {h:.2} ({:.2}×) against {base:.2} px uncorrupted; {nk} clean \
             sets: plain {kp:.3} px, {name} {:+.2} %, Huber {:+.2} %",
            p / base,
            c / base,
            h / base,
            100.0 * (kc / kp - 1.0),
            100.0 * (kh / kp - 1.0),
        );
        // The sets that carry the excess: the largest Cauchy errors over the uncorrupted
        // plain fit's, and the ratio without them.
        per_set.sort_by(|a, b| (b.1 - b.2).total_cmp(&(a.1 - a.2)));
        let worst: Vec<String> = per_set
            .iter()
            .take(8)
            .map(|(n, e, p)| format!("set {n}: {e:.2} px (plain uncorrupted {p:.2})"))
            .collect();
        println!("  largest excess: {}", worst.join("; "));
        let rest = &per_set[per_set.len().min(8)..];
        let (ce, pe) = rest.iter().fold((0.0, 0.0), |(a, b), s| (a + s.1, b + s.2));
        println!(
            "  without those {}: {name} {:.3}× plain uncorrupted; median {name}/plain {:.3}",
            per_set.len().min(8),
            ce / pe,
            {
                let mut r: Vec<f64> = per_set.iter().map(|s| s.1 / s.2).collect();
                r.sort_by(f64::total_cmp);
                r.get(r.len() / 2).copied().unwrap_or(f64::NAN)
            }
        );
        let file = match kind {
            LossKind::Cauchy => format!("cafm_robust_basins_{lambda}.txt"),
            _ => format!("cafm_robust_basins_{kind}_{lambda}.txt"),
        };
        let out = std::env::temp_dir().join(file);
        std::fs::File::create(&out)?.write_all(text.as_bytes())?;
        println!("  sets and {name} fits: {}", out.display());
    }
    Ok(())
}
