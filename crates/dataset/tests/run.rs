//! Whole runs of the library against synthetic truth (a small model built here, and the real
//! CAFM model when `CAFM_MODEL_DIR` is set) and the real CAT annotations.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cafm_camera::{ImageFrame, Rotation};
use cafm_dataset::{
    CAFM_FILES, InputFormat, Job, Outputs, RunOptions, SchemeChoice, Summary, SyntheticRow,
    SyntheticSpec, synthetic_rows, write_synthetic,
};
use cafm_fit::{FitOptions, Method};
use cafm_model::{LandmarkScheme, MorphableModel, Spread};
use common::{synth, synthetic_model, temp_dir};

/// Every option of the run given explicitly.
fn options(landmarks: &Path, out: &Path, outputs: &str) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        outputs: outputs.parse().unwrap(),
        ..RunOptions::new(landmarks)
    }
}

fn run(model: &MorphableModel, o: RunOptions) -> Summary {
    cafm_dataset::run(model, o, &mut |_| {}).unwrap()
}

/// `params.csv` as one map per row.
fn read_params(out: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(out.join("params.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            assert_eq!(rec.len(), header.len());
            header
                .iter()
                .cloned()
                .zip(rec.iter().map(String::from))
                .collect()
        })
        .collect()
}

fn f(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

/// An `.npy` file's shape and data (float64 only).
fn read_npy(path: &Path) -> (Vec<u64>, Vec<f64>) {
    let bytes = std::fs::read(path).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.order(), npyz::Order::C);
    let shape = npy.shape().to_vec();
    (shape, npy.into_vec::<f64>().unwrap())
}

fn exact_spec(rows: usize, seed: u64) -> SyntheticSpec {
    SyntheticSpec {
        rows,
        seed,
        noise_px: 0.0,
        spread: Spread::Sigma,
        ..SyntheticSpec::default()
    }
}

/// λ → 0 so the noise-free truth is the minimum of eq. 8.
fn tiny_lambda() -> FitOptions {
    FitOptions {
        lambda: Some(1e-9),
        ..FitOptions::default()
    }
}

/// Eq. 8 at the true parameters of a synthetic row: a feasible point, so a minimiser's
/// objective is at most this.
fn objective_at_truth(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    truth: &SyntheticRow,
    lambda: f64,
) -> f64 {
    let frame = ImageFrame {
        height: Some(truth.image_height),
    };
    let x = model.landmarks(scheme, &truth.alpha).unwrap();
    let data: f64 = x
        .iter()
        .zip(&truth.pixels)
        .filter_map(|(x, o)| o.map(|o| (x, o)))
        .map(|(x, o)| {
            let q = frame.to_pixel(truth.camera.project(*x));
            (q[0] - o[0]).powi(2) + (q[1] - o[1]).powi(2)
        })
        .sum();
    let prior: f64 = truth
        .alpha
        .iter()
        .zip(model.sigma())
        .map(|(a, s)| (a / s).powi(2))
        .sum();
    data + lambda * prior
}

#[test]
fn csv_run_recovers_the_synthetic_truth_in_every_output() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("truth");
    let rows = synth(&model, &scheme, exact_spec(40, 7));
    let input = dir.path().join("in.csv");
    write_synthetic(
        &input,
        InputFormat::Csv,
        &scheme,
        rows.iter().cloned().map(Ok),
    )
    .unwrap();
    let out = dir.path().join("out");
    let mut o = options(&input, &out, "params,projected,landmarks,cafm,meshes-obj");
    o.fit = tiny_lambda();
    let s = run(&model, o);
    assert_eq!((s.rows, s.fitted, s.failed), (40, 40, 0));
    assert_eq!(s.exit_code(), 0);
    assert_eq!(
        s.options.scheme, "cafm13",
        "csv picks the scheme its header names"
    );
    assert_eq!(s.height_sources.column, 40);
    let n = model.vertex_count();
    let h = 512.0;
    let frame = ImageFrame { height: Some(h) };
    // Noise-free landmarks: the fit reproduces them to rounding, so every derived output
    // matches the truth to a small multiple of the pixel scale's rounding.
    let tol = 1e-6 * h;
    let params = read_params(&out);
    let (pshape, projected) = read_npy(&out.join("projected.npy"));
    assert_eq!(pshape, [40, n as u64, 2]);
    let cafm: Vec<(Vec<u64>, Vec<f64>)> = CAFM_FILES
        .iter()
        .map(|name| read_npy(&out.join(name)))
        .collect();
    let shapes: Vec<Vec<u64>> = cafm.iter().map(|(s, _)| s.clone()).collect();
    let n64 = n as u64;
    assert_eq!(
        shapes,
        [
            vec![40],
            vec![40, 3, 3],
            vec![40, 3],
            vec![40, 3],
            vec![40, 3 * n64, 1],
            vec![40, n64, 3]
        ]
    );
    let mut lm = csv::Reader::from_path(out.join("fitted_landmarks.csv")).unwrap();
    let lm_rows: Vec<csv::StringRecord> = lm.records().map(Result::unwrap).collect();
    assert_eq!(lm_rows.len(), 40);
    for (i, (truth, p)) in rows.iter().zip(&params).enumerate() {
        assert_eq!(p["image"], truth.image);
        assert_eq!(p["status"], "ok");
        assert!(f(p, "rmse_px") < tol, "row {i}: rmse {}", p["rmse_px"]);
        assert!(
            (f(p, "scale") / truth.camera.scale - 1.0).abs() < 1e-6,
            "row {i}"
        );
        let r = truth.camera.rotation.rows();
        for (a, row) in r.iter().enumerate() {
            for (b, want) in row.iter().enumerate() {
                let got = f(p, &format!("r{a}{b}"));
                assert!((got - want).abs() < 1e-6, "row {i} r{a}{b}");
            }
        }
        assert!((f(p, "tx") - truth.camera.translation[0]).abs() < tol);
        assert!((f(p, "ty") - truth.camera.translation[1]).abs() < tol);
        // Angles and R agree with the camera crate's convention.
        let angles = cafm_camera::EulerAngles {
            pitch: f(p, "pitch"),
            yaw: f(p, "yaw"),
            roll: f(p, "roll"),
        };
        let from_angles = Rotation::from_angles(angles).rows();
        for (a, row) in from_angles.iter().enumerate() {
            for (b, want) in row.iter().enumerate() {
                assert!(
                    (f(p, &format!("r{a}{b}")) - want).abs() < 1e-9,
                    "row {i} r{a}{b}"
                );
            }
        }
        // Every vertex of the true shape, projected and flipped to pixels.
        let shape = model.shape(&truth.alpha).unwrap();
        for (v, x) in shape.vertices.iter().enumerate() {
            let px = frame.to_pixel(truth.camera.project(*x));
            let got = &projected[(i * n + v) * 2..(i * n + v) * 2 + 2];
            assert!(
                (got[0] - px[0]).abs() < tol && (got[1] - px[1]).abs() < tol,
                "row {i} v {v}"
            );
            let generated = &cafm[4].1[(i * n + v) * 3..(i * n + v) * 3 + 3];
            for c in 0..3 {
                assert!((generated[c] - x[c]).abs() < 1e-6, "row {i} v {v}");
            }
            // transformed_Shape: y-up image frame, so x, y are the projection before the flip.
            let t = &cafm[5].1[(i * n + v) * 3..(i * n + v) * 3 + 3];
            assert!((t[0] - px[0]).abs() < tol && (t[1] - (h - px[1])).abs() < tol);
        }
        let zs: Vec<f64> = (0..n).map(|v| cafm[5].1[(i * n + v) * 3 + 2]).collect();
        assert_eq!(zs.iter().copied().fold(f64::INFINITY, f64::min), 0.0);
        assert_eq!(cafm[0].1[i], f(p, "scale"));
        assert_eq!(cafm[3].1[3 * i..3 * i + 3], [f(p, "tx"), f(p, "ty"), 1.0]);
        assert_eq!(
            cafm[2].1[3 * i..3 * i + 3],
            [f(p, "pitch"), f(p, "yaw"), f(p, "roll")]
        );
        // fitted_landmarks.csv: the fitted positions equal the (noise-free) observations.
        for (j, obs) in truth.pixels.iter().enumerate() {
            let obs = obs.unwrap();
            let x: f64 = lm_rows[i][1 + 2 * j].parse().unwrap();
            let y: f64 = lm_rows[i][2 + 2 * j].parse().unwrap();
            assert!(
                (x - obs[0]).abs() < tol && (y - obs[1]).abs() < tol,
                "row {i} lm {j}"
            );
        }
        let mesh_path = out.join("meshes").join(format!("synth_{i:06}.obj"));
        let mesh = cafm_mesh::read(&mesh_path).unwrap();
        assert_eq!(mesh.positions.len(), n);
        assert_eq!(mesh.triangles, model.triangles());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = |p: &str| std::fs::metadata(out.join(p)).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            (mode("params.csv"), mode("Scaler.npy"), mode("meshes")),
            (0o644, 0o644, 0o755)
        );
    }
    // Hidden: only the lock and the one generation `current` names; nothing inside it.
    let generation = std::fs::read_link(out.join("current")).unwrap();
    let hidden = |dir: &Path| -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect()
    };
    let mut entries = hidden(&out);
    entries.sort();
    let mut expected = vec![".cafm.lock".to_string(), generation.display().to_string()];
    expected.sort();
    assert_eq!(entries, expected, "temporary files left");
    assert!(hidden(&out.join(&generation)).is_empty());
}

#[test]
fn cafm15_and_cat9_inputs_fit_and_only_ty_depends_on_the_height() {
    let model = synthetic_model();
    let dir = temp_dir("formats");
    // cafm15: the 13 cafm13 landmarks as the last 13 of 15 pairs.
    let s13 = model.scheme("cafm13").unwrap().clone();
    let rows = synth(&model, &s13, exact_spec(12, 3));
    let input = dir.path().join("CAT_00.csv");
    write_synthetic(
        &input,
        InputFormat::Cafm15,
        &s13,
        rows.iter().cloned().map(Ok),
    )
    .unwrap();
    let out = dir.path().join("out15");
    let mut o = options(&input, &out, "params");
    o.fit = tiny_lambda();
    o.image_height = Some(512.0);
    let s = run(&model, o);
    assert_eq!((s.rows, s.fitted), (12, 12));
    assert_eq!(s.options.format, "cafm15");
    assert_eq!(s.height_sources.option, 12);
    for (truth, p) in rows.iter().zip(read_params(&out)) {
        assert!((f(&p, "ty") - truth.camera.translation[1]).abs() < 1e-6 * 512.0);
    }

    // cat9: a folder of .cat files; half have a JPEG beside them giving H = 512.
    let s9 = model.scheme("cat9").unwrap().clone();
    let rows = synth(&model, &s9, exact_spec(10, 4));
    let cats = dir.path().join("cats");
    for (i, r) in rows.iter().enumerate() {
        let mut line = "9".to_string();
        for p in &r.pixels {
            let p = p.unwrap();
            line.push_str(&format!(" {:?} {:?}", p[0], p[1]));
        }
        let sub = cats.join(if i % 2 == 0 { "even" } else { "odd" });
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join(format!("{i:02}.jpg.cat")), line + " ").unwrap();
        if i % 2 == 0 {
            std::fs::write(sub.join(format!("{i:02}.jpg")), common::fake_jpeg(512, 512)).unwrap();
        }
    }
    let out = dir.path().join("out9");
    let mut o = options(&cats, &out, "params");
    o.fit = tiny_lambda();
    let s = run(&model, o);
    assert_eq!((s.rows, s.fitted), (10, 10));
    assert_eq!((s.height_sources.jpeg, s.height_sources.none), (5, 5));
    let params = read_params(&out);
    // Sorted by path: even/00, even/02, …, odd/01, odd/03, …
    let order: Vec<usize> = (0..10).step_by(2).chain((1..10).step_by(2)).collect();
    for (p, &i) in params.iter().zip(&order) {
        let truth = &rows[i];
        assert_eq!(
            p["image"],
            format!("{}/{i:02}.jpg", if i % 2 == 0 { "even" } else { "odd" })
        );
        let t = truth.camera.translation;
        // Flipping about 0 instead of H shifts only t2d's y, by exactly H.
        let want_ty = if i % 2 == 0 { t[1] } else { t[1] - 512.0 };
        assert_eq!(p["height_source"], if i % 2 == 0 { "jpeg" } else { "none" });
        assert!((f(p, "tx") - t[0]).abs() < 1e-6 * 512.0, "row {i}");
        assert!((f(p, "ty") - want_ty).abs() < 1e-6 * 512.0, "row {i}");
        assert!(
            (f(p, "scale") / truth.camera.scale - 1.0).abs() < 1e-6,
            "row {i}"
        );
    }
}

/// Puts `bad` lines in place of the good rows at the given indices of a CSV.
fn plant(input: &Path, bad: &[(usize, String)]) {
    let text = std::fs::read_to_string(input).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for (row, line) in bad {
        lines[row + 1] = line.clone();
    }
    std::fs::write(input, lines.join("\n") + "\n").unwrap();
}

#[test]
fn planted_bad_rows_fail_exactly_and_the_rest_is_fitted() {
    let model = synthetic_model();
    let scheme = model.scheme("cat9").unwrap().clone();
    let dir = temp_dir("bad");
    let rows = synth(
        &model,
        &scheme,
        SyntheticSpec {
            noise_px: 0.3,
            ..exact_spec(300, 11)
        },
    );
    let input = dir.path().join("in.csv");
    write_synthetic(
        &input,
        InputFormat::Csv,
        &scheme,
        rows.iter().cloned().map(Ok),
    )
    .unwrap();
    // Columns: image, 9 × (x, y), image_height.
    let good = |i: usize| {
        rows[i]
            .pixels
            .iter()
            .map(|p| format!("{},{}", p.unwrap()[0], p.unwrap()[1]))
            .collect::<Vec<_>>()
    };
    let mut nan = good(5);
    nan[2] = "120.5,x7".into();
    let mut inf = good(77);
    inf[0] = "inf,3".into();
    let mut few = good(150);
    for cell in few.iter_mut().skip(3) {
        *cell = ",".into();
    }
    let same = vec!["100,100".to_string(); 9];
    let bad = [
        (5, format!("r5.jpg,{},512", nan.join(","))),
        (20, "short.jpg,1,2,3".to_string()),
        (77, format!("r77.jpg,{},512", inf.join(","))),
        (150, format!("few.jpg,{},512", few.join(","))),
        (299, format!("same.jpg,{},512", same.join(","))),
    ];
    plant(&input, &bad);
    let out = dir.path().join("out");
    let mut o = options(&input, &out, "params,projected,cafm,landmarks");
    o.fit = tiny_lambda();
    let s = run(&model, o);
    assert_eq!((s.rows, s.fitted, s.failed), (300, 295, 5));
    assert_eq!(s.exit_code(), 2);
    let p = input.display();
    let failures: Vec<(u64, &str, &str)> = s
        .failures
        .iter()
        .map(|f| (f.row, f.image.as_str(), f.reason.as_str()))
        .collect();
    let want_prefix = [
        (
            5,
            "r5.jpg",
            format!("{p}:7: field 7 (mouth_y): not a number: \"x7\""),
        ),
        (
            20,
            "short.jpg",
            format!("{p}:22: expected 20 fields, found 4"),
        ),
        (
            77,
            "r77.jpg",
            format!("{p}:79: field 2 (left_eye_x): not finite: \"inf\""),
        ),
        (
            150,
            "few.jpg",
            format!("{p}:152: fit failed: too few landmarks"),
        ),
        (299, "same.jpg", format!("{p}:301: ")),
    ];
    assert_eq!(failures.len(), want_prefix.len());
    for ((row, image, reason), (wrow, wimage, wreason)) in failures.iter().zip(&want_prefix) {
        assert_eq!((row, image), (wrow, wimage));
        assert!(
            reason.starts_with(wreason.as_str()),
            "{reason:?} should start with {wreason:?}"
        );
    }
    let params = read_params(&out);
    let failed_rows: Vec<u64> = s.failures.iter().map(|f| f.row).collect();
    let (_, proj) = read_npy(&out.join("projected.npy"));
    let (_, scaler) = read_npy(&out.join("Scaler.npy"));
    let n = model.vertex_count();
    for (i, p) in params.iter().enumerate() {
        let failed = failed_rows.contains(&(i as u64));
        assert_eq!(p["status"], if failed { "failed" } else { "ok" }, "row {i}");
        assert_eq!(p["reason"].is_empty(), !failed);
        assert_eq!(p["scale"].is_empty(), failed);
        assert_eq!(scaler[i].is_nan(), failed);
        assert!(
            proj[i * n * 2..(i + 1) * n * 2]
                .iter()
                .all(|v| v.is_nan() == failed)
        );
        if !failed {
            let l_truth = objective_at_truth(&model, &scheme, &rows[i], 1e-9);
            assert!(
                f(p, "objective") <= l_truth * (1.0 + 1e-9),
                "row {i}: {}",
                p["objective"]
            );
        }
    }
}

/// Every file under `dir` (recursively) with its bytes, by relative path.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

fn without_timing(summary: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(summary).unwrap();
    v.as_object_mut().unwrap().remove("timing").unwrap();
    v
}

#[test]
fn one_and_two_threads_write_identical_bytes() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("threads");
    let spec = SyntheticSpec {
        noise_px: 1.0,
        missing_probability: 0.1,
        ..exact_spec(700, 5)
    };
    let input = dir.path().join("in.csv");
    let rows = synthetic_rows(&model, &scheme, spec).unwrap();
    write_synthetic(&input, InputFormat::Csv, &scheme, rows).unwrap();
    let mut trees = Vec::new();
    for (threads, method) in [
        (1, Method::Exact),
        (2, Method::Exact),
        (1, Method::Paper),
        (2, Method::Paper),
    ] {
        let out = dir.path().join(format!("out{threads}{method:?}"));
        let mut o = options(&input, &out, "params,projected,landmarks,cafm,meshes-ply");
        o.threads = Some(threads);
        o.fit.method = method;
        let s = run(&model, o);
        assert_eq!(s.timing.threads, threads);
        assert_eq!(s.fitted, 700);
        // Honest counts: Algorithm 1 has no convergence test; every row says so.
        let converged: Vec<String> = read_params(&out)
            .iter()
            .map(|r| r["converged"].clone())
            .collect();
        if method == Method::Paper {
            assert_eq!((s.fixed_iterations, s.not_converged), (700, 0));
            assert!(converged.iter().all(|c| c == "fixed"), "{converged:?}");
        } else {
            assert_eq!(s.fixed_iterations, 0);
            let falses = converged.iter().filter(|c| *c == "false").count() as u64;
            assert_eq!(s.not_converged, falses);
            assert!(converged.iter().all(|c| c == "true" || c == "false"));
        }
        // The generation `current` names: the outputs, without the links and the lock.
        trees.push(tree(&out.join("current")));
    }
    for pair in [(0, 1), (2, 3)] {
        let (a, b) = (&trees[pair.0], &trees[pair.1]);
        assert_eq!(a.len(), b.len());
        assert_eq!(
            a.len(),
            10 + 700,
            "8 files, summary, 700 meshes... {}",
            a.len()
        );
        for ((pa, ba), (pb, bb)) in a.iter().zip(b) {
            assert_eq!(pa, pb);
            if pa == Path::new("summary.json") {
                assert_eq!(without_timing(ba), without_timing(bb));
            } else {
                assert!(ba == bb, "{} differs between 1 and 2 threads", pa.display());
            }
        }
    }
}

#[test]
fn a_fatal_error_leaves_old_outputs_untouched() {
    let model = synthetic_model();
    let dir = temp_dir("fatal");
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("params.csv"), "old").unwrap();
    let input = common::write(dir.path(), "in.csv", "image,nonsense_x,nonsense_y\n");
    let mut o = options(&input, &out, "params");
    o.scheme = SchemeChoice::Named("cat9".into());
    let err = Job::prepare(&model, o).unwrap_err();
    assert!(
        err.to_string().contains("unknown column \"nonsense_x\""),
        "{err}"
    );
    let o = options(&dir.path().join("missing.csv"), &out, "params");
    assert!(Job::prepare(&model, o).is_err());
    assert_eq!(tree(&out), [(PathBuf::from("params.csv"), b"old".to_vec())]);
}

#[test]
fn real_model_fits_synthetic_rows_in_csv_and_cafm15() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "real_model_fits_synthetic_rows_in_csv_and_cafm15",
    ) else {
        return;
    };
    let model = MorphableModel::load(&dir).unwrap();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let tmp = temp_dir("real");
    let spec = SyntheticSpec {
        rows: 200,
        seed: 1,
        noise_px: 0.5,
        ..SyntheticSpec::default()
    };
    let rows = synth(&model, &scheme, spec);
    for format in [InputFormat::Csv, InputFormat::Cafm15] {
        let input = tmp.path().join(format!("{format}.csv"));
        write_synthetic(&input, format, &scheme, rows.iter().cloned().map(Ok)).unwrap();
        let out = tmp.path().join(format!("out-{format}"));
        let mut o = options(&input, &out, "params,cafm");
        o.image_height = Some(512.0);
        let s = run(&model, o);
        assert_eq!((s.rows, s.fitted), (200, 200), "{format}");
        assert_eq!(s.model.sha256.as_deref().map(str::len), Some(64));
        let (shape, _) = read_npy(&out.join("transformed_Shape.npy"));
        assert_eq!(shape, [200, 1256, 3]);
        let (shape, _) = read_npy(&out.join("generated_Shape.npy"));
        assert_eq!(shape, [200, 3768, 1]);
        for (truth, p) in rows.iter().zip(read_params(&out)) {
            // L(fit) ≤ L(truth): the true parameters are a feasible point of eq. 8.
            let l_truth = objective_at_truth(&model, &scheme, truth, 3000.0);
            let l_fit = f(&p, "objective");
            assert!(
                l_fit <= l_truth * (1.0 + 1e-9),
                "{}: {l_fit} > {l_truth}",
                p["image"]
            );
        }
    }
}

#[test]
fn real_cat9_annotations_fit_with_the_real_model() {
    let Some([model_dir, cat9]) = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9],
        "real_cat9_annotations_fit_with_the_real_model",
    ) else {
        return;
    };
    let model = MorphableModel::load(&model_dir).unwrap();
    let tmp = temp_dir("real-cat9");
    let out = tmp.path().join("out");
    let s = run(&model, options(&cat9, &out, "params,landmarks"));
    eprintln!(
        "real cat9: {} rows, {} fitted, RMSE mean {:?} p95 {:?}",
        s.rows, s.fitted, s.rmse_px.mean, s.rmse_px.p95
    );
    assert_eq!(s.rows, 224);
    assert_eq!(s.fitted, 224, "{:?}", s.failures.first());
    assert_eq!(s.height_sources.none, 224);
    let reader = cafm_dataset::LandmarkReader::open(
        &cat9,
        InputFormat::Cat9,
        model.scheme("cat9").unwrap(),
        None,
    )
    .unwrap();
    for (row, p) in reader.zip(read_params(&out)) {
        let row = row.unwrap();
        let pts: Vec<[f64; 2]> = row.points.unwrap().into_iter().flatten().collect();
        // The objective at f = 0, α = 0, t2d = centroid bounds any minimiser's result.
        let c = pts
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0] / 9.0, a[1] + p[1] / 9.0]);
        let spread: f64 = pts
            .iter()
            .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
            .sum();
        assert!(
            f(&p, "objective") <= spread,
            "{}: {} > {spread}",
            p["image"],
            p["objective"]
        );
        assert!(f(&p, "rmse_px") <= (spread / 9.0).sqrt());
    }
}

#[test]
fn outputs_default_is_params_and_cafm() {
    assert_eq!(RunOptions::new("x").outputs, Outputs::default());
    assert_eq!(Outputs::default().to_string(), "params,cafm");
    assert_eq!(RunOptions::new("x").fit.lambda, None);
    assert_eq!(RunOptions::new("x").out, PathBuf::from("out"));
}

/// Issue 25: `threads = 100000` (or 2³²) on a handful of rows started threads without bound.
/// The workers are capped at the rows (counted in a `cat9`-like known input or from a small
/// CSV's lines) and at a few per core; the description and `summary.json` say so. Without a
/// cap, neither changes.
#[test]
fn asked_threads_are_capped_at_the_rows_and_the_machine() {
    let model = synthetic_model();
    let scheme = model.scheme("cafm13").unwrap().clone();
    let dir = temp_dir("thread-cap");
    let input = dir.path().join("in.csv");
    let rows = synthetic_rows(&model, &scheme, exact_spec(5, 3)).unwrap();
    write_synthetic(&input, InputFormat::Csv, &scheme, rows).unwrap();
    for asked in [100_000, 4_294_967_296] {
        let out = dir.path().join(format!("out{asked}"));
        let mut o = options(&input, &out, "params");
        o.threads = Some(asked);
        let job = Job::prepare(&model, o).unwrap();
        // Five rows and a header line, estimated from the small file's lines: six at most.
        assert!(job.threads() <= 6, "{} threads", job.threads());
        assert_eq!(job.threads_asked(), Some(asked));
        let fit_line = job
            .describe()
            .into_iter()
            .find(|l| l.starts_with("fit: "))
            .unwrap();
        assert!(
            fit_line.ends_with(&format!(
                "{} threads ({asked} asked, capped at the input's rows (about 6))",
                job.threads()
            )),
            "{fit_line}"
        );
        let s = job.run(&mut |_| {}).unwrap();
        assert_eq!(s.fitted, 5);
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(json["timing"]["threads_asked"], asked);
        assert_eq!(json["timing"]["threads"], s.timing.threads);
    }
    // Two threads for five rows: no cap, no mention.
    let out = dir.path().join("out2");
    let mut o = options(&input, &out, "params");
    o.threads = Some(2);
    let job = Job::prepare(&model, o).unwrap();
    assert_eq!((job.threads(), job.threads_asked()), (2, None));
    assert!(job.describe().iter().any(|l| l.ends_with(", 2 threads")));
    job.run(&mut |_| {}).unwrap();
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(json["timing"].get("threads_asked").is_none(), "{json}");
}
