//! `render-docs --check`, `render-model` and `render-mesh` end to end.

use std::path::Path;
use std::process::Command;

fn xtask(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG", "{}", path.display());
    // IHDR: width and height, big-endian, at bytes 16..24.
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

const DEMO_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/demo/model.cafm");

/// The README's pictures in docs/ are exactly what `cargo xtask render-docs` makes now.
#[test]
fn committed_docs_pictures_are_current() {
    let out = xtask(&["render-docs", "--check"]);
    assert!(
        out.status.success(),
        "docs pictures are stale; run `cargo xtask render-docs`: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn render_model_draws_a_labelled_grid() {
    let tmp = tempfile::tempdir().unwrap();
    let png = tmp.path().join("grid.png");
    let out = xtask(&[
        "render-model",
        "--model",
        DEMO_MODEL,
        "--components",
        "2",
        "--cell",
        "100",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // 6 cells a row (−kσ, mean, +kσ front and side), 2 rows of 100 px plus labels.
    let (w, h) = png_size(&png);
    assert_eq!(w, 600);
    assert!(h > 200 && h < 260, "{h}");
}

#[test]
fn render_mesh_draws_each_view_and_rejects_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let obj = tmp.path().join("mean.obj");
    let out = xtask(&[
        "shape",
        "--model",
        DEMO_MODEL,
        "--out",
        obj.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    for view in ["front", "side", "top", "three-quarter"] {
        let png = tmp.path().join(format!("{view}.png"));
        let out = xtask(&[
            "render-mesh",
            "--mesh",
            obj.to_str().unwrap(),
            "--view",
            view,
            "--width",
            "120",
            "--height",
            "90",
            "--wireframe",
            "--out",
            png.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(png_size(&png), (120, 90));
    }
    let png = tmp.path().join("x.png");
    let out = xtask(&[
        "render-mesh",
        "--mesh",
        obj.to_str().unwrap(),
        "--view",
        "back",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--view must be"));
    let out = xtask(&[
        "render-mesh",
        "--mesh",
        "/nonexistent/m.obj",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!png.exists(), "nothing written on error");
}
