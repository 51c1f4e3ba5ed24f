//! `fit-dataset --loss-scale auto` and `--check-swaps` end to end on the demo model and
//! landmarks (100 synthetic cat9 rows with 1 px noise, `fixtures/demo`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const XTASK: &str = env!("CARGO_BIN_EXE_xtask");

fn demo(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/demo")
        .join(file)
}

fn fit(args: &[&str]) -> Output {
    Command::new(XTASK)
        .arg("fit-dataset")
        .arg("--model")
        .arg(demo("model.cafm"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn auto_scale_is_chosen_printed_and_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let landmarks = demo("landmarks.csv");
    let o = fit(&[
        "--landmarks",
        s(&landmarks),
        "--loss",
        "cauchy",
        "--loss-scale",
        "auto",
        "--out",
        s(&out),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("loss scale auto: 3 × σ̂ = "))
        .unwrap_or_else(|| panic!("no scale line in {stderr}"));
    assert!(line.contains("% of points weighted below 0.1"), "{line}");
    let json = summary(&out);
    let scale = json["options"]["loss_scale"].as_f64().unwrap();
    // The demo's noise is 1 px (rounded to 0.01 px): the noise-matched scale is 3 px.
    assert!((scale / 3.0 - 1.0).abs() <= 0.25, "{line}");
    assert_eq!(json["options"]["loss"], "cauchy");
    let noise = &json["noise_estimate"];
    assert!(noise["rows"].as_u64().unwrap() >= 99, "{noise}");
    assert!(noise["dof"].as_f64().unwrap() >= 20.0);
    assert!(json["robust_weights"]["points"].as_u64().unwrap() > 800);
    // params.csv has the objective minimised beside eq. 8's.
    let params = std::fs::read_to_string(out.join("params.csv")).unwrap();
    assert!(
        params
            .lines()
            .next()
            .unwrap()
            .contains(",objective,loss_objective,")
    );
}

/// `--loss geman-mcclure`: default scale 5 px, and `auto` takes 5σ̂.
#[test]
fn geman_mcclure_has_its_own_default_and_auto_scale() {
    let tmp = tempfile::tempdir().unwrap();
    let landmarks = demo("landmarks.csv");
    let fixed = tmp.path().join("fixed");
    let o = fit(&[
        "--landmarks",
        s(&landmarks),
        "--loss",
        "geman-mcclure",
        "--out",
        s(&fixed),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json = summary(&fixed);
    assert_eq!(json["options"]["loss"], "geman-mcclure");
    assert_eq!(json["options"]["loss_scale"], 5.0);
    let auto = tmp.path().join("auto");
    let o = fit(&[
        "--landmarks",
        s(&landmarks),
        "--loss",
        "geman-mcclure",
        "--loss-scale",
        "auto",
        "--out",
        s(&auto),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr
            .lines()
            .any(|l| l.starts_with("loss scale auto: 5 × σ̂ = ")),
        "{stderr}"
    );
    let json = summary(&auto);
    let sigma = json["noise_estimate"]["sigma"].as_f64().unwrap();
    let scale = json["options"]["loss_scale"].as_f64().unwrap();
    assert!(
        (scale / (5.0 * sigma) - 1.0).abs() < 1e-12,
        "{scale} vs σ̂ {sigma}"
    );
}

#[test]
fn auto_scale_of_a_tiny_dataset_fails_clearly_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(demo("landmarks.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    // One row, and of its nine points only five.
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut cells: Vec<String> = row.iter().map(|c| c.to_string()).collect();
    for c in &mut cells[11..19] {
        c.clear();
    }
    let csv = tmp.path().join("tiny.csv");
    std::fs::write(&csv, format!("{header}\n{}\n", cells.join(","))).unwrap();
    let out = tmp.path().join("out");
    let o = fit(&[
        "--landmarks",
        s(&csv),
        "--loss",
        "cauchy",
        "--loss-scale",
        "auto",
        "--out",
        s(&out),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--loss-scale auto"), "{stderr}");
    assert!(stderr.contains("fewer than the 20 needed"), "{stderr}");
    assert!(!out.exists(), "nothing is written");
    // A bad value is refused by the parser.
    let o = fit(&["--landmarks", s(&csv), "--loss-scale", "big"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("a number of pixels or auto"));
}

#[test]
fn check_swaps_names_the_planted_swap() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(demo("landmarks.csv")).unwrap();
    // Row 5 (0-based): the two eye labels exchanged (columns 1–2 with 3–4).
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i != 6 {
                return l.to_string();
            }
            let mut c: Vec<&str> = l.split(',').collect();
            c.swap(1, 3);
            c.swap(2, 4);
            c.join(",")
        })
        .collect();
    let csv = tmp.path().join("swapped.csv");
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let out = tmp.path().join("out");
    let o = fit(&["--landmarks", s(&csv), "--check-swaps", "--out", s(&out)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let swaps = std::fs::read_to_string(out.join("swaps.csv")).unwrap();
    let rows: Vec<&str> = swaps.lines().collect();
    assert_eq!(
        rows[0],
        "image,line,swap,objective,swapped_objective,rmse,swapped_rmse"
    );
    assert_eq!(rows.len(), 2, "exactly the planted row: {swaps}");
    assert!(rows[1].starts_with("demo_005.png,7,eyes,"), "{swaps}");
    assert!(
        stderr.contains("row 5 (demo_005.png): eyes swapped"),
        "{stderr}"
    );
    assert_eq!(summary(&out)["swap_flags"], 1);
    // Without the flag: no swaps.csv, no swap_flags.
    let plain = tmp.path().join("plain");
    assert!(
        fit(&["--landmarks", s(&csv), "--out", s(&plain)])
            .status
            .success()
    );
    assert!(!plain.join("swaps.csv").exists());
    assert!(summary(&plain).get("swap_flags").is_none());
}
