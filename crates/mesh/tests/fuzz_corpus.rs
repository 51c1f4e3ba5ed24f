//! Replays the committed fuzz corpus and every minimised finding (`fuzz/corpus/T`,
//! `fuzz/regressions/T` for the mesh targets) through the fuzz targets' own entry point,
//! on stable Rust: a panic here is a fuzz finding come back.

#[path = "../../../fuzz/src/mesh.rs"]
mod harness;

use std::path::{Path, PathBuf};

/// The files of `fuzz/{corpus,regressions}/target`, sorted.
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

#[test]
fn every_corpus_and_regression_file_replays_without_panic() {
    for target in ["obj", "ply", "glb", "gltf"] {
        let files = inputs(target);
        assert!(!files.is_empty(), "fuzz/corpus/{target} has no seeds");
        let mut parsed = 0;
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            if harness::read(target, &bytes) {
                parsed += 1;
            }
        }
        // The seeds are real meshes: a reader that refuses everything is broken too.
        assert!(parsed > 0, "{target}: no seed parsed");
    }
}

#[test]
fn every_regression_file_is_refused() {
    // Each is a hostile finding (a panic, an allocation of terabytes, a read outside the
    // folder, a substitution silently dropped): reading it must end in an error.
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions");
    let mut seen = 0;
    for target in ["obj", "ply", "glb", "gltf"] {
        let Ok(entries) = std::fs::read_dir(fuzz.join(target)) else {
            continue;
        };
        for f in entries.map(|e| e.unwrap().path()) {
            let bytes = std::fs::read(&f).unwrap();
            assert!(!harness::read(target, &bytes), "{} was read", f.display());
            seen += 1;
        }
    }
    assert!(seen > 0, "fuzz/regressions holds no mesh file");
}

#[test]
fn the_seeds_parse_to_the_meshes_they_hold() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    for (file, vertices, triangles) in [
        ("obj/octahedron.obj", 6, 8),
        ("ply/ascii.ply", 6, 8),
        ("ply/binary_le.ply", 6, 8),
        ("glb/octahedron.glb", 18, 8 + 4 + 4),
    ] {
        let path = fuzz.join(file);
        let m = cafm_mesh::read(&path).unwrap();
        assert_eq!(
            (m.positions.len(), m.triangles.len()),
            (vertices, triangles),
            "{file}"
        );
    }
}
