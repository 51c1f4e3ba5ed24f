//! `--group-by COLUMN`: one shape per group of rows (`Fitter::fit_group` inside a run).
//!
//! The synthetic input: several shapes drawn from the demo model's prior (σ is the data's
//! spread, so λ = 1 is the matching value for 1 px noise), each seen at five yaws (±40°),
//! projected (eq. 3), 1 px noise, rows shuffled so that a group's rows are not adjacent, and
//! the group column in the middle of the header.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cafm_camera::{EulerAngles, ImageFrame, Rotation, WeakPerspective};
use cafm_dataset::{DatasetError, GROUP_COLUMN, GroupProblem, RunOption, RunOptions, Summary};
use cafm_model::MorphableModel;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const YAWS: [f64; 5] = [-40.0, -20.0, 0.0, 20.0, 40.0];
const H: f64 = 480.0;

fn demo_model() -> MorphableModel {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/demo");
    MorphableModel::load(&root.join("model.cafm")).unwrap()
}

/// One synthetic row: image name, its group, the true α, pixel landmarks.
struct Row {
    image: String,
    subject: String,
    alpha: Vec<f64>,
    pixels: Vec<Option<[f64; 2]>>,
}

/// `shapes` shapes × 5 yaws; with `singletons`, every row is its own subject.
fn rows(model: &MorphableModel, shapes: usize, seed: u64, singletons: bool) -> Vec<Row> {
    let scheme = model.scheme("cat9").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mean = model.landmarks(scheme, &[]).unwrap();
    let extent = mean
        .iter()
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(1e-9, f64::max);
    let mut out = Vec::new();
    for s in 0..shapes {
        let alpha: Vec<f64> = model
            .sigma()
            .iter()
            .map(|sd| {
                let z: f64 = StandardNormal.sample(&mut rng);
                sd * z
            })
            .collect();
        let points = model.landmarks(scheme, &alpha).unwrap();
        for (v, &yaw) in YAWS.iter().enumerate() {
            let camera = WeakPerspective {
                scale: rng.random_range(120.0..160.0) / extent,
                rotation: Rotation::from_angles(EulerAngles {
                    pitch: rng.random_range(-10.0..10.0),
                    yaw,
                    roll: rng.random_range(-10.0..10.0),
                }),
                translation: [
                    rng.random_range(200.0..280.0),
                    rng.random_range(200.0..280.0),
                ],
            };
            let frame = ImageFrame { height: Some(H) };
            let pixels = points
                .iter()
                .map(|&p| {
                    let px = frame.to_pixel(camera.project(p));
                    let nx: f64 = StandardNormal.sample(&mut rng);
                    let ny: f64 = StandardNormal.sample(&mut rng);
                    Some([px[0] + nx, px[1] + ny])
                })
                .collect();
            out.push(Row {
                image: format!("cat{s:02}_view{v}.jpg"),
                subject: if singletons {
                    format!("s{s}v{v}")
                } else {
                    format!("cat {s}")
                },
                alpha: alpha.clone(),
                pixels,
            });
        }
    }
    out.shuffle(&mut rng);
    out
}

/// Writes `rows` as the project's csv; with `group`, the subject column goes after the
/// third landmark's columns (so positions after it shift).
fn write_csv(model: &MorphableModel, rows: &[Row], path: &Path, group: bool) {
    let scheme = model.scheme("cat9").unwrap();
    let cols = cafm_dataset::csv_landmark_columns(scheme);
    let mut header = vec!["image".to_string()];
    let mut text = String::new();
    for (i, c) in cols.iter().enumerate() {
        if group && i == 6 {
            header.push("subject".into());
        }
        header.push(c.clone());
    }
    header.push("image_height".into());
    text.push_str(&header.join(","));
    text.push('\n');
    for r in rows {
        let mut cells = vec![r.image.clone()];
        for (i, p) in r.pixels.iter().flat_map(|p| p.unwrap()).enumerate() {
            if group && i == 6 {
                cells.push(r.subject.clone());
            }
            cells.push(format!("{p:?}"));
        }
        cells.push(format!("{H:?}"));
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn options(landmarks: &Path, out: &Path, outputs: &str, group: Option<&str>) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        outputs: outputs.parse().unwrap(),
        threads: Some(1),
        group_by: group.map(str::to_string),
        ..RunOptions::new(landmarks)
    }
}

fn run(model: &MorphableModel, o: RunOptions) -> Summary {
    cafm_dataset::run(model, o, &mut |_| {}).unwrap()
}

/// params.csv as (header, rows of cells).
fn params(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(out.join("params.csv")).unwrap();
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    let head = split(lines.next().unwrap());
    (head, lines.map(split).collect())
}

fn alphas(head: &[String], row: &[String]) -> Vec<f64> {
    head.iter()
        .zip(row)
        .filter(|(h, _)| h.starts_with("alpha_"))
        .map(|(_, v)| v.parse().unwrap())
        .collect()
}

/// RMS distance over all vertices between S(a) and S(b), model frame.
fn shape_error(model: &MorphableModel, a: &[f64], b: &[f64]) -> f64 {
    let sa = model.shape(a).unwrap().vertices;
    let sb = model.shape(b).unwrap().vertices;
    let s: f64 = sa
        .iter()
        .zip(&sb)
        .map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>())
        .sum();
    (s / sa.len() as f64).sqrt()
}

fn temp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// Mean shape error of a run's rows against the truth, by image name.
fn mean_error(model: &MorphableModel, out: &Path, truth: &HashMap<String, Vec<f64>>) -> f64 {
    let (head, rows) = params(out);
    let errs: Vec<f64> = rows
        .iter()
        .map(|r| {
            assert_eq!(r[1], "ok", "{r:?}");
            shape_error(model, &alphas(&head, r), &truth[&r[0]])
        })
        .collect();
    errs.iter().sum::<f64>() / errs.len() as f64
}

#[test]
fn one_shape_per_group_beats_per_row_fits() {
    let model = demo_model();
    let dir = temp();
    let rows = rows(&model, 8, 11, false);
    let truth: HashMap<String, Vec<f64>> = rows
        .iter()
        .map(|r| (r.image.clone(), r.alpha.clone()))
        .collect();
    let grouped = dir.path().join("grouped.csv");
    let plain = dir.path().join("plain.csv");
    write_csv(&model, &rows, &grouped, true);
    write_csv(&model, &rows, &plain, false);
    let (og, op) = (dir.path().join("g"), dir.path().join("p"));
    let sg = run(&model, options(&grouped, &og, "params", Some("subject")));
    let sp = run(&model, options(&plain, &op, "params", None));
    assert_eq!((sg.failed, sp.failed), (0, 0));
    assert_eq!(sg.groups, Some(8));
    assert_eq!(sp.groups, None);
    assert_eq!(sg.options.group_by.as_deref(), Some("subject"));
    let (eg, ep) = (
        mean_error(&model, &og, &truth),
        mean_error(&model, &op, &truth),
    );
    println!(
        "shape error: grouped {eg:.4}, per row {ep:.4}, ratio {:.3}",
        eg / ep
    );
    // Measured 0.82 here (demo model, 9 points, 20 components); the library's test on the
    // released model checks the 0.6×.
    assert!(eg < ep, "grouped {eg} vs per row {ep}");
    // Input order kept, one row per image, α equal within a group, the group named last.
    let (head, prow) = params(&og);
    assert_eq!(head.last().unwrap(), GROUP_COLUMN);
    let images: Vec<&str> = prow.iter().map(|r| r[0].as_str()).collect();
    let want: Vec<&str> = rows.iter().map(|r| r.image.as_str()).collect();
    assert_eq!(images, want);
    let mut by_group: HashMap<&str, Vec<f64>> = HashMap::new();
    for r in &prow {
        let a = alphas(&head, r);
        let first = by_group
            .entry(r.last().unwrap())
            .or_insert_with(|| a.clone());
        assert_eq!(*first, a, "α differs within group {}", r.last().unwrap());
    }
    assert_eq!(by_group.len(), 8);
}

/// Every output file's bytes, summary.json without its machine-dependent timing.
/// With `compare_plain`, summary.json keeps only what a plain run also has, and params.csv
/// of a grouped run (`grouped`) loses its last column.
fn outputs(out: &Path, compare_plain: bool, grouped: bool) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut names: Vec<String> = std::fs::read_dir(out.join("current"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for name in names {
        let path = out.join("current").join(&name);
        if path.is_dir() {
            let mut inner: Vec<PathBuf> = std::fs::read_dir(&path)
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            inner.sort();
            for p in inner {
                files.push((
                    format!("{name}/{:?}", p.file_name().unwrap()),
                    std::fs::read(p).unwrap(),
                ));
            }
            continue;
        }
        let mut bytes = std::fs::read(&path).unwrap();
        if name == "summary.json" {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            let o = v.as_object_mut().unwrap();
            o.remove("timing");
            if compare_plain {
                o.remove("groups");
                o["options"].as_object_mut().unwrap().remove("group_by");
                o["options"].as_object_mut().unwrap().remove("landmarks");
                o.remove("expected_output");
            }
            bytes = serde_json::to_vec(&v).unwrap();
        }
        if name == "params.csv" && grouped {
            let text = String::from_utf8(bytes).unwrap();
            bytes = text
                .lines()
                .map(|l| format!("{}\n", &l[..l.rfind(',').unwrap()]))
                .collect::<String>()
                .into_bytes();
        }
        files.push((name, bytes));
    }
    files
}

#[test]
fn a_group_of_one_is_the_plain_fit_bit_for_bit() {
    let model = demo_model();
    let dir = temp();
    let rows = rows(&model, 4, 5, true);
    let grouped = dir.path().join("grouped.csv");
    let plain = dir.path().join("plain.csv");
    write_csv(&model, &rows, &grouped, true);
    write_csv(&model, &rows, &plain, false);
    let list = "params,landmarks,projected,cafm,meshes-ply";
    let (og, op) = (dir.path().join("g"), dir.path().join("p"));
    let sg = run(&model, options(&grouped, &og, list, Some("subject")));
    run(&model, options(&plain, &op, list, None));
    assert_eq!(sg.groups, Some(20));
    let (g, p) = (outputs(&og, true, true), outputs(&op, true, false));
    assert_eq!(g.len(), p.len());
    for ((ng, bg), (np, bp)) in g.iter().zip(&p) {
        assert_eq!(ng, np);
        assert!(
            bg == bp,
            "{ng} differs between a run of groups of one and a plain run"
        );
    }
}

#[test]
fn one_and_three_threads_write_the_same_bytes() {
    let model = demo_model();
    let dir = temp();
    let rows = rows(&model, 6, 7, false);
    let grouped = dir.path().join("grouped.csv");
    write_csv(&model, &rows, &grouped, true);
    let list = "params,landmarks,cafm";
    let (o1, o3) = (dir.path().join("one"), dir.path().join("three"));
    run(&model, options(&grouped, &o1, list, Some("subject")));
    let mut three = options(&grouped, &o3, list, Some("subject"));
    three.threads = Some(3);
    run(&model, three);
    let strip = |mut v: Vec<(String, Vec<u8>)>| {
        for (n, b) in &mut v {
            if n == "summary.json" {
                let mut j: serde_json::Value = serde_json::from_slice(b).unwrap();
                j.as_object_mut().unwrap().remove("expected_output");
                j["options"].as_object_mut().unwrap().remove("landmarks");
                *b = serde_json::to_vec(&j).unwrap();
            }
        }
        v
    };
    assert_eq!(
        strip(outputs(&o1, false, false)),
        strip(outputs(&o3, false, false))
    );
}

#[test]
fn failed_rows_inside_a_group_fail_alone_and_the_rest_is_fitted_together() {
    let model = demo_model();
    let dir = temp();
    let rows = rows(&model, 2, 3, false);
    let path = dir.path().join("grouped.csv");
    write_csv(&model, &rows, &path, true);
    // Line 2 (the first row): a bad number after the group column (file column 9, the
    // stripped reader's 8); line 3: too few landmarks (three of nine left).
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    cells[8] = "abc".into();
    lines[1] = cells.join(",");
    let mut cells: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    for c in cells.iter_mut().skip(8).take(12) {
        c.clear();
    }
    lines[2] = cells.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let s = run(&model, options(&path, &out, "params", Some("subject")));
    assert_eq!(s.failed, 2, "{:?}", s.failures);
    assert!(
        s.failures[0].reason.contains(":2: field 9 ("),
        "{}",
        s.failures[0].reason
    );
    assert!(
        s.failures[1].reason.contains(":3:"),
        "{}",
        s.failures[1].reason
    );
    assert!(
        s.failures[1].reason.contains("too few landmarks"),
        "{}",
        s.failures[1].reason
    );
    let (head, prow) = params(&out);
    let mut by_group: HashMap<&str, Vec<Vec<f64>>> = HashMap::new();
    for r in prow.iter().filter(|r| r[1] == "ok") {
        by_group
            .entry(r.last().unwrap())
            .or_default()
            .push(alphas(&head, r));
    }
    for (g, a) in &by_group {
        assert!(a.windows(2).all(|w| w[0] == w[1]), "group {g}");
    }
    assert_eq!(prow.iter().filter(|r| r[1] == "ok").count(), 8);
}

#[test]
fn bad_group_options_are_refused_before_anything_is_written() {
    let model = demo_model();
    let dir = temp();
    let rows = rows(&model, 1, 1, false);
    let path = dir.path().join("grouped.csv");
    write_csv(&model, &rows, &path, true);
    let out = dir.path().join("out");
    let err = |o: RunOptions| cafm_dataset::run(&model, o, &mut |_| {}).unwrap_err();
    let e = err(options(&path, &out, "params", Some("cat_id")));
    let msg = e.to_string();
    assert!(
        matches!(
            &e,
            DatasetError::Group {
                problem: GroupProblem::NoSuchColumn { .. },
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("grouped.csv") && msg.contains("cat_id"),
        "{msg}"
    );
    assert!(
        msg.contains("image, left_eye_x") && msg.contains("subject"),
        "{msg}"
    );
    let problem = |o: RunOptions| match err(o) {
        DatasetError::Group { problem, .. } => problem,
        other => panic!("{other:?}"),
    };
    let mut o = options(&path, &out, "params", Some("subject"));
    o.fit.loss = cafm_fit::Loss::CAUCHY;
    let p = problem(o);
    assert_eq!(p, GroupProblem::NeedsSquaredLoss);
    assert_eq!(p.options(), [RunOption::GroupBy, RunOption::Loss]);
    assert!(p.to_string().contains("squared loss"));
    let mut o = options(&path, &out, "params", Some("subject"));
    o.fit.method = cafm_fit::Method::Paper;
    assert_eq!(problem(o), GroupProblem::NeedsExact);
    let mut o = options(&path, &out, "params", Some("subject"));
    o.format = Some(cafm_dataset::InputFormat::Cafm15);
    let p = problem(o);
    assert!(matches!(p, GroupProblem::NotCsv { .. }), "{p:?}");
    assert!(p.to_string().contains("csv input"));
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none());
}
