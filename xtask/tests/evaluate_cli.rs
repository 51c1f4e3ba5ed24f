//! `cargo xtask evaluate` and `calibrate-scheme` end to end on the demo model and
//! landmarks: outputs, exit codes, and bad input that writes nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const DEMO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/demo");

fn demo(file: &str) -> String {
    Path::new(DEMO).join(file).to_str().unwrap().to_string()
}

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The first `n` data rows of the demo landmarks, with `edit` applied to each line.
fn landmarks(dir: &Path, n: usize, edit: impl Fn(usize, &str) -> String) -> PathBuf {
    let all = std::fs::read_to_string(demo("landmarks.csv")).unwrap();
    let mut lines = all.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for (i, l) in lines.take(n).enumerate() {
        out += &edit(i, l);
        out += "\n";
    }
    let p = dir.join("l.csv");
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn evaluate_writes_the_report_and_flags() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("lolo.json");
    let flags = dir.path().join("flags.csv");
    let o = xtask(&[
        "evaluate",
        "--model",
        &demo("model.cafm"),
        "--landmarks",
        &demo("landmarks.csv"),
        "--json",
        json.to_str().unwrap(),
        "--flag",
        "3",
        "--flag-out",
        flags.to_str().unwrap(),
    ]);
    let (out, err) = (text(&o.stdout), text(&o.stderr));
    // Two demo rows miss an eye (no inter-ocular distance): reported, exit status 2.
    assert_eq!(o.status.code(), Some(2), "{out}{err}");
    assert!(
        out.contains("(98 evaluated)") && out.contains("not evaluated: 2 rows"),
        "{out}"
    );
    assert!(
        out.contains("overall") && out.contains("left_eye–right_eye"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "rows",
        "landmarks",
        "normaliser",
        "mean",
        "median",
        "p90",
        "per_landmark",
        "per_row",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["rows"], 100);
    assert_eq!(v["per_row"].as_array().unwrap().len(), 100);
    assert!(v["per_landmark"]["mouth"]["count"].as_u64().unwrap() > 90);
    let csv = std::fs::read_to_string(&flags).unwrap();
    assert!(
        csv.starts_with("image,landmark,error,predicted_x,predicted_y\n"),
        "{csv}"
    );
    // --flag also writes the label-swap check beside the flags (header only when no row fits
    // far better swapped).
    let swaps = std::fs::read_to_string(dir.path().join("swaps.csv")).unwrap();
    assert!(
        swaps.starts_with("image,line,swap,objective,swapped_objective,rmse,swapped_rmse\n"),
        "{swaps}"
    );
    // No temporary file is left behind.
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["flags.csv", "lolo.json", "swaps.csv"]);
}

#[test]
fn bad_normaliser_is_an_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("lolo.json");
    std::fs::write(&json, "previous").unwrap();
    let o = xtask(&[
        "evaluate",
        "--model",
        &demo("model.cafm"),
        "--landmarks",
        &demo("landmarks.csv"),
        "--normalise",
        "nose,left_eye",
        "--json",
        json.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("\"nose\"") && err.contains("cat9"), "{err}");
    assert_eq!(std::fs::read_to_string(&json).unwrap(), "previous");
}

#[test]
fn rows_with_too_few_points_are_reported_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    // Row 0 keeps its first 4 landmarks only (image, 9 x,y pairs, image_height).
    let l = landmarks(dir.path(), 10, |i, line| {
        if i != 0 {
            return line.to_string();
        }
        let f: Vec<&str> = line.split(',').collect();
        let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
        for cell in &mut g[1 + 8..1 + 18] {
            cell.clear();
        }
        g.join(",")
    });
    let json = dir.path().join("r.json");
    let o = xtask(&[
        "evaluate",
        "--model",
        &demo("model.cafm"),
        "--landmarks",
        l.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    let (out, err) = (text(&o.stdout), text(&o.stderr));
    assert_eq!(o.status.code(), Some(2), "{out}{err}");
    assert!(out.contains("(9 evaluated)"), "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let reason = v["per_row"][0]["reason"].as_str().unwrap();
    assert!(reason.contains("too few landmarks"), "{reason}");
    assert_eq!(v["rows"], 10);
}

#[test]
fn calibrate_scheme_writes_a_scheme_that_evaluate_reads() {
    let dir = tempfile::tempdir().unwrap();
    let l = landmarks(dir.path(), 60, |_, line| line.to_string());
    let out = dir.path().join("cal.json");
    let o = xtask(&[
        "calibrate-scheme",
        "--model",
        &demo("model.cafm"),
        "--landmarks",
        l.to_str().unwrap(),
        "--scheme",
        "cat9",
        "--max-sweeps",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["calibration"]["rows"], 60);
    assert_eq!(v["calibration"]["training_set"], "l.csv");
    let before = v["calibration"]["lolo_before"]["mean"].as_f64().unwrap();
    let after = v["calibration"]["lolo_after"]["mean"].as_f64().unwrap();
    assert!(after <= before, "{after} > {before}");
    let o = xtask(&[
        "evaluate",
        "--model",
        &demo("model.cafm"),
        "--landmarks",
        l.to_str().unwrap(),
        "--scheme",
        out.to_str().unwrap(),
    ]);
    let text_out = text(&o.stdout);
    assert!(
        matches!(o.status.code(), Some(0 | 2)),
        "{text_out}{}",
        text(&o.stderr)
    );
    let overall = text_out.lines().find(|l| l.starts_with("overall")).unwrap();
    let mean: f64 = overall.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!((mean - after).abs() < 1e-4, "{mean} vs {after}");

    // A bad option fails before anything is written; the previous file stays.
    let before_text = std::fs::read_to_string(&out).unwrap();
    let o = xtask(&[
        "calibrate-scheme",
        "--model",
        &demo("model.cafm"),
        "--landmarks",
        l.to_str().unwrap(),
        "--max-move=-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("move limit"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), before_text);
}
