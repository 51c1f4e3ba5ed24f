//! `cargo xtask fit-dataset --group-by COLUMN` end to end: the README's commands on the demo
//! model and landmarks, and the refusals.

use std::path::{Path, PathBuf};
use std::process::Command;

const XTASK: &str = env!("CARGO_BIN_EXE_xtask");

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/demo")
}

/// The demo landmarks with a `cat` column naming made-up groups of five rows (the README's
/// awk line).
fn grouped_csv(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(demo().join("landmarks.csv")).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            out.push_str(&format!("{line},cat\n"));
        } else {
            out.push_str(&format!("{line},cat{}\n", (i - 1) / 5));
        }
    }
    let path = dir.join("grouped.csv");
    std::fs::write(&path, out).unwrap();
    path
}

fn fit(dir: &Path, landmarks: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(XTASK)
        .arg("fit-dataset")
        .arg("--model")
        .arg(demo().join("model.cafm"))
        .arg("--landmarks")
        .arg(landmarks)
        .arg("--out")
        .arg(dir.join("out"))
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn group_by_fits_one_shape_per_group_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let csv = grouped_csv(dir.path());
    let o = fit(dir.path(), &csv, &["--group-by", "cat", "--threads", "2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("grouped by column \"cat\": 100 rows in 20 groups"),
        "{err}"
    );
    assert!(err.contains("100 rows in 20 groups: 100 fitted"), "{err}");
    let params = std::fs::read_to_string(dir.path().join("out/params.csv")).unwrap();
    let mut lines = params.lines();
    assert!(lines.next().unwrap().ends_with(",group"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 100);
    for five in rows.chunks(5) {
        let alpha0: Vec<&str> = five.iter().map(|r| r[24]).collect();
        assert!(alpha0.iter().all(|a| *a == alpha0[0]), "{alpha0:?}");
        assert!(five.iter().all(|r| r.last() == five[0].last()));
    }
}

#[test]
fn group_by_refuses_a_missing_column_and_other_formats_with_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let csv = grouped_csv(dir.path());
    let o = fit(dir.path(), &csv, &["--group-by", "subject"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("grouped.csv") && err.contains("no such column; the header has: image,"),
        "{err}"
    );
    // The library names no flag; the command line adds the ones the error is about.
    assert!(err.contains("error: --group-by: "), "{err}");
    let o = fit(dir.path(), &csv, &["--group-by", "cat", "--loss", "cauchy"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("error: --group-by, --loss: ") && err.contains("squared loss"),
        "{err}"
    );
    assert!(!dir.path().join("out/params.csv").exists());
}

/// Without --group-by the description says how the reader took the first line.
#[test]
fn describe_says_what_the_reader_decided_about_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let o = fit(dir.path(), &demo().join("landmarks.csv"), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("\nfirst line: a header\n"), "{err}");
}
