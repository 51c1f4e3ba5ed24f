//! Robust runs: the `loss_objective` column against a recomputation from the outputs, the
//! scale chosen by `auto_loss_scale` against the known noise of synthetic rows, and the
//! label-swap check against planted swaps.

mod common;

use std::collections::HashMap;
use std::path::Path;

use cafm_dataset::{
    DatasetError, InputFormat, RunOptions, SchemeChoice, Summary, SyntheticRow, SyntheticSpec,
    write_synthetic,
};
use cafm_fit::{Loss, LossKind};
use cafm_model::{LandmarkScheme, MorphableModel, Spread};
use common::{read_csv, synth, synthetic_model, temp_dir};

fn spec(rows: usize, seed: u64, noise_px: f64) -> SyntheticSpec {
    SyntheticSpec {
        rows,
        seed,
        noise_px,
        spread: Spread::Sigma,
        ..SyntheticSpec::default()
    }
}

fn write_csv(path: &Path, scheme: &LandmarkScheme, rows: &[SyntheticRow]) {
    write_synthetic(path, InputFormat::Csv, scheme, rows.iter().cloned().map(Ok)).unwrap();
}

fn options(landmarks: &Path, out: &Path, outputs: &str, loss: Loss) -> RunOptions {
    let mut o = RunOptions {
        out: out.to_path_buf(),
        outputs: outputs.parse().unwrap(),
        threads: Some(2),
        ..RunOptions::new(landmarks)
    };
    o.fit.loss = loss;
    o
}

/// A CSV file as one map per row.
fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

fn run(model: &MorphableModel, o: RunOptions) -> Summary {
    cafm_dataset::run(model, o, &mut |_| {}).unwrap()
}

/// One robust run of `input` (`rows`) with `kind` at scale `c` into `out`: each row's
/// `loss_objective` is `Σρ(e) + λΣ(α/σ)²` recomputed from `fitted_landmarks.csv`, the
/// input and the α columns, and the outliers are down-weighted.
fn check_loss_objective(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    rows: &[SyntheticRow],
    input: &Path,
    out: &Path,
    kind: LossKind,
    c: f64,
) {
    let s = run(
        model,
        options(input, out, "params,landmarks", kind.with_scale(c)),
    );
    assert_eq!(s.fitted, 12);
    let lambda = s.options.lambda;
    let params = read_csv(&out.join("params.csv"));
    let fitted = read_csv(&out.join("fitted_landmarks.csv"));
    let sigma = model.sigma();
    let mut moved_weights = 0;
    for ((p, f), truth) in params.iter().zip(&fitted).zip(rows) {
        let mut data = 0.0;
        for (l, obs) in scheme.landmarks.iter().zip(&truth.pixels) {
            let obs = obs.unwrap();
            let (x, y) = (
                num(f, &format!("{}_x", l.name)),
                num(f, &format!("{}_y", l.name)),
            );
            // The input file holds the pixels as written (shortest round trip).
            let e2 = (x - obs[0]).powi(2) + (y - obs[1]).powi(2);
            data += match kind {
                LossKind::Cauchy => c * c * (e2 / (c * c)).ln_1p(),
                LossKind::GemanMcClure => c * c * e2 / (c * c + e2),
                k => panic!("no ρ here for {k}"),
            };
            if num(f, &format!("{}_weight", l.name)) < 0.5 {
                moved_weights += 1;
            }
        }
        let prior: f64 = (0..model.component_count())
            .map(|j| (num(p, &format!("alpha_{j}")) / sigma[j]).powi(2))
            .sum();
        let expected = data + lambda * prior;
        let got = num(p, "loss_objective");
        assert!(
            (got - expected).abs() <= 1e-9 * expected.abs(),
            "{kind} {}: loss_objective {got} but Σρ(e) + λΣ(α/σ)² = {expected}",
            p["image"]
        );
        // `objective` stays eq. 8's squared value, which an outlier makes larger.
        assert!(num(p, "objective") >= got - 1e-9 * got);
    }
    assert!(
        moved_weights >= 3,
        "{kind}: the outliers were not down-weighted"
    );
}

#[test]
fn loss_objective_is_the_robust_objective_recomputed_from_the_outputs() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("loss-objective");
    let mut rows = synth(&model, &scheme, spec(12, 3, 1.0));
    // Outliers, so that the robust weights are far from 1 on some points.
    for (i, row) in rows.iter_mut().enumerate().step_by(3) {
        let p = row.pixels[i % 13].as_mut().unwrap();
        p[0] += 40.0;
    }
    let input = dir.path().join("in.csv");
    write_csv(&input, &scheme, &rows);
    for (kind, c) in [(LossKind::Cauchy, 12.0), (LossKind::GemanMcClure, 20.0)] {
        check_loss_objective(
            &model,
            &scheme,
            &rows,
            &input,
            &dir.path().join(kind.name()),
            kind,
            c,
        );
    }
    let plain = dir.path().join("plain");
    run(&model, options(&input, &plain, "params", Loss::Squared));
    let header = std::fs::read_to_string(plain.join("params.csv")).unwrap();
    assert!(!header.lines().next().unwrap().contains("loss_objective"));
    let summary = std::fs::read_to_string(plain.join("summary.json")).unwrap();
    for key in [
        "loss_scale",
        "robust_weights",
        "noise_estimate",
        "swap_flags",
    ] {
        assert!(!summary.contains(key), "a plain summary has {key}");
    }
}

#[test]
fn auto_scale_matches_the_noise_of_synthetic_rows() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("auto-scale");
    for (noise, seed) in [(1.0, 11), (2.0, 12), (4.0, 13)] {
        let rows = synth(&model, &scheme, spec(60, seed, noise));
        let input = dir.path().join(format!("in-{noise}.csv"));
        write_csv(&input, &scheme, &rows);
        let out = dir.path().join(format!("out-{noise}"));
        let mut o = options(&input, &out, "params,landmarks", Loss::CAUCHY);
        o.auto_loss_scale = true;
        let s = run(&model, o);
        let est = s.noise_estimate.expect("an auto run records its estimate");
        let matched = 3.0 * noise;
        assert!(
            (est.loss_scale / matched - 1.0).abs() <= 0.25,
            "{noise} px noise: scale {} (σ̂ = {}), noise-matched {matched}",
            est.loss_scale,
            est.sigma
        );
        eprintln!(
            "{noise} px noise: scale {:.3} px, σ̂ = {:.3} px",
            est.loss_scale, est.sigma
        );
        assert_eq!(s.options.loss_scale, Some(est.loss_scale));
        assert_eq!(est.rows, 60);
        assert!(est.dof >= 20.0 && est.residuals <= 60 * 26);
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(json["options"]["loss"], "cauchy");
        // serde_json reads floats to within an ulp.
        let close = |v: &serde_json::Value, x: f64| (v.as_f64().unwrap() / x - 1.0).abs() < 1e-14;
        assert!(close(&json["options"]["loss_scale"], est.loss_scale));
        assert!(close(&json["noise_estimate"]["sigma"], est.sigma));
        // Clean Gaussian rows: hardly a point is let go at a noise-matched scale.
        let w = s.robust_weights.unwrap();
        assert_eq!(w.points, 60 * 13);
        assert!(w.share_below() < 0.01, "{w:?}");
        // Geman–McClure takes 5σ̂ from the same first pass.
        let out = dir.path().join(format!("gm-{noise}"));
        let mut o = options(&input, &out, "params", Loss::GEMAN_MCCLURE);
        o.auto_loss_scale = true;
        let gm = run(&model, o).noise_estimate.unwrap();
        assert_eq!(gm.sigma, est.sigma);
        assert!((gm.loss_scale - 5.0 * est.sigma).abs() <= 1e-12 * gm.loss_scale);
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(json["options"]["loss"], "geman-mcclure");
    }
}

#[test]
fn auto_scale_of_a_tiny_dataset_is_a_clear_error() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("auto-tiny");
    let mut rows = synth(&model, &scheme, spec(1, 5, 1.0));
    for p in &mut rows[0].pixels[5..] {
        *p = None;
    }
    let input = dir.path().join("in.csv");
    write_csv(&input, &scheme, &rows);
    let out = dir.path().join("out");
    let mut o = options(&input, &out, "params", Loss::CAUCHY);
    o.auto_loss_scale = true;
    let e = cafm_dataset::run(&model, o, &mut |_| {}).unwrap_err();
    assert!(
        matches!(e, DatasetError::TooFewResiduals { rows: 1, dof, needed, .. } if dof < needed),
        "{e}"
    );
    let message = e.to_string();
    assert!(message.contains("fewer than the 20 needed"), "{message}");
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn planted_label_swaps_are_flagged_by_name_and_nothing_else() {
    let model = synthetic_model();
    let scheme = model.scheme("cat9").unwrap().clone();
    let dir = temp_dir("swaps");
    let mut rows = synth(&model, &scheme, spec(40, 21, 0.5));
    let pos = |name: &str| scheme.position(name).unwrap();
    let swap = |row: &mut SyntheticRow, pairs: &[(&str, &str)]| {
        for (a, b) in pairs {
            row.pixels.swap(pos(a), pos(b));
        }
    };
    swap(&mut rows[7], &[("left_eye", "right_eye")]);
    swap(
        &mut rows[23],
        &[
            ("left_ear_1", "right_ear_3"),
            ("left_ear_2", "right_ear_2"),
            ("left_ear_3", "right_ear_1"),
        ],
    );
    let input = dir.path().join("in.csv");
    write_csv(&input, &scheme, &rows);
    let out = dir.path().join("out");
    let mut o = options(&input, &out, "params", Loss::Squared);
    o.scheme = SchemeChoice::Named("cat9".into());
    o.check_swaps = true;
    let s = run(&model, o);
    assert_eq!(s.fitted, 40);
    let flagged: Vec<(u64, &str)> = s.swaps.iter().map(|f| (f.row, f.swap.as_str())).collect();
    assert_eq!(flagged, [(7, "eyes"), (23, "ears")]);
    assert_eq!(s.swap_flags, Some(2));
    let csv = read_csv(&out.join("swaps.csv"));
    assert_eq!(csv.len(), 2);
    assert_eq!(csv[0]["image"], rows[7].image);
    assert_eq!(csv[0]["swap"], "eyes");
    assert!(num(&csv[0], "swapped_objective") < 0.5 * num(&csv[0], "objective"));
    // The row's own fit is kept: params.csv's objective is the annotated one.
    let params = read_csv(&out.join("params.csv"));
    assert_eq!(num(&params[7], "objective"), num(&csv[0], "objective"));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["swap_flags"], 2);
    assert!(
        json["files"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f == "swaps.csv")
    );
}

#[test]
fn check_swaps_needs_a_scheme_with_pairs() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("swaps-none");
    let rows = synth(&model, &scheme, spec(2, 1, 0.5));
    let input = dir.path().join("in.csv");
    write_csv(&input, &scheme, &rows);
    // The test model's `cafm13` names its points p0…p12: no built-in pairs apply.
    let mut o = options(&input, &dir.path().join("out"), "params", Loss::Squared);
    o.check_swaps = true;
    let e = cafm_dataset::run(&model, o, &mut |_| {}).unwrap_err();
    assert!(
        matches!(e, DatasetError::NoSymmetry { ref scheme } if scheme == "cafm13"),
        "{e}"
    );
}
