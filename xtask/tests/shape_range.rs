//! `shape` writes only meshes that `build-model` could learn from: coefficients that put
//! a coordinate beyond ±1e12 (`cafm_model::MAX_ABS_COORDINATE`) end in exit 1, naming
//! the vertex, the value and the limit, and write nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn demo_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/demo/model.cafm")
}

fn shape(alpha: &str, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["shape", "--model"])
        .arg(demo_model())
        .args(["--alpha", alpha, "--out"])
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn coefficients_beyond_the_mesh_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.obj");
    let o = shape("1e308", &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("vertex") && err.contains("beyond ±1e12"),
        "the error names the vertex and the limit: {err}"
    );
    assert!(!out.exists(), "nothing is written");
    // Ordinary coefficients still make a mesh.
    let o = shape("0.5", &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
}
