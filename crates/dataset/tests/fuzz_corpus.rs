//! Replays the committed fuzz corpus and every minimised finding of the landmark targets
//! (`csv`, `cafm15`, `cat`, `jpeg`) through the fuzz targets' own entry points, on stable
//! Rust: a panic here is a fuzz finding come back.

#[path = "../../../fuzz/src/dataset.rs"]
mod harness;

use std::path::{Path, PathBuf};

use cafm_dataset::InputRow;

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
type Target = (&'static str, fn(&[u8]));

#[test]
fn every_corpus_and_regression_file_replays_without_panic() {
    let targets: [Target; 4] = [
        ("csv", harness::csv),
        ("cafm15", harness::cafm15),
        ("cat", harness::cat),
        ("jpeg", harness::jpeg),
    ];
    for (target, run) in targets {
        let files = inputs(target);
        assert!(!files.is_empty(), "fuzz/corpus/{target} has no seeds");
        for f in files {
            run(&std::fs::read(&f).unwrap());
        }
    }
}

#[test]
fn the_seeds_read_as_what_they_hold() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    let row = InputRow::from_cat9_bytes(Path::new("a.jpg.cat"), harness::VALID_CAT, None, None);
    assert_eq!(row.points.unwrap().len(), 9);
    let jpeg = std::fs::read(corpus.join("jpeg/baseline.jpg")).unwrap();
    let row = InputRow::from_cat9_bytes(
        Path::new("a.jpg.cat"),
        harness::VALID_CAT,
        Some(&jpeg),
        None,
    );
    assert_eq!(row.height, Some(427.0));
    use cafm_dataset::InputFormat::{Cafm15, Csv};
    // (seed, format given, format read, rows): `format()` tells what detection chose.
    for (file, format, read_as, rows) in [
        ("csv/ours.csv", None, Csv, 3),
        ("cafm15/with_header.csv", Some(Cafm15), Cafm15, 2),
        ("cafm15/headerless.csv", None, Cafm15, 3),
    ] {
        let scheme = if file.starts_with("csv") {
            cafm_model::LandmarkScheme::cat9()
        } else {
            cafm_model::LandmarkScheme::cafm13()
        };
        let bytes = std::fs::read(corpus.join(file)).unwrap();
        let reader =
            cafm_dataset::LandmarkReader::from_bytes(Path::new(file), bytes, format, &scheme, None)
                .unwrap();
        assert_eq!(reader.format(), read_as, "{file}");
        let all: Vec<_> = reader.map(Result::unwrap).collect();
        assert_eq!(all.len(), rows, "{file}");
        assert!(all.iter().all(|r| r.points.is_ok()), "{file}: {all:?}");
    }
}
