//! `cargo xtask shape` end to end: the mean of the release written as OBJ equals the
//! release's own `meanFace.obj`, and sampled shapes load in every format.

use std::path::Path;
use std::process::Command;

/// Runs `xtask shape --model MODEL ARGS… --out OUT` and returns whether it succeeded.
fn shape(model: &Path, args: &[&str], out: &Path) -> bool {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["shape", "--model"])
        .arg(model)
        .args(args)
        .arg("--out")
        .arg(out)
        .status()
        .unwrap()
        .success()
}

/// Parses `v` and `f` lines of an OBJ independently of cafm-mesh's reader.
fn parse_obj(path: &Path) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut v = Vec::new();
    let mut f = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.map(|s| s.parse().unwrap()).collect();
                v.push([c[0], c[1], c[2]]);
            }
            Some("f") => {
                let c: Vec<u32> = it
                    .map(|s| s.split('/').next().unwrap().parse().unwrap())
                    .collect();
                f.push([c[0], c[1], c[2]]);
            }
            _ => {}
        }
    }
    (v, f)
}

#[test]
fn mean_obj_equals_the_release_obj() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "mean_obj_equals_the_release_obj",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mean.obj");
    assert!(shape(&dir, &[], &out));
    let (v, f) = parse_obj(&out);
    let (v_ref, f_ref) = parse_obj(&dir.join("meanFace.obj"));
    assert_eq!(v.len(), 1256);
    assert_eq!(f.len(), 2484);
    // The release's OBJ prints the same float64 values: they must agree exactly.
    assert_eq!(v, v_ref);
    assert_eq!(f, f_ref);
}

#[test]
fn sampled_and_explicit_shapes_in_every_format() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "sampled_and_explicit_shapes_in_every_format",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    for name in ["s.obj", "s.ply", "s.ascii.ply", "s.glb"] {
        let out = tmp.path().join(name);
        assert!(shape(&dir, &["--sample", "7"], &out), "{name}");
        let mesh = cafm::mesh::read(&out).unwrap();
        assert_eq!(mesh.positions.len(), 1256, "{name}");
        assert_eq!(mesh.triangles.len(), 2484, "{name}");
    }
    // α = e₀ moves the mean by exactly the first component.
    let out = tmp.path().join("e0.ply");
    assert!(shape(&dir, &["--alpha", "1"], &out));
    let model = cafm::model::MorphableModel::load(&dir).unwrap();
    let mesh = cafm::mesh::read(&out).unwrap();
    let s0 = model.component(0);
    for (i, p) in mesh.positions.iter().enumerate() {
        for c in 0..3 {
            assert_eq!(p[c], model.mean()[i][c] + s0[3 * i + c]);
        }
    }
}

#[test]
fn bad_arguments_fail_with_a_message() {
    let tmp = tempfile::tempdir().unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["shape", "--model"])
        .arg(tmp.path().join("nowhere"))
        .arg("--out")
        .arg(tmp.path().join("x.obj"))
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("nowhere"), "{err}");
    assert!(!tmp.path().join("x.obj").exists());
}
