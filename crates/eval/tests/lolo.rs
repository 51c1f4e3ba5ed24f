//! Leave-one-landmark-out: `evaluate` against an independent recomputation with the
//! library's `Fitter`, the streaming reader path, and bad input.

use std::path::PathBuf;

use cafm_camera::ImageFrame;
use cafm_dataset::{InputFormat, LandmarkReader, SyntheticSpec, synthetic_rows};
use cafm_eval::{
    EvalError, EvalOptions, Normaliser, OptionProblem, Sample, Stats, evaluate, evaluate_samples,
};
use cafm_fit::{FitOptions, FitWorkspace, Fitter, Landmarks};
use cafm_model::{LandmarkScheme, MorphableModel};

fn demo() -> (MorphableModel, LandmarkScheme) {
    let model = cafm_demo::demo_model().unwrap();
    let scheme = model.scheme("cat9").unwrap().clone();
    (model, scheme)
}

fn samples(model: &MorphableModel, scheme: &LandmarkScheme, rows: usize) -> Vec<Sample> {
    let spec = SyntheticSpec {
        rows,
        seed: 11,
        noise_px: 1.0,
        missing_probability: 0.1,
        spread: model.plausible_spread(),
        ..SyntheticSpec::default()
    };
    synthetic_rows(model, scheme, spec)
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

/// The error of each landmark of one row (None where it cannot be predicted), computed
/// from scratch: the fit without it (`Fitter::leave_one_out` on the points in the y-up
/// frame, the guarded fits `benches/tests/plain_basins.rs` checks against an independent
/// minimiser), `FitResult::landmarks` (the full shape S(α), eq. 2, then eq. 3) for the
/// prediction, divided by the annotated eye distance.
fn direct(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    fit: FitOptions,
    s: &Sample,
) -> Vec<Option<f64>> {
    let Ok(points) = s.points.as_ref() else {
        return vec![None; scheme.len()];
    };
    let frame = ImageFrame { height: s.height };
    let up: Vec<Option<[f64; 2]>> = points
        .iter()
        .map(|p| p.map(|p| frame.from_pixel(p)))
        .collect();
    let fitter = Fitter::new(model, scheme, fit).unwrap();
    let fits = fitter.leave_one_out(&Landmarks::new(up), &fit, &mut FitWorkspace::new());
    fits.into_iter()
        .enumerate()
        .map(|(j, r)| {
            let u = points[j]?;
            let (a, b) = (points[0]?, points[1]?);
            let iod = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            let r = r?.ok()?;
            let q = frame.to_pixel(r.landmarks(model, scheme).unwrap()[j]);
            Some(((q[0] - u[0]).powi(2) + (q[1] - u[1]).powi(2)).sqrt() / iod)
        })
        .collect()
}

fn assert_agrees(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    fit: FitOptions,
    rows: &[Sample],
    report: &cafm_eval::EvalReport,
) {
    let mut compared = 0;
    for (s, r) in rows.iter().zip(&report.per_row) {
        assert_eq!(s.image, r.image);
        let errors = direct(model, scheme, fit, s);
        for (j, &want) in errors.iter().enumerate() {
            match (want, r.errors[j]) {
                (Some(w), Some(g)) => {
                    assert!(
                        (w - g).abs() <= 1e-9 * w.max(1e-3),
                        "{} {}: evaluate {g} vs direct {w}",
                        s.image,
                        scheme.landmarks[j].name
                    );
                    compared += 1;
                }
                (None, None) => {}
                (w, g) => panic!("{} landmark {j}: direct {w:?}, evaluate {g:?}", s.image),
            }
        }
    }
    assert!(compared > rows.len() * 5, "only {compared} errors compared");
}

#[test]
fn evaluate_agrees_with_fitter_directly_on_the_demo_model() {
    let (model, scheme) = demo();
    let rows = samples(&model, &scheme, 40);
    let fit = FitOptions::for_model(&model);
    let opts = EvalOptions {
        fit,
        ..EvalOptions::default()
    };
    let report = evaluate_samples(&model, &scheme, &rows, &opts).unwrap();
    assert_eq!(report.normaliser, "distance left_eye–right_eye");
    assert_agrees(&model, &scheme, fit, &rows, &report);
    // Overall statistics are those of the per-row errors.
    let all: Vec<f64> = report
        .per_row
        .iter()
        .flat_map(|r| r.errors.iter().flatten().copied())
        .collect();
    let st = Stats::of(&all);
    assert_eq!(
        (st.count, st.mean, st.median, st.p90),
        (report.evaluated, report.mean, report.median, report.p90)
    );
    // Thread count does not change a bit.
    let one = evaluate_samples(
        &model,
        &scheme,
        &rows,
        &EvalOptions {
            threads: Some(1),
            ..opts.clone()
        },
    )
    .unwrap();
    assert_eq!(one, report);
}

#[test]
fn evaluate_agrees_with_fitter_directly_on_real_cat_annotations() {
    let Some([model_dir, cat9]) = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9],
        "evaluate_agrees_with_fitter_directly_on_real_cat_annotations",
    ) else {
        return;
    };
    let model = MorphableModel::load(&model_dir).unwrap();
    let scheme = model.scheme("cat9").unwrap().clone();
    let fit = FitOptions::for_model(&model);
    let opts = EvalOptions {
        fit,
        ..EvalOptions::default()
    };
    let reader = LandmarkReader::open(&cat9, InputFormat::Cat9, &scheme, None).unwrap();
    let report = evaluate(&model, &scheme, reader, &opts).unwrap();
    let reader = LandmarkReader::open(&cat9, InputFormat::Cat9, &scheme, None).unwrap();
    let rows: Vec<Sample> = cafm_eval::read_samples(reader).unwrap();
    assert_eq!(report.rows, rows.len());
    let n = rows.len().min(40);
    let head = cafm_eval::EvalReport {
        per_row: report.per_row[..n].to_vec(),
        ..report.clone()
    };
    assert_agrees(&model, &scheme, fit, &rows[..n], &head);
    eprintln!("real cat9 LOLO: {}", report.table());
}

/// The streaming path (a CSV read in batches by `LandmarkReader`) gives the same report as
/// rows in memory.
#[test]
fn streaming_reader_matches_rows_in_memory() {
    let (model, scheme) = demo();
    let rows = samples(&model, &scheme, 30);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("l.csv");
    let mut text = String::from("image,image_height");
    for l in &scheme.landmarks {
        text += &format!(",{0}_x,{0}_y", l.name);
    }
    text += "\n";
    for s in &rows {
        text += &format!("{},{}", s.image, s.height.unwrap());
        for p in s.points.as_ref().unwrap() {
            match p {
                Some(p) => text += &format!(",{:?},{:?}", p[0], p[1]),
                None => text += ",,",
            }
        }
        text += "\n";
    }
    std::fs::write(&path, text).unwrap();
    let opts = EvalOptions {
        fit: FitOptions::for_model(&model),
        ..EvalOptions::default()
    };
    let reader = LandmarkReader::open(&path, InputFormat::Csv, &scheme, None).unwrap();
    let streamed = evaluate(&model, &scheme, reader, &opts).unwrap();
    let memory = evaluate_samples(&model, &scheme, &rows, &opts).unwrap();
    for (a, b) in streamed.per_row.iter().zip(&memory.per_row) {
        assert_eq!(a.errors, b.errors);
        assert_eq!(a.predicted, b.predicted);
    }
    assert_eq!(streamed.mean, memory.mean);
}

#[test]
fn rows_that_cannot_be_evaluated_are_reported() {
    let (model, scheme) = demo();
    let mut rows = samples(&model, &scheme, 6);
    // Four points: without any one of them the camera has three, fewer than it needs.
    if let Ok(p) = &mut rows[1].points {
        for q in p.iter_mut().skip(4) {
            *q = None;
        }
    }
    // No right eye: no inter-ocular distance.
    if let Ok(p) = &mut rows[2].points {
        p[1] = None;
    }
    rows[3].points = Err("l.csv:5: field 3 (mouth_x): not a number".into());
    let opts = EvalOptions {
        fit: FitOptions::for_model(&model),
        ..EvalOptions::default()
    };
    let r = evaluate_samples(&model, &scheme, &rows, &opts).unwrap();
    assert_eq!(r.rows, 6);
    assert_eq!(r.evaluated_rows, 3);
    let few = &r.per_row[1];
    assert!(few.errors.iter().all(Option::is_none));
    assert_eq!(few.not_evaluated.len(), 4);
    let why = few.reason.as_deref().unwrap();
    assert!(why.contains("too few landmarks"), "{why}");
    assert!(
        r.per_row[2]
            .reason
            .as_deref()
            .unwrap()
            .contains("right_eye")
    );
    assert!(r.per_row[3].reason.as_deref().unwrap().contains("mouth_x"));
    assert_eq!(r.not_evaluated, 4);

    // With the bounding box as normaliser the eyeless row is evaluated.
    let bbox = EvalOptions {
        normaliser: Normaliser::BoundingBox,
        ..opts.clone()
    };
    let r = evaluate_samples(&model, &scheme, &rows, &bbox).unwrap();
    assert!(r.per_row[2].reason.is_none() && r.per_row[2].errors[0].is_some());

    // Nothing evaluable at all is an error, not an empty report.
    let e = evaluate_samples(&model, &scheme, &rows[1..2], &opts).unwrap_err();
    match &e {
        EvalError::NothingEvaluated {
            rows: 1,
            first: Some(first),
        } => assert_eq!(first.image, rows[1].image),
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("1 rows; first:"), "{e}");
}

#[test]
fn normaliser_errors_name_the_landmark() {
    let (model, scheme) = demo();
    let rows = samples(&model, &scheme, 3);
    let opts = EvalOptions {
        fit: FitOptions::for_model(&model),
        normaliser: Normaliser::parse("nose, left_eye").unwrap(),
        ..EvalOptions::default()
    };
    let e = evaluate_samples(&model, &scheme, &rows, &opts).unwrap_err();
    match &e {
        EvalError::UnknownLandmark {
            scheme: s,
            name,
            landmarks,
        } => {
            assert_eq!((s.as_str(), name.as_str()), ("cat9", "nose"));
            assert!(landmarks.iter().any(|l| l == "left_ear_1"), "{landmarks:?}");
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("\"nose\""), "{e}");
    for bad in ["nose", "a,a", ",b", "a,b,c"] {
        assert!(
            matches!(
                Normaliser::parse(bad),
                Err(EvalError::Options {
                    problem: OptionProblem::Normaliser { ref text }
                }) if text == bad
            ),
            "{bad}"
        );
    }
    // A scheme without eyes falls back to the bounding box under `auto`.
    let mut noeyes = scheme.clone();
    for l in &mut noeyes.landmarks {
        l.name = format!("p_{}", l.name);
    }
    let r = evaluate_samples(
        &model,
        &noeyes,
        &rows,
        &EvalOptions {
            normaliser: Normaliser::Auto,
            ..opts
        },
    )
    .unwrap();
    assert!(r.normaliser.starts_with("bounding-box"), "{}", r.normaliser);
}

#[test]
fn flags_find_a_swapped_annotation() {
    let (model, scheme) = demo();
    let mut rows = samples(&model, &scheme, 40);
    // Swap the mouth and the first ear point of a row: both must be flagged.
    let k = rows
        .iter()
        .position(|r| {
            r.points
                .as_ref()
                .is_ok_and(|p| p.iter().all(Option::is_some))
        })
        .unwrap();
    if let Ok(p) = &mut rows[k].points {
        p.swap(2, 3);
    }
    let opts = EvalOptions {
        fit: FitOptions::for_model(&model),
        ..EvalOptions::default()
    };
    let r = evaluate_samples(&model, &scheme, &rows, &opts).unwrap();
    let flags = r.flagged(5.0);
    // The worst flag is the swapped row; its other points may follow (a wrong point
    // spoils the fits that predict them), so only the row's own flags are checked.
    assert_eq!(flags[0].image, rows[k].image, "{flags:?}");
    let names: Vec<&str> = flags
        .iter()
        .filter(|f| f.image == rows[k].image)
        .map(|f| f.landmark.as_str())
        .collect();
    assert!(
        names.contains(&"mouth") && names.contains(&"left_ear_1"),
        "{names:?}"
    );
    let csv = cafm_eval::EvalReport::flags_csv(&flags);
    assert!(
        csv.starts_with("image,landmark,error,predicted_x,predicted_y\n"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), flags.len() + 1);
}

/// `Fitter::with_landmark_noise` weighs landmark j by `wⱼ/σⱼ²`: the same fit as row
/// weights `1/σⱼ²`, and a uniform σ = c is eq. 8 with λ·c² (the objective divided by c²).
#[test]
fn landmark_noise_is_a_weight_of_one_over_sigma_squared() {
    let (model, scheme) = demo();
    let rows = samples(&model, &scheme, 5);
    let frame = ImageFrame {
        height: rows[0].height,
    };
    let points: Vec<Option<[f64; 2]>> = rows[0]
        .points
        .as_ref()
        .unwrap()
        .iter()
        .map(|p| p.map(|p| frame.from_pixel(p)))
        .collect();
    let fit = FitOptions::for_model(&model);
    let sigma: Vec<f64> = (0..scheme.len()).map(|j| 0.5 + 0.2 * j as f64).collect();
    let noise = cafm_model::LandmarkNoise {
        sigma: sigma.clone(),
    };
    let noisy = Fitter::new(&model, &scheme, fit)
        .unwrap()
        .with_landmark_noise(&noise)
        .unwrap();
    let plain = Fitter::new(&model, &scheme, fit).unwrap();
    let a = noisy.fit(&Landmarks::new(points.clone())).unwrap();
    let b = plain
        .fit(&Landmarks {
            points: points.clone(),
            weights: sigma.iter().map(|s| 1.0 / (s * s)).collect(),
        })
        .unwrap();
    assert_eq!(a, b);

    let c = 2.0;
    let uniform = cafm_model::LandmarkNoise {
        sigma: vec![c; scheme.len()],
    };
    let lambda = fit.lambda.unwrap();
    let u = Fitter::new(&model, &scheme, fit)
        .unwrap()
        .with_landmark_noise(&uniform)
        .unwrap();
    let a = u.fit(&Landmarks::new(points.clone())).unwrap();
    let scaled = FitOptions {
        lambda: Some(lambda * c * c),
        ..fit
    };
    let b = plain.fit_with(&Landmarks::new(points), &scaled).unwrap();
    let da = a
        .alpha
        .iter()
        .zip(&b.alpha)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(da < 1e-6, "α differs by {da:e}");
    assert!((a.objective * c * c - b.objective).abs() < 1e-8 * b.objective);

    // Bad noise is refused.
    for bad in [
        vec![1.0; scheme.len() - 1],
        vec![0.0; scheme.len()],
        vec![f64::NAN; scheme.len()],
    ] {
        let n = cafm_model::LandmarkNoise { sigma: bad };
        assert!(
            Fitter::new(&model, &scheme, fit)
                .unwrap()
                .with_landmark_noise(&n)
                .is_err()
        );
    }
}
