//! Replays the committed fuzz corpus and every minimised finding of the model targets
//! (`npy`, `model_file`, `scheme_json`, `scheme_toml`) through the fuzz targets' own
//! entry points, on stable Rust: a panic here is a fuzz finding come back.

#[path = "../../../fuzz/src/model.rs"]
mod harness;

use std::path::{Path, PathBuf};

fn inputs(target: &str) -> Vec<PathBuf> {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut out = Vec::new();
    for dir in ["corpus", "regressions"] {
        if let Ok(entries) = std::fs::read_dir(fuzz.join(dir).join(target)) {
            out.extend(entries.map(|e| e.unwrap().path()).filter(|p| p.is_file()));
        }
    }
    out.sort();
    out
}

/// A fuzz target's name and its entry point.
type Target = (&'static str, fn(&[u8]) -> bool);

#[test]
fn every_corpus_and_regression_file_replays_without_panic() {
    let targets: [Target; 4] = [
        ("npy", harness::release_with),
        ("model_file", harness::model_file),
        ("scheme_json", |d| {
            harness::scheme_json(d);
            true
        }),
        ("scheme_toml", |d| {
            harness::scheme_toml(d);
            true
        }),
    ];
    for (target, run) in targets {
        let files = inputs(target);
        assert!(!files.is_empty(), "fuzz/corpus/{target} has no seeds");
        let parsed = files
            .iter()
            .filter(|f| run(&std::fs::read(f).unwrap()))
            .count();
        assert!(parsed > 0, "{target}: no seed parsed");
    }
}

#[test]
fn the_harness_release_and_forged_file_are_valid() {
    let [m, p, e, t] = harness::tiny_release();
    let model = cafm_model::MorphableModel::from_cafm_release_bytes(&m, &p, &e, &t).unwrap();
    assert_eq!((model.vertex_count(), model.component_count()), (4, 2));
    // A forged file around a real body reads back as the model it holds.
    let bytes = model.to_model_file_bytes().unwrap();
    assert!(harness::model_file(&bytes));
    assert!(
        harness::model_file(&bytes[52..]),
        "the body wrapped by the harness"
    );
}
