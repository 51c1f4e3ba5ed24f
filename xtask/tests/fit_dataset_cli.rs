//! `cargo xtask fit-dataset` end to end: the built binary on files written here.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use cafm::dataset::{InputFormat, SyntheticSpec, synthetic_rows, write_synthetic};
use cafm::model::{Landmark, LandmarkScheme, MorphableModel, Provenance, Spread};

const XTASK: &str = env!("CARGO_BIN_EXE_xtask");

/// A fresh folder under the system temp dir (removed by [`Tmp`]'s drop).
struct Tmp(PathBuf);

impl Tmp {
    fn new(tag: &str) -> Self {
        static COUNT: AtomicUsize = AtomicUsize::new(0);
        let n = COUNT.fetch_add(1, Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!("cafm-cli-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A child process that is killed and reaped when dropped, so a failed assertion (which
/// unwinds past the test's own `kill`) never leaves a multi-gigabyte writer running.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        // Both fail only when the child has already been reaped: nothing is left to stop.
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A small model (a bumpy 9 × 7 grid, 3 components) with a 9-landmark scheme `cat9`.
fn small_model() -> MorphableModel {
    let (nu, nv) = (9usize, 7usize);
    let mut mean = Vec::new();
    for i in 0..nv {
        for j in 0..nu {
            let u = j as f64 / 4.0 - 1.0;
            let v = i as f64 / 3.0 - 1.0;
            mean.push([
                1.2 * u,
                v + 0.1 * u * u,
                0.8 - 0.35 * (u * u + v * v) + 0.1 * u * v,
            ]);
        }
    }
    let n = mean.len();
    let mut basis = Vec::new();
    for k in 0..3 {
        for p in &mean {
            let w = ((k + 1) as f64 * p[0] + p[1]).sin();
            basis.extend([0.1 * w, 0.05 * w * p[1], 0.1 * p[0] * w]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..nv - 1 {
        for j in 0..nu - 1 {
            let v = |a: usize, b: usize| (a * nu + b) as u32;
            triangles.push([v(i, j), v(i, j + 1), v(i + 1, j + 1)]);
            triangles.push([v(i, j), v(i + 1, j + 1), v(i + 1, j)]);
        }
    }
    let provenance = Provenance {
        description: "CLI test model".into(),
        path: None,
        sha256: None,
    };
    let mut model =
        MorphableModel::new(mean, basis, vec![1.0, 0.7, 0.5], triangles, provenance).unwrap();
    let picks = [
        (4, 2),
        (4, 6),
        (1, 4),
        (6, 0),
        (6, 1),
        (5, 3),
        (5, 5),
        (6, 7),
        (6, 8),
    ];
    let scheme = LandmarkScheme {
        name: "cat9".into(),
        landmarks: picks
            .iter()
            .enumerate()
            .map(|(k, &(i, j))| Landmark {
                name: format!("q{k}"),
                weights: vec![((i * nu + j) as u32, 1.0)],
            })
            .collect(),
    };
    assert_eq!(n, 63);
    model.add_scheme(scheme).unwrap();
    model
}

/// Writes the small model and `rows` synthetic CSV rows; returns (model file, CSV).
fn inputs(dir: &Path, rows: usize) -> (PathBuf, PathBuf) {
    let model = small_model();
    let model_path = dir.join("model.cafm");
    model.write_model_file(&model_path).unwrap();
    let scheme = model.scheme("cat9").unwrap().clone();
    let spec = SyntheticSpec {
        rows,
        seed: 9,
        spread: Spread::Sigma,
        ..SyntheticSpec::default()
    };
    let csv = dir.join("landmarks.csv");
    write_synthetic(
        &csv,
        InputFormat::Csv,
        &scheme,
        synthetic_rows(&model, &scheme, spec).unwrap(),
    )
    .unwrap();
    (model_path, csv)
}

fn xtask(args: &[&str]) -> Output {
    Command::new(XTASK)
        .arg("fit-dataset")
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Shape of a `.npy` file, checking magic, dtype and that the data length matches.
fn npy_shape(path: &Path) -> Vec<usize> {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "{}", path.display());
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
    assert!(header.contains("'descr': '<f8'") && header.contains("'fortran_order': False"));
    let start = header.find("'shape': (").unwrap() + 10;
    let end = start + header[start..].find(')').unwrap();
    let shape: Vec<usize> = header[start..end]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(bytes.len(), 10 + len + 8 * shape.iter().product::<usize>());
    shape
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn fits_a_csv_with_every_output() {
    let tmp = Tmp::new("all");
    let (model, csv) = inputs(&tmp.0, 50);
    let out = tmp.0.join("out");
    let o = xtask(&[
        "--model",
        s(&model),
        "--landmarks",
        s(&csv),
        "--out",
        s(&out),
        "--threads",
        "2",
        "--outputs",
        "params,projected,landmarks,cafm,meshes-glb",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("format csv, detected"), "{stderr}");
    assert!(stderr.contains("scheme: cat9"), "{stderr}");
    assert!(stderr.contains("image_height column"), "{stderr}");
    assert_eq!(npy_shape(&out.join("projected.npy")), [50, 63, 2]);
    assert_eq!(npy_shape(&out.join("Scaler.npy")), [50]);
    assert_eq!(npy_shape(&out.join("Rotation.npy")), [50, 3, 3]);
    assert_eq!(npy_shape(&out.join("Angles.npy")), [50, 3]);
    assert_eq!(npy_shape(&out.join("Translation.npy")), [50, 3]);
    assert_eq!(npy_shape(&out.join("generated_Shape.npy")), [50, 189, 1]);
    assert_eq!(npy_shape(&out.join("transformed_Shape.npy")), [50, 63, 3]);
    let params = std::fs::read_to_string(out.join("params.csv")).unwrap();
    assert_eq!(params.lines().count(), 51);
    assert!(
        params
            .lines()
            .next()
            .unwrap()
            .ends_with(",alpha_0,alpha_1,alpha_2")
    );
    let landmarks = std::fs::read_to_string(out.join("fitted_landmarks.csv")).unwrap();
    assert!(landmarks.starts_with("image,q0_x,q0_y,"));
    assert_eq!(landmarks.lines().count(), 51);
    let meshes = std::fs::read_dir(out.join("meshes")).unwrap().count();
    assert_eq!(meshes, 50);
    let sum = summary(&out);
    assert_eq!(
        (sum["rows"].as_u64(), sum["fitted"].as_u64()),
        (Some(50), Some(50))
    );
    assert_eq!(sum["options"]["method"], "exact");
    // A model made with `MorphableModel::new` has σ = the data's spread, so λ defaults to
    // σ_noise² for 1 px noise rather than the paper's 3000 (tuned to the release's σ).
    assert_eq!(sum["options"]["lambda"], cafm::fit::DATA_SPREAD_LAMBDA);
    assert_eq!(sum["timing"]["threads"], 2);
}

#[test]
fn exit_codes_are_0_2_and_1() {
    let tmp = Tmp::new("codes");
    let (model, csv) = inputs(&tmp.0, 30);
    // Row 10 gets a non-number: exit 2, the rest fitted.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[11].split(',').map(String::from).collect();
    fields[1] = "oops".into();
    lines[11] = fields.join(",");
    let bad = tmp.0.join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let out = tmp.0.join("out2");
    let o = xtask(&[
        "--model",
        s(&model),
        "--landmarks",
        s(&bad),
        "--out",
        s(&out),
        "--outputs",
        "params",
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let sum = summary(&out);
    assert_eq!(sum["failed"], 1);
    assert_eq!(sum["failures"][0]["row"], 10);
    assert_eq!(sum["failures"][0]["line"], 12);
    let reason = sum["failures"][0]["reason"].as_str().unwrap();
    assert!(
        reason.contains("bad.csv:12: field 2 (q0_x): not a number: \"oops\""),
        "{reason}"
    );

    // Unreadable model: exit 1, nothing written.
    let out1 = tmp.0.join("out1");
    let o = xtask(&[
        "--model",
        s(&tmp.0.join("nope.cafm")),
        "--landmarks",
        s(&csv),
        "--out",
        s(&out1),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.cafm"));
    assert!(!out1.exists());
    // Unreadable landmarks: exit 1, nothing written.
    let o = xtask(&[
        "--model",
        s(&model),
        "--landmarks",
        s(&tmp.0.join("nope.csv")),
        "--out",
        s(&out1),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.csv"));
    assert!(!out1.exists());
}

#[test]
fn help_documents_the_exit_status() {
    let o = xtask(&["--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("Exit status: 0 if every row was fitted, 2 if some rows failed"),
        "{help}"
    );
    assert!(help.contains("--image-height"));
}

#[test]
fn without_arguments_it_uses_the_demo_or_says_why_not() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/demo");
    let tmp = Tmp::new("demo");
    let o = Command::new(XTASK)
        .arg("fit-dataset")
        .current_dir(&tmp.0)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    if demo.join("model.cafm").exists() && demo.join("landmarks.csv").exists() {
        assert!(matches!(o.status.code(), Some(0 | 2)), "{stderr}");
        assert!(stderr.contains("demo model"), "{stderr}");
        assert!(stderr.contains("writing to out/"), "{stderr}");
        assert!(tmp.0.join("out/params.csv").exists());
    } else {
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr.contains("no --model given"), "{stderr}");
    }
}

#[test]
fn one_and_two_threads_write_identical_files() {
    let tmp = Tmp::new("threads");
    let (model, csv) = inputs(&tmp.0, 500);
    let mut outs = Vec::new();
    for t in ["1", "2"] {
        let out = tmp.0.join(format!("out{t}"));
        let o = xtask(&[
            "--model",
            s(&model),
            "--landmarks",
            s(&csv),
            "--out",
            s(&out),
            "--threads",
            t,
            "--outputs",
            "params,projected,cafm,landmarks",
        ]);
        assert_eq!(o.status.code(), Some(0));
        outs.push(out);
    }
    for name in [
        "params.csv",
        "projected.npy",
        "fitted_landmarks.csv",
        "Scaler.npy",
        "transformed_Shape.npy",
        "generated_Shape.npy",
    ] {
        assert!(
            std::fs::read(outs[0].join(name)).unwrap()
                == std::fs::read(outs[1].join(name)).unwrap(),
            "{name}"
        );
    }
    let strip = |out: &Path| {
        let mut v = summary(out);
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(strip(&outs[0]), strip(&outs[1]));
}

#[test]
fn a_killed_run_leaves_the_old_outputs_and_no_partial_file() {
    let tmp = Tmp::new("kill");
    let (model, csv) = inputs(&tmp.0, 400_000);
    let out = tmp.0.join("out");
    std::fs::create_dir_all(out.join("meshes")).unwrap();
    std::fs::write(out.join("params.csv"), "old params").unwrap();
    std::fs::write(out.join("summary.json"), "old summary").unwrap();
    std::fs::write(out.join("meshes/old.obj"), "old mesh").unwrap();
    let mut child = Reaped(
        Command::new(XTASK)
            .args([
                "fit-dataset",
                "--model",
                s(&model),
                "--landmarks",
                s(&csv),
                "--out",
                s(&out),
            ])
            .args([
                "--threads",
                "1",
                "--outputs",
                "params,projected,cafm,meshes-obj",
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // Wait until the run is writing (its temporary files exist), then a little longer.
    let start = Instant::now();
    let writing = || {
        std::fs::read_dir(&out).unwrap().any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".partial")
        })
    };
    while !writing() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run never started writing"
        );
        assert!(
            child.0.try_wait().unwrap().is_none(),
            "the run ended before it was killed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        child.0.try_wait().unwrap().is_none(),
        "the run ended before it was killed"
    );
    child.0.kill().unwrap();
    child.0.wait().unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("params.csv")).unwrap(),
        "old params"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "old summary"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("meshes/old.obj")).unwrap(),
        "old mesh"
    );
    assert_eq!(std::fs::read_dir(out.join("meshes")).unwrap().count(), 1);
    let mut finals: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    finals.sort();
    assert_eq!(
        finals,
        ["meshes", "params.csv", "summary.json"],
        "only the old outputs have final names"
    );
}

#[test]
fn real_model_on_the_real_cat_annotations() {
    let Some([model, cat9]) = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9],
        "real_model_on_the_real_cat_annotations",
    ) else {
        return;
    };
    let tmp = Tmp::new("real");
    let out = tmp.0.join("out");
    let o = xtask(&[
        "--model",
        model.to_str().unwrap(),
        "--landmarks",
        cat9.to_str().unwrap(),
        "--out",
        s(&out),
        "--outputs",
        "params,cafm,landmarks",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("format cat9, detected") && stderr.contains("scheme: cat9"),
        "{stderr}"
    );
    assert!(stderr.contains("y flipped about 0"), "{stderr}");
    assert_eq!(
        npy_shape(&out.join("transformed_Shape.npy")),
        [224, 1256, 3]
    );
    assert_eq!(npy_shape(&out.join("generated_Shape.npy")), [224, 3768, 1]);
    let sum = summary(&out);
    assert_eq!(sum["fitted"], 224);
    assert_eq!(sum["height_sources"]["none"], 224);
    assert_eq!(sum["model"]["sha256"].as_str().map(str::len), Some(64));
}
