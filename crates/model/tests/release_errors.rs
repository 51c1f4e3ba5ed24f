//! The release loader on hand-made folders: every malformed input gives its own typed
//! error naming the file, and valid variants load to the expected numbers.

mod common;

use cafm_model::{ArrayProblem, ModelError, MorphableModel};
use common::{EV, MEAN, MESH, PCA, Release, npy};
use sha2::{Digest, Sha256};

fn load(r: &Release) -> Result<MorphableModel, ModelError> {
    let dir = r.write();
    MorphableModel::load_cafm_release(dir.path())
}

fn npy_error(r: &Release, file: &str) -> String {
    match load(r) {
        Err(ModelError::Npy { path, message }) => {
            assert!(
                path.ends_with(file),
                "error names {path:?}, expected {file}"
            );
            message
        }
        other => panic!("expected an Npy error for {file}, got {other:?}"),
    }
}

#[test]
fn valid_tiny_release_loads_exact_numbers_and_hash() {
    let r = Release::valid();
    let m = load(&r).expect("valid release");
    assert_eq!(m.vertex_count(), 4);
    assert_eq!(m.component_count(), 2);
    assert_eq!(m.mean().as_flattened(), &MEAN);
    assert_eq!(m.basis(), &PCA);
    assert_eq!(m.sigma(), &EV);
    let tris: Vec<u32> = MESH.iter().map(|&i| i as u32).collect();
    assert_eq!(m.triangles().as_flattened(), &tris[..]);
    // The CAFM schemes belong to the CAFM topology only.
    assert!(m.schemes().is_empty());
    let p = m.provenance();
    assert_eq!(p.description, "CAFM release");
    let mut h = Sha256::new();
    for b in [&r.mean, &r.pca, &r.ev, &r.mesh] {
        h.update(b);
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(p.sha256.as_deref(), Some(hex.as_str()));
}

#[test]
fn accepted_variants_give_the_same_model() {
    let reference = load(&Release::valid()).unwrap();
    // σ as (K,), mesh as int64, mean as (3n,).
    let mut r = Release::valid();
    r.ev = npy("<f8", &[2], &EV, false);
    r.mesh = npy("<i8", &[4, 3], &MESH.map(i64::from), false);
    r.mean = npy("<f8", &[12], &MEAN, false);
    let m = load(&r).unwrap();
    assert_eq!(m.mean(), reference.mean());
    assert_eq!(m.sigma(), reference.sigma());
    assert_eq!(m.triangles(), reference.triangles());

    // Fortran order (the real mesh.npy is stored so): the element at (r, c) is at c·rows + r.
    let mut r = Release::valid();
    let mut pca_f = [0.0; 24];
    let mut mesh_f = [0i32; 12];
    for row in 0..2 {
        for c in 0..12 {
            pca_f[c * 2 + row] = PCA[row * 12 + c];
        }
    }
    for row in 0..4 {
        for c in 0..3 {
            mesh_f[c * 4 + row] = MESH[row * 3 + c];
        }
    }
    r.pca = npy("<f8", &[2, 12], &pca_f, true);
    r.mesh = npy("<i4", &[4, 3], &mesh_f, true);
    let m = load(&r).unwrap();
    assert_eq!(m.basis(), reference.basis());
    assert_eq!(m.triangles(), reference.triangles());
}

#[test]
fn truncated_data() {
    let mut r = Release::valid();
    r.mean.truncate(r.mean.len() - 5);
    let msg = npy_error(&r, "meanFace.npy");
    assert!(msg.contains("truncated") && msg.contains("96"), "{msg}");
}

#[test]
fn truncated_header() {
    let mut r = Release::valid();
    r.pca.truncate(20);
    let msg = npy_error(&r, "PCA.npy");
    assert!(msg.contains("header"), "{msg}");
}

#[test]
fn trailing_bytes() {
    let mut r = Release::valid();
    r.ev.extend_from_slice(&[0; 3]);
    let msg = npy_error(&r, "shapeEV.npy");
    assert!(msg.contains("3 trailing bytes"), "{msg}");
}

#[test]
fn wrong_dtype_f32_mean() {
    let mut r = Release::valid();
    r.mean = npy("<f4", &[1, 12], &MEAN.map(|x| x as f32), false);
    match load(&r) {
        Err(ModelError::NpyDtype {
            path,
            expected,
            found,
        }) => {
            assert!(path.ends_with("meanFace.npy"));
            assert_eq!((expected.as_str(), found.as_str()), ("<f8", "<f4"));
        }
        other => panic!("expected NpyDtype, got {other:?}"),
    }
}

#[test]
fn wrong_dtype_big_endian() {
    let mut r = Release::valid();
    r.pca = npy(">f8", &[2, 12], &PCA, false);
    assert!(
        matches!(load(&r), Err(ModelError::NpyDtype { ref path, ref found, .. })
            if path.ends_with("PCA.npy") && found == ">f8"),
        "{:?}",
        load(&r)
    );
}

#[test]
fn wrong_dtype_float_mesh() {
    let mut r = Release::valid();
    r.mesh = npy("<f8", &[4, 3], &MESH.map(f64::from), false);
    match load(&r) {
        Err(e @ ModelError::NpyDtype { .. }) => {
            assert!(e.to_string().contains("<i4"), "{e}");
        }
        other => panic!("expected NpyDtype, got {other:?}"),
    }
}

#[test]
fn pca_columns_differ_from_mean() {
    let mut r = Release::valid();
    r.pca = npy("<f8", &[2, 9], &PCA[..18], false);
    match load(&r) {
        Err(ModelError::ArrayShape {
            path,
            expected,
            found,
        }) => {
            assert!(path.ends_with("PCA.npy"));
            assert!(expected.contains("12"), "{expected}");
            assert_eq!(found, [2, 9]);
        }
        other => panic!("expected ArrayShape, got {other:?}"),
    }
}

#[test]
fn sigma_count_differs_from_pca_rows() {
    let mut r = Release::valid();
    r.ev = npy("<f8", &[3, 1], &[0.5, 0.6, 0.7], false);
    assert!(
        matches!(load(&r), Err(ModelError::ArrayShape { ref path, ref found, .. })
            if path.ends_with("shapeEV.npy") && found == &[3, 1]),
        "{:?}",
        load(&r)
    );
}

#[test]
fn mean_length_not_multiple_of_three() {
    let mut r = Release::valid();
    r.mean = npy("<f8", &[1, 11], &MEAN[..11], false);
    let msg = npy_error(&r, "meanFace.npy");
    assert!(msg.contains("11"), "{msg}");
}

#[test]
fn mesh_not_triangles() {
    let mut r = Release::valid();
    r.mesh = npy("<i4", &[3, 4], &MESH, false);
    assert!(
        matches!(load(&r), Err(ModelError::ArrayShape { ref path, ref found, .. })
            if path.ends_with("mesh.npy") && found == &[3, 4]),
        "{:?}",
        load(&r)
    );
}

#[test]
fn nan_in_mean() {
    let mut r = Release::valid();
    let mut mean = MEAN;
    mean[5] = f64::NAN;
    r.mean = npy("<f8", &[1, 12], &mean, false);
    match load(&r) {
        Err(ModelError::NotFinite { path, index }) => {
            assert!(path.ends_with("meanFace.npy"));
            assert_eq!(index, 5);
        }
        other => panic!("expected NotFinite, got {other:?}"),
    }
}

#[test]
fn infinity_in_pca() {
    let mut r = Release::valid();
    let mut pca = PCA;
    pca[17] = f64::NEG_INFINITY;
    r.pca = npy("<f8", &[2, 12], &pca, false);
    match load(&r) {
        Err(ModelError::NotFinite { path, index }) => {
            assert!(path.ends_with("PCA.npy"));
            assert_eq!(index, 17);
        }
        other => panic!("expected NotFinite, got {other:?}"),
    }
}

#[test]
fn sigma_not_positive() {
    let mut r = Release::valid();
    r.ev = npy("<f8", &[2, 1], &[0.5, 0.0], false);
    match load(&r) {
        Err(e @ ModelError::NonPositiveSigma { index: 1, .. }) => {
            assert!(e.to_string().contains("σ[1]"), "{e}");
        }
        other => panic!("expected NonPositiveSigma, got {other:?}"),
    }
}

#[test]
fn triangle_index_out_of_range() {
    let mut r = Release::valid();
    let mut mesh = MESH;
    mesh[7] = 4;
    r.mesh = npy("<i4", &[4, 3], &mesh, false);
    match load(&r) {
        Err(ModelError::TriangleIndex {
            path,
            triangle,
            index,
            vertices,
        }) => {
            assert!(path.ends_with("mesh.npy"));
            assert_eq!((triangle, index, vertices), (2, 4, 4));
        }
        other => panic!("expected TriangleIndex, got {other:?}"),
    }
}

#[test]
fn negative_triangle_index() {
    let mut r = Release::valid();
    let mut mesh = MESH;
    mesh[0] = -1;
    r.mesh = npy("<i4", &[4, 3], &mesh, false);
    assert!(
        matches!(
            load(&r),
            Err(ModelError::NegativeTriangleIndex {
                triangle: 0,
                index: -1,
                ..
            })
        ),
        "{:?}",
        load(&r)
    );
}

#[test]
fn missing_file() {
    let r = Release::valid();
    let dir = r.write();
    std::fs::remove_file(dir.path().join("shapeEV.npy")).unwrap();
    match MorphableModel::load(dir.path()) {
        Err(ModelError::Io { path, source }) => {
            assert!(path.ends_with("shapeEV.npy"));
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected Io, got {other:?}"),
    }
}

#[test]
fn new_checks_arrays() {
    let mean: Vec<[f64; 3]> = MEAN.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let tris = vec![[0, 1, 2]];
    let prov = || cafm_model::Provenance {
        description: "test".into(),
        path: None,
        sha256: None,
    };
    assert!(matches!(
        MorphableModel::new(
            mean.clone(),
            PCA[..23].to_vec(),
            EV.to_vec(),
            tris.clone(),
            prov()
        ),
        Err(ModelError::Arrays {
            problem: ArrayProblem::BasisLength { values: 23, .. }
        })
    ));
    assert!(matches!(
        MorphableModel::new(
            mean.clone(),
            PCA.to_vec(),
            vec![1.0, -1.0],
            tris.clone(),
            prov()
        ),
        Err(ModelError::Arrays {
            problem: ArrayProblem::NonPositiveSigma { index: 1, .. }
        })
    ));
    let mut bad = PCA.to_vec();
    bad[3] = f64::NAN;
    match MorphableModel::new(mean.clone(), bad, EV.to_vec(), tris.clone(), prov()) {
        Err(ModelError::NotFinite { path, index }) => {
            assert_eq!((path.to_str(), index), (Some("basis"), 3));
        }
        other => panic!("expected NotFinite, got {other:?}"),
    }
    assert!(matches!(
        MorphableModel::new(mean, PCA.to_vec(), EV.to_vec(), vec![[0, 1, 9]], prov()),
        Err(ModelError::TriangleIndex {
            index: 9,
            vertices: 4,
            ..
        })
    ));
}

/// A `.npy` v1 file with a hand-written header dict and `data` after it.
fn raw_npy(dict: &str, data: &[u8]) -> Vec<u8> {
    let mut header = dict.as_bytes().to_vec();
    // Padded with spaces and a newline so the data starts 64-byte aligned.
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(data);
    out
}

#[test]
fn a_shape_whose_product_overflows_is_an_error_not_a_panic() {
    // npyz multiplies the shape without overflow checks (a panic in debug builds).
    let mut r = Release::valid();
    r.mean = raw_npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296, 2), }",
        &[0; 96],
    );
    let m = npy_error(&r, "meanFace.npy");
    assert!(m.contains("overflows 64 bits"), "{m}");
}

#[test]
fn a_shape_larger_than_the_data_is_refused_before_decoding() {
    let mut r = Release::valid();
    r.pca = raw_npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000, 1000000), }",
        &[0; 96],
    );
    let m = npy_error(&r, "PCA.npy");
    assert!(
        m.contains("truncated: shape [1000000, 1000000] has 1000000000000 elements"),
        "{m}"
    );
}

#[test]
fn forged_headers_are_errors() {
    let cases = [
        // Nesting deep enough to overflow a recursive parser's stack.
        (
            format!(
                "{{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'x': {}{} }}",
                "(".repeat(100_000),
                ")".repeat(100_000)
            ),
            "nests brackets more than",
        ),
        (
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'shape': (2,), }".into(),
            "names 'shape' twice",
        ),
        (
            "{'descr': '<f8', 'fortran_order': False, }".into(),
            "no 'shape'",
        ),
        (
            "{'descr': '<f8', 'fortran_order': False, 'shape': (-1,), }".into(),
            "non-integer entry",
        ),
    ];
    for (dict, want) in cases {
        let mut r = Release::valid();
        let mut bytes = b"\x93NUMPY\x02\x00".to_vec();
        bytes.extend_from_slice(&(dict.len() as u32).to_le_bytes());
        bytes.extend_from_slice(dict.as_bytes());
        bytes.extend_from_slice(&[0; 8]);
        r.ev = bytes;
        let m = npy_error(&r, "shapeEV.npy");
        assert!(m.contains(want), "{want}: {m}");
    }
    // A header longer than the file.
    let mut r = Release::valid();
    r.mesh = b"\x93NUMPY\x01\x00\xff\xff{'descr'".to_vec();
    let m = npy_error(&r, "mesh.npy");
    assert!(m.contains("the header announces 65535 bytes"), "{m}");
}

#[test]
fn release_files_must_be_regular_files() {
    let r = Release::valid();
    let dir = r.write();
    let mean = dir.path().join("meanFace.npy");
    std::fs::remove_file(&mean).unwrap();
    // A FIFO would block a reader forever; it must be refused without being opened.
    let made = std::process::Command::new("mkfifo")
        .arg(&mean)
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        cafm_testdata::skip("release_files_must_be_regular_files", "mkfifo failed");
        return;
    }
    match MorphableModel::load_cafm_release(dir.path()) {
        Err(e @ ModelError::NotRegularFile { .. }) => {
            assert!(matches!(&e, ModelError::NotRegularFile { path } if path == &mean));
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        other => panic!("expected NotRegularFile, got {other:?}"),
    }
}

#[test]
fn the_bytes_entry_point_is_the_folder_loader() {
    let r = Release::valid();
    let a = load(&r).unwrap();
    let b = MorphableModel::from_cafm_release_bytes(&r.mean, &r.pca, &r.ev, &r.mesh).unwrap();
    assert_eq!(a.mean(), b.mean());
    assert_eq!(a.basis(), b.basis());
    assert_eq!(a.provenance().sha256, b.provenance().sha256);
    assert_eq!(b.provenance().path, None);
    let mut bad = r.ev.clone();
    bad.truncate(bad.len() - 1);
    let e = MorphableModel::from_cafm_release_bytes(&r.mean, &r.pca, &bad, &r.mesh).unwrap_err();
    assert!(e.to_string().starts_with("shapeEV.npy: truncated"), "{e}");
}
