//! Fuzz entry points for `cafm-model`'s parsers of outside bytes. Plain Rust with no
//! fuzzer dependency: the fuzz targets call it, and `crates/model/tests/fuzz_corpus.rs`
//! includes this very file to replay the corpus on stable Rust.

use std::path::Path;
use std::sync::OnceLock;

use cafm_model::{LandmarkScheme, MorphableModel};
use sha2::{Digest, Sha256};

/// The vertex count schemes are checked against (the CAFM topology).
pub const SCHEME_VERTICES: usize = 1256;

/// A `.npy` v1 file: `descr`, `shape` and little-endian `data` bytes.
pub fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}").into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(data);
    out
}

fn f64s(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A valid tiny release (a tetrahedron, 2 components), as the four files' bytes.
pub fn tiny_release() -> [Vec<u8>; 4] {
    let mean = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let pca: Vec<f64> = (0..24).map(|i| f64::from(i) * 0.125 - 1.0).collect();
    let mesh: Vec<u8> = [0i32, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    [
        npy("<f8", "(1, 12)", &f64s(&mean)),
        npy("<f8", "(2, 12)", &f64s(&pca)),
        npy("<f8", "(2, 1)", &f64s(&[0.5, 2.0])),
        npy("<i4", "(4, 3)", &mesh),
    ]
}

/// The release loader with `data[1..]` as the release file `data[0] % 4` and the
/// tiny release for the other three.
pub fn release_with(data: &[u8]) -> bool {
    let Some((&pick, rest)) = data.split_first() else {
        return false;
    };
    // Made once per process: building four headers per input cost more than parsing one.
    static TINY: OnceLock<[Vec<u8>; 4]> = OnceLock::new();
    let tiny = TINY.get_or_init(tiny_release);
    let mut files: [&[u8]; 4] = std::array::from_fn(|i| tiny[i].as_slice());
    files[usize::from(pick % 4)] = rest;
    MorphableModel::from_cafm_release_bytes(files[0], files[1], files[2], files[3]).is_ok()
}

/// A model file around `body` with the right length and checksum.
pub fn forge_model_file(body: &[u8]) -> Vec<u8> {
    let mut out = cafm_model::MODEL_FILE_MAGIC.to_vec();
    out.extend_from_slice(&cafm_model::MODEL_FILE_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&Sha256::digest(body));
    out.extend_from_slice(body);
    out
}

/// The model-file reader on `data` if it starts with the magic, else on a forged file
/// with `data` as its body.
pub fn model_file(data: &[u8]) -> bool {
    let path = Path::new("fuzz.cafm");
    if data.starts_with(&cafm_model::MODEL_FILE_MAGIC) {
        MorphableModel::from_model_file_bytes(path, data).is_ok()
    } else {
        MorphableModel::from_model_file_bytes(path, &forge_model_file(data)).is_ok()
    }
}

/// A scheme from JSON text (invalid UTF-8 is not text and is skipped).
pub fn scheme_json(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = LandmarkScheme::from_json_str(text, SCHEME_VERTICES);
    }
}

/// A scheme from TOML text (invalid UTF-8 is not text and is skipped).
pub fn scheme_toml(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = LandmarkScheme::from_toml_str(text, SCHEME_VERTICES);
    }
}
