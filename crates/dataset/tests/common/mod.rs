//! Shared test helpers: a small synthetic model with `cafm13` and `cat9` schemes, temp folders.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cafm_dataset::{SyntheticRow, SyntheticSpec, synthetic_rows};

use cafm_model::{Landmark, LandmarkScheme, MorphableModel, Provenance};

/// Grid size of the synthetic model: a bumpy half-ellipsoid face, 9 × 7 vertices.
const NU: usize = 9;
const NV: usize = 7;
/// Components of the synthetic model.
pub const K: usize = 4;

fn vertex(i: usize, j: usize) -> u32 {
    (i * NU + j) as u32
}

/// A 13-landmark scheme named `cafm13` (single vertices) on the synthetic grid.
pub fn scheme13() -> LandmarkScheme {
    let picks = [
        (1, 4),
        (6, 0),
        (6, 2),
        (5, 3),
        (5, 5),
        (6, 6),
        (6, 8),
        (4, 2),
        (4, 3),
        (4, 5),
        (4, 6),
        (0, 4),
        (3, 4),
    ];
    LandmarkScheme {
        name: "cafm13".into(),
        landmarks: picks
            .iter()
            .enumerate()
            .map(|(k, &(i, j))| Landmark {
                name: format!("p{k}"),
                weights: vec![(vertex(i, j), 1.0)],
            })
            .collect(),
    }
}

/// A 9-landmark scheme named `cat9`; the eyes are means of two vertices, as for CAFM.
pub fn scheme9() -> LandmarkScheme {
    let one = |name: &str, i, j| Landmark {
        name: name.into(),
        weights: vec![(vertex(i, j), 1.0)],
    };
    let two = |name: &str, a: (usize, usize), b: (usize, usize)| Landmark {
        name: name.into(),
        weights: vec![(vertex(a.0, a.1), 0.5), (vertex(b.0, b.1), 0.5)],
    };
    LandmarkScheme {
        name: "cat9".into(),
        landmarks: vec![
            two("left_eye", (4, 2), (4, 3)),
            two("right_eye", (4, 5), (4, 6)),
            one("mouth", 1, 4),
            one("left_ear_1", 6, 0),
            one("left_ear_2", 6, 1),
            one("left_ear_3", 5, 3),
            one("right_ear_1", 5, 5),
            one("right_ear_2", 6, 7),
            one("right_ear_3", 6, 8),
        ],
    }
}

/// The synthetic model: mean, K smooth components, σ, grid triangles, both schemes.
pub fn synthetic_model() -> MorphableModel {
    let mut mean = Vec::new();
    for i in 0..NV {
        for j in 0..NU {
            let u = j as f64 / (NU - 1) as f64 * 2.0 - 1.0;
            let v = i as f64 / (NV - 1) as f64 * 2.0 - 1.0;
            let z = 0.8 * (1.0 - 0.45 * (u * u + v * v)) + 0.15 * (3.0 * u).sin() * v;
            mean.push([1.2 * u, v + 0.1 * u * u, z]);
        }
    }
    let n = mean.len();
    let mut basis = vec![0.0; K * 3 * n];
    for k in 0..K {
        for (idx, p) in mean.iter().enumerate() {
            let (x, y) = (p[0], p[1]);
            let f = ((k + 1) as f64 * x + 0.7 * y + k as f64).sin();
            let g = ((k + 2) as f64 * y - 0.3 * x).cos();
            let row = &mut basis[k * 3 * n + 3 * idx..k * 3 * n + 3 * idx + 3];
            row[0] = 0.10 * f;
            row[1] = 0.08 * g;
            row[2] = 0.12 * f * g;
        }
    }
    let sigma = vec![1.0, 0.8, 0.6, 0.5];
    let mut triangles = Vec::new();
    for i in 0..NV - 1 {
        for j in 0..NU - 1 {
            let (a, b, c, d) = (
                vertex(i, j),
                vertex(i, j + 1),
                vertex(i + 1, j),
                vertex(i + 1, j + 1),
            );
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    let provenance = Provenance {
        description: "synthetic test model".into(),
        path: None,
        sha256: None,
    };
    let mut model = MorphableModel::new(mean, basis, sigma, triangles, provenance).unwrap();
    model.add_scheme(scheme13()).unwrap();
    model.add_scheme(scheme9()).unwrap();
    model
}

/// A fresh empty folder under the system temp dir, removed when dropped.
pub fn temp_dir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("cafm-dataset-{tag}-"))
        .tempdir()
        .unwrap()
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

/// A header-only JPEG (SOI, APP0, SOF0 with the given size, EOI).
pub fn fake_jpeg(width: u16, height: u16) -> Vec<u8> {
    let mut v = vec![0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x10];
    v.extend_from_slice(b"JFIF\0\x01\x01\0\0\x01\0\x01\0\0");
    v.extend_from_slice(&[0xFF, 0xC0, 0x00, 0x11, 0x08]);
    v.extend_from_slice(&height.to_be_bytes());
    v.extend_from_slice(&width.to_be_bytes());
    v.extend_from_slice(&[3, 1, 0x22, 0, 2, 0x11, 1, 3, 0x11, 1, 0xFF, 0xD9]);
    v
}

/// Every synthetic row `spec` draws (none is expected to fail).
pub fn synth(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    spec: SyntheticSpec,
) -> Vec<SyntheticRow> {
    synthetic_rows(model, scheme, spec)
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

/// A CSV file as one map (column name → cell) per record.
pub fn read_csv(path: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            header
                .iter()
                .cloned()
                .zip(rec.unwrap().iter().map(String::from))
                .collect()
        })
        .collect()
}
