//! The project model file: bit-exact round trips and every rejection.

mod common;

use std::path::Path;

use cafm_model::{
    LandmarkScheme, MODEL_FILE_MAGIC, MODEL_FILE_VERSION, ModelError, ModelFileProblem,
    MorphableModel, Provenance,
};

/// The tetrahedron model with awkward floats (−0, subnormal, long mantissas) and a scheme.
fn tricky_model() -> MorphableModel {
    let mean = vec![
        [-0.0, 1e-310, std::f64::consts::PI],
        [1.0 / 3.0, -2.0e300, 0.1],
        [f64::MIN_POSITIVE, 5e-324, -1.0],
        [7.0, 8.0, 9.0],
    ];
    let basis: Vec<f64> = (0..24).map(|i| ((i as f64) * 0.7).sin() / 3.0).collect();
    let mut m = MorphableModel::new(
        mean,
        basis,
        vec![0.5, 1e-3],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        Provenance {
            description: "test model".into(),
            path: None,
            sha256: None,
        },
    )
    .unwrap();
    let scheme = LandmarkScheme::from_toml_str(
        "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 3 }, { name = \"b\", weights = [[0, 0.1], [1, 0.9]] }]",
        4,
    )
    .unwrap();
    m.add_scheme(scheme).unwrap();
    m
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

fn assert_same(a: &MorphableModel, b: &MorphableModel) {
    assert_eq!(bits(a.mean().as_flattened()), bits(b.mean().as_flattened()));
    assert_eq!(bits(a.basis()), bits(b.basis()));
    assert_eq!(bits(a.sigma()), bits(b.sigma()));
    assert_eq!(a.triangles(), b.triangles());
    assert_eq!(a.schemes(), b.schemes());
    assert_eq!(a.provenance().description, b.provenance().description);
}

#[test]
fn round_trip_is_bit_exact() {
    let m = tricky_model();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.cafm");
    m.write_model_file(&p).unwrap();
    let r = MorphableModel::load(&p).unwrap();
    assert_same(&m, &r);
    assert_eq!(r.provenance().path.as_deref(), Some(p.as_path()));
    assert_eq!(r.provenance().sha256.as_ref().map(String::len), Some(64));
    // Writing again over the file replaces it atomically and leaves no temp files.
    r.write_model_file(&p).unwrap();
    assert_same(&m, &MorphableModel::read_model_file(&p).unwrap());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn real_model_round_trip() {
    let Some(dir) = cafm_testdata::dir(cafm_testdata::Data::Model, "real_model_round_trip") else {
        return;
    };
    let m = MorphableModel::load(&dir).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("cafm.model");
    m.write_model_file(&p).unwrap();
    let r = MorphableModel::load(&p).unwrap();
    assert_same(&m, &r);
    assert_eq!(r.provenance().description, "CAFM release");
    assert_eq!(r.scheme("cat9"), m.scheme("cat9"));
}

fn written() -> (tempfile::TempDir, std::path::PathBuf, Vec<u8>) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.cafm");
    tricky_model().write_model_file(&p).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    (dir, p, bytes)
}

fn rejects(p: &Path, bytes: &[u8]) -> String {
    problem(p, bytes).to_string()
}

/// What is wrong with `bytes` as the model file `p`, checking the error names `p`.
fn problem(p: &Path, bytes: &[u8]) -> ModelFileProblem {
    std::fs::write(p, bytes).unwrap();
    match MorphableModel::read_model_file(p) {
        Err(ModelError::ModelFile { path, problem }) => {
            assert_eq!(path, p);
            problem
        }
        other => panic!("expected a ModelFile error, got {other:?}"),
    }
}

#[test]
fn header_layout_is_as_documented() {
    let (_d, _p, bytes) = written();
    assert_eq!(bytes[..8], MODEL_FILE_MAGIC);
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()),
        MODEL_FILE_VERSION
    );
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    assert_eq!(len as usize, bytes.len() - 52);
    use sha2::Digest;
    assert_eq!(bytes[20..52], sha2::Sha256::digest(&bytes[52..])[..]);
}

#[test]
fn bad_magic() {
    let (_d, p, mut bytes) = written();
    bytes[0] = b'X';
    assert!(matches!(
        problem(&p, &bytes),
        ModelFileProblem::NotAModelFile
    ));
    assert!(rejects(&p, &bytes).contains("not a cafm model file"));
    // A release .npy or an empty file is not a model file either.
    assert!(rejects(&p, b"\x93NUMPY\x01\x00").contains("not a cafm model file"));
}

#[test]
fn truncated() {
    let (_d, p, bytes) = written();
    for cut in [0, 5, 30, bytes.len() - 1] {
        let m = rejects(&p, &bytes[..cut]);
        assert!(m.contains("truncated"), "cut at {cut}: {m}");
    }
}

#[test]
fn future_version() {
    let (_d, p, mut bytes) = written();
    bytes[8..12].copy_from_slice(&(MODEL_FILE_VERSION + 1).to_le_bytes());
    assert!(
        matches!(
            problem(&p, &bytes),
            ModelFileProblem::NewerVersion { version, supported: MODEL_FILE_VERSION }
                if version == MODEL_FILE_VERSION + 1
        ),
        "{}",
        rejects(&p, &bytes)
    );
    let m = rejects(&p, &bytes);
    assert!(
        m.contains(&format!(
            "written by a newer cafm: version {} > {}",
            MODEL_FILE_VERSION + 1,
            MODEL_FILE_VERSION
        )),
        "{m}"
    );
}

#[test]
fn checksum_mismatch_and_trailing_bytes() {
    let (_d, p, mut bytes) = written();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    assert!(matches!(
        problem(&p, &bytes),
        ModelFileProblem::Checksum { .. }
    ));
    assert!(rejects(&p, &bytes).contains("checksum mismatch"));
    bytes[last] ^= 1;
    bytes.push(0);
    assert!(matches!(
        problem(&p, &bytes),
        ModelFileProblem::TrailingBytes { extra: 1, .. }
    ));
    assert!(rejects(&p, &bytes).contains("1 trailing bytes"));
}

/// A body with a valid checksum but invalid content (as a buggy writer could produce) is
/// still rejected by the re-validation after decoding.
#[test]
fn decoded_arrays_are_revalidated() {
    use sha2::Digest;
    let (_d, p, bytes) = written();
    let mut body = bytes[52..].to_vec();
    // The first mean value (−0.0) is the 8 bytes after the varint vector length 4.
    assert_eq!(body[0], 4);
    body[1..9].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut file = bytes[..20].to_vec();
    file.extend_from_slice(&sha2::Sha256::digest(&body));
    file.extend_from_slice(&body);
    match problem(&p, &file) {
        ModelFileProblem::InvalidArrays(e) => {
            assert!(
                matches!(*e, ModelError::NotFinite { index: 0, .. }),
                "{e:?}"
            );
        }
        other => panic!("{other:?}"),
    }
    let m = rejects(&p, &file);
    assert!(m.contains("non-finite value at element 0"), "{m}");
}

#[test]
fn add_scheme_validates_and_replaces() {
    let mut m = tricky_model();
    let bad = LandmarkScheme {
        name: "s".into(),
        landmarks: vec![cafm_model::Landmark {
            name: "x".into(),
            weights: vec![(4, 1.0)],
        }],
    };
    assert!(matches!(m.add_scheme(bad), Err(ModelError::Scheme { .. })));
    let good = LandmarkScheme {
        name: "s".into(),
        landmarks: vec![cafm_model::Landmark {
            name: "x".into(),
            weights: vec![(2, 1.0)],
        }],
    };
    m.add_scheme(good.clone()).unwrap();
    assert_eq!(m.schemes().len(), 1);
    assert_eq!(m.scheme("s"), Some(&good));
}

/// A model file around `body` with a correct length and checksum: what anyone can forge.
fn forged(body: &[u8]) -> Vec<u8> {
    use sha2::Digest;
    let mut out = MODEL_FILE_MAGIC.to_vec();
    out.extend_from_slice(&MODEL_FILE_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&sha2::Sha256::digest(body));
    out.extend_from_slice(body);
    out
}

#[test]
fn forged_bodies_get_a_clear_message_not_debug_text() {
    let (_d, p, bytes) = written();
    let body = &bytes[52..];
    // Cut short behind a correct checksum: bincode says `UnexpectedEnd { additional: … }`.
    let m = rejects(&p, &forged(&body[..body.len() - 1]));
    assert!(
        m.contains("the body (checksum correct) is not a cafm model")
            && m.contains("ends 1 byte(s) before its content does"),
        "{m}"
    );
    assert!(!m.contains("UnexpectedEnd") && !m.contains('{'), "{m}");
    // An empty body.
    let m = rejects(&p, &forged(&[]));
    assert!(m.contains("before its content does"), "{m}");
    // Garbage.
    let m = rejects(&p, &forged(&[0xFF; 64]));
    assert!(m.contains("is not a cafm model"), "{m}");
}

#[test]
fn a_forged_length_cannot_make_the_reader_allocate() {
    // The body opens with the mean's length as a varint: 0xFD then a u64. A length of
    // 2^40 vertices (24 TiB) must be refused, not allocated.
    let mut body = vec![0xFD];
    body.extend_from_slice(&(1u64 << 40).to_le_bytes());
    body.extend_from_slice(&[0; 32]);
    let (_d, p, _) = written();
    let m = rejects(&p, &forged(&body));
    assert!(m.contains("is not a cafm model"), "{m}");
    // The same for a string: find the stored description and claim 2^40 bytes for it.
    let (_d, p, bytes) = written();
    let body = &bytes[52..];
    let desc = tricky_model().provenance().description.clone();
    let at = body
        .windows(desc.len())
        .position(|w| w == desc.as_bytes())
        .expect("the description is stored verbatim");
    assert_eq!(
        usize::from(body[at - 1]),
        desc.len(),
        "a one-byte varint length"
    );
    let mut forged_body = body[..at - 1].to_vec();
    forged_body.push(0xFD);
    forged_body.extend_from_slice(&(1u64 << 40).to_le_bytes());
    forged_body.extend_from_slice(&body[at..]);
    let m = rejects(&p, &forged(&forged_body));
    assert!(m.contains("larger than the file could hold"), "{m}");
}

#[test]
fn the_bytes_entry_point_is_the_file_reader() {
    let (_d, p, bytes) = written();
    let a = MorphableModel::read_model_file(&p).unwrap();
    let b = MorphableModel::from_model_file_bytes(&p, &bytes).unwrap();
    assert_same(&a, &b);
    assert_eq!(a.provenance(), b.provenance());
}
