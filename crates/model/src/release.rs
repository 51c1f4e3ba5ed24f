//! Loading the released CAFM folder (`meanFace.npy`, `PCA.npy`, `shapeEV.npy`, `mesh.npy`).

use std::path::Path;

use sha2::{Digest, Sha256};

use crate::error::ModelError;
use crate::model::{MorphableModel, Provenance, SigmaMeaning};
use crate::npy::{check_finite, parse_f64, parse_int, read_bytes};
use crate::scheme::LandmarkScheme;

/// The release files, in the order they are hashed for [`Provenance::sha256`].
pub const CAFM_RELEASE_FILES: [&str; 4] = ["meanFace.npy", "PCA.npy", "shapeEV.npy", "mesh.npy"];

/// Number of vertices of the CAFM topology the built-in schemes are defined on.
pub const CAFM_VERTEX_COUNT: usize = 1256;

fn npy_err(path: &Path, message: String) -> ModelError {
    ModelError::Npy {
        path: path.to_path_buf(),
        message,
    }
}

/// A release array of shape `found` where `expected` (in words) was needed.
fn shape_err(path: &Path, expected: String, found: &[u64]) -> ModelError {
    ModelError::ArrayShape {
        path: path.to_path_buf(),
        expected,
        found: found.to_vec(),
    }
}

impl MorphableModel {
    /// Loads the released CAFM folder: `meanFace.npy` float64 `(1, 3n)` (or `(3n,)`),
    /// `PCA.npy` float64 `(K, 3n)` with one component per row, `shapeEV.npy` float64
    /// `(K, 1)` or `(K,)` holding σ, and `mesh.npy` int32 (or int64) `(T, 3)` with 0-based
    /// indices. All must be little-endian and C order; the files must agree with each
    /// other, be finite, have σ > 0 and triangle indices `< n`.
    ///
    /// When the release has the CAFM topology ([`CAFM_VERTEX_COUNT`] vertices) the model
    /// carries the built-in `cafm13` and `cat9` schemes ([`LandmarkScheme::cafm13`],
    /// [`LandmarkScheme::cat9`]); other vertex counts load without schemes.
    pub fn load_cafm_release(dir: &Path) -> Result<Self, ModelError> {
        let paths = CAFM_RELEASE_FILES.map(|f| dir.join(f));
        let mut bytes: [Vec<u8>; 4] = Default::default();
        for (b, p) in bytes.iter_mut().zip(&paths) {
            *b = read_bytes(p)?;
        }
        let [mean, pca, ev, mesh] = &bytes;
        Self::release_from_parts(Some(dir), &paths, [mean, pca, ev, mesh])
    }

    /// [`load_cafm_release`](Self::load_cafm_release) on the four files' bytes held in
    /// memory (`meanFace.npy`, `PCA.npy`, `shapeEV.npy`, `mesh.npy`, in that order), with
    /// the same checks; errors name the files by their release names. The entry point
    /// of the `.npy` fuzz target.
    pub fn from_cafm_release_bytes(
        mean_face: &[u8],
        pca: &[u8],
        shape_ev: &[u8],
        mesh: &[u8],
    ) -> Result<Self, ModelError> {
        let paths = CAFM_RELEASE_FILES.map(std::path::PathBuf::from);
        Self::release_from_parts(None, &paths, [mean_face, pca, shape_ev, mesh])
    }

    fn release_from_parts(
        dir: Option<&Path>,
        paths: &[std::path::PathBuf; 4],
        bytes: [&[u8]; 4],
    ) -> Result<Self, ModelError> {
        let [mean_path, pca_path, ev_path, mesh_path] = paths;
        let mean = parse_f64(mean_path, bytes[0])?;
        let n3 = match mean.shape.as_slice() {
            [1, m] | [m] => *m,
            s => {
                return Err(shape_err(mean_path, "(1, 3n)".into(), s));
            }
        };
        if n3 == 0 || n3 % 3 != 0 {
            return Err(npy_err(
                mean_path,
                format!(
                    "expected 3n interleaved coordinates (a positive multiple of 3), found {n3}"
                ),
            ));
        }
        check_finite(mean_path, &mean.data)?;

        let pca = parse_f64(pca_path, bytes[1])?;
        let k = match pca.shape.as_slice() {
            [k, m] if *m == n3 && *k > 0 => *k,
            s => {
                let expected = format!(
                    "(K, {n3}) with K ≥ 1 (one component per row, as many columns as {} has)",
                    CAFM_RELEASE_FILES[0]
                );
                return Err(shape_err(pca_path, expected, s));
            }
        };
        check_finite(pca_path, &pca.data)?;

        let ev = parse_f64(ev_path, bytes[2])?;
        match ev.shape.as_slice() {
            [m, 1] | [m] if *m == k => {}
            s => {
                let expected = format!(
                    "({k}, 1) or ({k},) (one σ per row of {})",
                    CAFM_RELEASE_FILES[1]
                );
                return Err(shape_err(ev_path, expected, s));
            }
        }
        check_finite(ev_path, &ev.data)?;
        if let Some((i, s)) = ev.data.iter().enumerate().find(|(_, s)| **s <= 0.0) {
            return Err(ModelError::NonPositiveSigma {
                path: ev_path.clone(),
                index: i,
                value: *s,
            });
        }

        let mesh = parse_int(mesh_path, bytes[3])?;
        match mesh.shape.as_slice() {
            [t, 3] if *t > 0 => {}
            s => {
                return Err(shape_err(mesh_path, "(T, 3) with T ≥ 1".into(), s));
            }
        }
        let n = n3 / 3;
        let mut triangles = Vec::with_capacity(mesh.data.len() / 3);
        for (t, tri) in mesh.data.chunks_exact(3).enumerate() {
            let mut out = [0u32; 3];
            for (o, &i) in out.iter_mut().zip(tri) {
                if i < 0 {
                    return Err(ModelError::NegativeTriangleIndex {
                        path: mesh_path.clone(),
                        triangle: t,
                        index: i,
                    });
                }
                if i as u64 >= n {
                    return Err(ModelError::TriangleIndex {
                        path: mesh_path.clone(),
                        triangle: t,
                        index: i,
                        vertices: n as usize,
                    });
                }
                *o = i as u32;
            }
            triangles.push(out);
        }

        let mut hasher = Sha256::new();
        for b in bytes {
            hasher.update(b);
        }
        let provenance = Provenance {
            description: "CAFM release".to_string(),
            path: dir.map(Path::to_path_buf),
            sha256: Some(hex(&hasher.finalize())),
        };
        let mean_v = mean
            .data
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let mut model = MorphableModel::new(mean_v, pca.data, ev.data, triangles, provenance)?
            .with_sigma_meaning(SigmaMeaning::RegulariserScale);
        if model.vertex_count() == CAFM_VERTEX_COUNT {
            for scheme in [LandmarkScheme::cafm13(), LandmarkScheme::cat9()] {
                model.add_scheme(scheme)?;
            }
        }
        Ok(model)
    }
}

/// Lower-case hex of a digest.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
