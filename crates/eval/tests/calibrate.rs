//! Scheme calibration: synthetic recovery of moved points with known truth, symmetry,
//! noise, options, and the shipped cat9 scheme.

use std::path::PathBuf;

use cafm_dataset::{SyntheticSpec, synthetic_rows};
use cafm_eval::{
    CalibrateOptions, EvalError, OptionProblem, Sample, calibrate, mirror_map, vertex_spacing,
};
use cafm_fit::FitOptions;
use cafm_model::{Landmark, LandmarkScheme, MorphableModel};

fn rows(model: &MorphableModel, truth: &LandmarkScheme, n: usize, noise_px: f64) -> Vec<Sample> {
    let spec = SyntheticSpec {
        rows: n,
        seed: 5,
        noise_px,
        spread: model.plausible_spread(),
        ..SyntheticSpec::default()
    };
    synthetic_rows(model, truth, spec)
        .unwrap()
        .enumerate()
        .map(|(i, r)| {
            let r = r.unwrap();
            Sample {
                image: r.image,
                file: PathBuf::from("synthetic"),
                line: i as u64 + 1,
                height: Some(r.image_height),
                points: Ok(r.pixels),
            }
        })
        .collect()
}

fn position(model: &MorphableModel, w: &[(u32, f64)]) -> [f64; 3] {
    let mut p = [0.0; 3];
    for &(v, x) in w {
        for (pc, m) in p.iter_mut().zip(model.mean()[v as usize]) {
            *pc += x * m;
        }
    }
    p
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt()
}

/// The vertex nearest to `target_spacings` vertex spacings from `v`, on the face's side
/// (similar z), so a moved point is still on the visible surface.
fn vertex_at(model: &MorphableModel, v: u32, distance: f64) -> u32 {
    let p = model.mean()[v as usize];
    (0..model.vertex_count() as u32)
        .min_by(|&a, &b| {
            let da = (dist(model.mean()[a as usize], p) - distance).abs()
                + (model.mean()[a as usize][2] - p[2]).abs();
            let db = (dist(model.mean()[b as usize], p) - distance).abs()
                + (model.mean()[b as usize][2] - p[2]).abs();
            da.total_cmp(&db)
        })
        .unwrap()
}

/// Truth scheme `truth` generates the data; the calibration starts from a copy whose
/// landmarks `moved` sit 2.5–3 vertex spacings off. It must bring every point to within
/// a fraction of a spacing of the truth (the points that predict best need not be exactly
/// the generating ones: λ = 3000 biases the fits, and the calibrated training error ends
/// slightly *below* the truth's), and leave most right points exactly where they were.
fn recovers(model: &MorphableModel, truth: &LandmarkScheme, moved: &[usize], fit: FitOptions) {
    let spacing = vertex_spacing(model.mean(), model.triangles());
    let mut start = truth.clone();
    for &j in moved {
        let v = truth.landmarks[j].weights[0].0;
        start.landmarks[j].weights = vec![(vertex_at(model, v, 2.5 * spacing), 1.0)];
    }
    let data = rows(model, truth, 300, 1.0);
    let options = CalibrateOptions {
        fit,
        max_move: Some(4.0 * spacing),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(model, &start, None, &data, &options).unwrap();
    let at_truth = cafm_eval::evaluate_samples(
        model,
        truth,
        &data,
        &cafm_eval::EvalOptions {
            fit,
            ..Default::default()
        },
    )
    .unwrap();
    eprintln!(
        "training LOLO {:.4} → {:.4} (truth {:.4}), sweeps {:?}",
        cal.before.mean, cal.after.mean, at_truth.mean, cal.trials[0].sweeps
    );
    let mut worst: (f64, String) = (0.0, String::new());
    let mut unmoved = 0;
    for (j, l) in cal.scheme.landmarks.iter().enumerate() {
        let got = position(model, &l.weights);
        let want = position(model, &truth.landmarks[j].weights);
        let from = position(model, &start.landmarks[j].weights);
        let off = dist(got, want) / spacing;
        eprintln!(
            "{:<12} start {:.2} spacings off, calibrated {off:.3} off",
            l.name,
            dist(from, want) / spacing
        );
        if !moved.contains(&j) && l.weights == truth.landmarks[j].weights {
            unmoved += 1;
        }
        if off > worst.0 {
            worst = (off, l.name.clone());
        }
    }
    assert!(
        worst.0 < 0.7,
        "{}: {:.3} spacings from the truth",
        worst.1,
        worst.0
    );
    let right = truth.len() - moved.len();
    assert!(
        2 * unmoved >= right,
        "only {unmoved} of {right} right points stayed exactly"
    );
    assert!(cal.after.mean < cal.before.mean);
}

#[test]
fn recovers_moved_points_on_the_real_model() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "recovers_moved_points_on_the_real_model",
    ) else {
        return;
    };
    let model = MorphableModel::load(&dir).unwrap();
    // cafm13's vertices for the cat9 points, the eyes at one of cafm13's eye vertices.
    let truth = LandmarkScheme {
        name: "truth".into(),
        landmarks: [1104u32, 463, 589, 775, 780, 716, 73, 136, 120]
            .iter()
            .zip([
                "left_eye",
                "right_eye",
                "mouth",
                "l1",
                "l2",
                "l3",
                "r1",
                "r2",
                "r3",
            ])
            .map(|(&v, n)| Landmark {
                name: n.into(),
                weights: vec![(v, 1.0)],
            })
            .collect(),
    };
    recovers(&model, &truth, &[2, 4, 8], FitOptions::for_model(&model));
}

#[test]
fn symmetric_calibration_keeps_mirror_pairs_mirrored() {
    let model = cafm_demo::demo_model().unwrap();
    let truth = model.scheme("cat9").unwrap().clone();
    let (mirror, worst) = mirror_map(model.mean());
    let spacing = vertex_spacing(model.mean(), model.triangles());
    eprintln!("demo mesh mirror error {:.3} spacings", worst / spacing);
    let data = rows(&model, &truth, 120, 1.0);
    let options = CalibrateOptions {
        fit: FitOptions::for_model(&model),
        symmetric: true,
        max_sweeps: 3,
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&model, &truth, None, &data, &options).unwrap();
    // left_eye ↔ right_eye: the right eye's weights are the left's with the vertex map.
    let s = &cal.scheme.landmarks;
    let mut mapped: Vec<(u32, f64)> = s[0]
        .weights
        .iter()
        .map(|&(v, w)| (mirror[v as usize], w))
        .collect();
    mapped.sort_by_key(|x| x.0);
    assert_eq!(
        mapped, s[1].weights,
        "{:?} vs {:?}",
        s[0].weights, s[1].weights
    );
}

#[test]
fn noise_and_lambda_choice_are_recorded() {
    let model = cafm_demo::demo_model().unwrap();
    let truth = model.scheme("cat9").unwrap().clone();
    let data = rows(&model, &truth, 80, 1.0);
    let base = FitOptions::for_model(&model);
    let options = CalibrateOptions {
        fit: base,
        noise: true,
        lambdas: [0.5, 1.0, 2.0]
            .map(|x| x * FitOptions::model_lambda(&model))
            .to_vec(),
        max_sweeps: 2,
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&model, &truth, None, &data, &options).unwrap();
    assert_eq!(cal.trials.len(), 3);
    let best = cal
        .trials
        .iter()
        .min_by(|a, b| a.after.total_cmp(&b.after))
        .unwrap();
    assert_eq!(best.lambda, cal.lambda);
    if let Some(n) = &cal.noise {
        n.validate(&cal.scheme).unwrap();
        let mean_w = n.weights().iter().sum::<f64>() / n.sigma.len() as f64;
        assert!((mean_w - 1.0).abs() < 1e-12, "{mean_w}");
    }
    // The written file reads back as the same scheme and noise.
    let record = cal.record("synthetic", &options);
    let text = cafm_eval::scheme_json(&cal.scheme, cal.noise.as_ref(), Some(&record));
    let (back, noise) =
        LandmarkScheme::from_json_str_with_noise(&text, model.vertex_count()).unwrap();
    assert_eq!(back, cal.scheme);
    assert_eq!(noise, cal.noise);
    assert_eq!(record["rows"], 80);
    assert!(
        record["lolo_before"]["mean"].as_f64().unwrap()
            >= record["lolo_after"]["mean"].as_f64().unwrap()
    );
}

#[test]
fn bad_options_are_errors() {
    let model = cafm_demo::demo_model().unwrap();
    let truth = model.scheme("cat9").unwrap().clone();
    let data = rows(&model, &truth, 10, 1.0);
    type Want = fn(&OptionProblem) -> bool;
    let cases: [(CalibrateOptions, Want); 4] = [
        (
            CalibrateOptions {
                max_move: Some(-1.0),
                ..CalibrateOptions::default()
            },
            |p| matches!(p, OptionProblem::MoveLimit { value } if *value == -1.0),
        ),
        (
            CalibrateOptions {
                lambdas: vec![0.0],
                ..CalibrateOptions::default()
            },
            |p| matches!(p, OptionProblem::Lambda { value } if *value == 0.0),
        ),
        (
            CalibrateOptions {
                max_sweeps: 0,
                ..CalibrateOptions::default()
            },
            |p| matches!(p, OptionProblem::NoSweeps),
        ),
        (
            CalibrateOptions {
                significance: f64::NAN,
                ..CalibrateOptions::default()
            },
            |p| matches!(p, OptionProblem::Significance { .. }),
        ),
    ];
    for (options, want) in cases {
        let e = calibrate(&model, &truth, None, &data, &options).unwrap_err();
        assert!(
            matches!(&e, EvalError::Options { problem } if want(problem)),
            "{e}"
        );
    }
    let e = cafm_eval::cross_validate(&model, &truth, None, &data, 11, &Default::default())
        .unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::Options {
                problem: OptionProblem::Folds {
                    folds: 11,
                    rows: 10
                }
            }
        ),
        "{e}"
    );
}

/// The CAT annotations read with `cat9-vertex`, and the model (None: data not configured).
fn cat9_rows(test: &str) -> Option<(MorphableModel, LandmarkScheme, Vec<Sample>)> {
    let [model_dir, cat9] = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9],
        test,
    )?;
    let model = MorphableModel::load(&model_dir).unwrap();
    let start = LandmarkScheme::builtin("cat9-vertex").unwrap();
    let reader =
        cafm_dataset::LandmarkReader::open(&cat9, cafm_dataset::InputFormat::Cat9, &start, None)
            .unwrap();
    let samples = cafm_eval::read_samples(reader).unwrap();
    assert_eq!(
        samples.len(),
        224,
        "the shipped scheme was calibrated on 224 rows"
    );
    Some((model, start, samples))
}

/// Calibrates `cat9-vertex` on the CAT rows as `calibrate-scheme --symmetric` does, with
/// `fit`, and checks the result is the shipped `cat9` (vertices, weights within `tol`).
fn calibrates_to_the_shipped_cat9(
    model: &MorphableModel,
    start: &LandmarkScheme,
    samples: &[Sample],
    fit: FitOptions,
    tol: f64,
) -> cafm_eval::Calibration {
    let options = CalibrateOptions {
        fit,
        symmetric: true,
        ..CalibrateOptions::default()
    };
    let cal = calibrate(model, start, None, samples, &options).unwrap();
    let shipped = LandmarkScheme::cat9();
    let mut worst = 0.0f64;
    for (got, want) in cal.scheme.landmarks.iter().zip(&shipped.landmarks) {
        assert_eq!(got.name, want.name);
        let gv: Vec<u32> = got.weights.iter().map(|w| w.0).collect();
        let wv: Vec<u32> = want.weights.iter().map(|w| w.0).collect();
        assert_eq!(gv, wv, "{}: vertices", got.name);
        for (g, w) in got.weights.iter().zip(&want.weights) {
            worst = worst.max((g.1 - w.1).abs());
            assert!(
                (g.1 - w.1).abs() < tol,
                "{}: weight {} vs {}",
                got.name,
                g.1,
                w.1
            );
        }
    }
    eprintln!("cat9 calibration: largest weight difference from the shipped file {worst:.1e}");
    cal
}

/// The shipped `cat9` is what `calibrate-scheme --scheme cat9-vertex --symmetric` makes of
/// the CAT annotations (the command calls `calibrate` with these options), and its
/// leave-one-out error on them is the recorded one.
#[test]
fn shipped_cat9_is_the_calibration_of_the_cat_annotations() {
    let Some((model, start, samples)) =
        cat9_rows("shipped_cat9_is_the_calibration_of_the_cat_annotations")
    else {
        return;
    };
    let cal = calibrates_to_the_shipped_cat9(
        &model,
        &start,
        &samples,
        FitOptions::for_model(&model),
        1e-9,
    );
    eprintln!(
        "cat9 calibration: training LOLO {:.4} → {:.4}",
        cal.before.mean, cal.after.mean
    );
    assert!(
        (cal.before.mean - 0.1884).abs() < 5e-4,
        "{}",
        cal.before.mean
    );
    assert!(cal.after.mean < 0.160, "{}", cal.after.mean);
}

/// The leave-one-out fits reach their lowest minimum (`Fitter::leave_one_out`), not the
/// basin `Exact`'s path happens to land in: started differently (three Algorithm 1
/// iterations before Newton instead of one), the calibration is the shipped file again (weights within 1e-6; 1.5e-8 measured). With the fresh fits alone
/// the same change moved weights by 0.022.
#[test]
fn shipped_cat9_does_not_depend_on_exacts_path() {
    let Some((model, start, samples)) = cat9_rows("shipped_cat9_does_not_depend_on_exacts_path")
    else {
        return;
    };
    let fit = FitOptions {
        start_iterations: 3,
        ..FitOptions::for_model(&model)
    };
    calibrates_to_the_shipped_cat9(&model, &start, &samples, fit, 1e-6);
}
