//! Helpers shared by the integration tests: tiny hand-made release folders and the
//! real model (through `CAFM_MODEL_DIR`).
#![allow(dead_code)]

use npyz::WriterBuilder;

/// `.npy` bytes for `data` with the given dtype string, shape and order.
pub fn npy<T: npyz::Serialize>(dtype: &str, shape: &[u64], data: &[T], fortran: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let order = if fortran {
        npyz::Order::Fortran
    } else {
        npyz::Order::C
    };
    let mut w = npyz::WriteOptions::<T>::new()
        .dtype(npyz::DType::Plain(dtype.parse().expect("dtype string")))
        .shape(shape)
        .order(order)
        .writer(&mut out)
        .begin_nd()
        .expect("npy header");
    for x in data {
        w.push(x).expect("npy element");
    }
    w.finish().expect("npy finish");
    out
}

/// A tetrahedron model: n = 4 vertices, K = 2 components, 4 outward triangles.
pub struct Release {
    pub mean: Vec<u8>,
    pub pca: Vec<u8>,
    pub ev: Vec<u8>,
    pub mesh: Vec<u8>,
}

pub const MEAN: [f64; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
pub const PCA: [f64; 24] = [
    0.5, -0.25, 0.125, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3, -0.7, 0.0, 0.9, //
    3.0, 1.0, -1.0, 0.0, 0.0, 0.0, -2.5, 0.75, 1.5, 0.01, -0.02, 0.03,
];
pub const EV: [f64; 2] = [0.5, 2.0];
pub const MESH: [i32; 12] = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];

impl Release {
    pub fn valid() -> Self {
        Release {
            mean: npy("<f8", &[1, 12], &MEAN, false),
            pca: npy("<f8", &[2, 12], &PCA, false),
            ev: npy("<f8", &[2, 1], &EV, false),
            mesh: npy("<i4", &[4, 3], &MESH, false),
        }
    }

    /// Writes the four files into a fresh temporary folder.
    pub fn write(&self) -> tempfile::TempDir {
        let dir = tempfile::tempdir().expect("temp dir");
        for (name, bytes) in [
            ("meanFace.npy", &self.mean),
            ("PCA.npy", &self.pca),
            ("shapeEV.npy", &self.ev),
            ("mesh.npy", &self.mesh),
        ] {
            std::fs::write(dir.path().join(name), bytes).expect("write npy");
        }
        dir
    }
}

/// Reads a float64 `.npy` independently of the crate (npyz only, C order assumed).
pub fn read_f64(path: &std::path::Path) -> (Vec<u64>, Vec<f64>) {
    let bytes = std::fs::read(path).expect("read npy");
    let f = npyz::NpyFile::new(&bytes[..]).expect("npy header");
    assert_eq!(f.order(), npyz::Order::C);
    let shape = f.shape().to_vec();
    (shape, f.into_vec::<f64>().expect("npy data"))
}
