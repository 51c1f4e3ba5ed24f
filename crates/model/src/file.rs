//! The project's own model file (layout documented on [`MODEL_FILE_MAGIC`]).

use std::path::Path;

use sha2::{Digest, Sha256};

use crate::error::{ModelError, ModelFileProblem};
use crate::model::{MorphableModel, Provenance, SigmaMeaning};
use crate::release::hex;
use crate::scheme::LandmarkScheme;

/// The magic bytes that open a project model file.
///
/// The file layout (all integers little-endian):
///
/// | bytes | content |
/// | --- | --- |
/// | 8 | magic `CAFMMODL` |
/// | 4 | format version (u32), currently [`MODEL_FILE_VERSION`] |
/// | 8 | body length in bytes (u64) |
/// | 32 | SHA-256 of the body |
/// | body | bincode 2 (standard config, serde) of mean, basis, σ, triangles, schemes, provenance, σ's meaning |
///
/// Nothing may follow the body. Floats are stored as their IEEE bits, so a round trip is
/// bit-exact.
pub const MODEL_FILE_MAGIC: [u8; 8] = *b"CAFMMODL";
/// The format version this build writes and the newest it reads.
pub const MODEL_FILE_VERSION: u32 = 1;

const HEADER_LEN: usize = 8 + 4 + 8 + 32;

#[derive(serde::Serialize, serde::Deserialize)]
struct Body {
    mean: Vec<[f64; 3]>,
    basis: Vec<f64>,
    sigma: Vec<f64>,
    triangles: Vec<[u32; 3]>,
    schemes: Vec<LandmarkScheme>,
    provenance: Provenance,
    sigma_meaning: SigmaMeaning,
}

fn file_err(path: &Path, problem: ModelFileProblem) -> ModelError {
    ModelError::ModelFile {
        path: path.to_path_buf(),
        problem,
    }
}

fn le_u32(b: &[u8]) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(b);
    u32::from_le_bytes(a)
}

fn le_u64(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(b);
    u64::from_le_bytes(a)
}

/// Decodes the body with a byte limit a small multiple of its length: bincode allocates
/// a string or vector of the length the body claims before reading it, so without a
/// limit a forged length (behind a correct checksum, which anyone can compute) would
/// allocate terabytes. Decoded data is at most 12 bytes per encoded byte (a `u32`
/// triangle index can be one varint byte), so 16× leaves room for every real file.
fn decode_body(body: &[u8]) -> Result<(Body, usize), bincode::error::DecodeError> {
    fn with<const L: usize>(body: &[u8]) -> Result<(Body, usize), bincode::error::DecodeError> {
        bincode::serde::decode_from_slice(body, bincode::config::standard().with_limit::<L>())
    }
    match body.len() {
        n if n <= 1 << 20 => with::<{ 16 << 20 }>(body),
        n if n <= 16 << 20 => with::<{ 256 << 20 }>(body),
        n if n <= 256 << 20 => with::<{ 4 << 30 }>(body),
        _ => with::<{ 64 << 30 }>(body),
    }
}

/// What a bincode decode error means for a model file, in words (bincode's own
/// `Display` prints Rust debug text such as `UnexpectedEnd { additional: 1 }`).
fn describe_decode_error(e: &bincode::error::DecodeError) -> String {
    use bincode::error::DecodeError as E;
    match e {
        E::UnexpectedEnd { additional } => {
            format!("it ends {additional} byte(s) before its content does (truncated or forged)")
        }
        E::LimitExceeded => {
            "a length stored in it is larger than the file could hold (forged or corrupt)"
                .to_string()
        }
        E::InvalidIntegerType { .. } | E::OutsideUsizeRange(_) => {
            "an integer stored in it is out of range (corrupt)".to_string()
        }
        E::UnexpectedVariant { found, .. } => {
            format!("an enumeration stored in it has no variant {found} (corrupt or newer)")
        }
        E::Utf8 { .. } | E::InvalidCharEncoding(_) => {
            "a name or description stored in it is not valid UTF-8 (corrupt)".to_string()
        }
        E::InvalidBooleanValue(b) => format!("a flag stored in it is {b}, not 0 or 1 (corrupt)"),
        E::OtherString(m) => format!("{m} (corrupt)"),
        E::Other(m) => format!("{m} (corrupt)"),
        other => format!("it does not decode ({other})"),
    }
}

impl MorphableModel {
    /// Reads the project's model file (layout at [`MODEL_FILE_MAGIC`]: magic, version,
    /// body length, SHA-256, bincode body) and re-validates the arrays and schemes.
    ///
    /// The provenance keeps the stored description; `path` becomes this file and `sha256`
    /// the hash of this file's bytes (what was actually loaded).
    pub fn read_model_file(path: &Path) -> Result<Self, ModelError> {
        let bytes = crate::npy::read_bytes(path)?;
        Self::from_model_file_bytes(path, &bytes)
    }

    /// [`read_model_file`](Self::read_model_file) on a file's bytes held in memory;
    /// `path` names the file in errors and in the provenance. Every check of the file
    /// runs here, so no byte sequence makes it panic or allocate more than a small
    /// multiple of its length. The entry point of the model-file fuzz target.
    pub fn from_model_file_bytes(path: &Path, bytes: &[u8]) -> Result<Self, ModelError> {
        let short = ModelFileProblem::TruncatedHeader {
            bytes: bytes.len(),
            header: HEADER_LEN,
        };
        if bytes.len() < MODEL_FILE_MAGIC.len() && MODEL_FILE_MAGIC.starts_with(bytes) {
            return Err(file_err(path, short));
        }
        if bytes.len() < MODEL_FILE_MAGIC.len() || bytes[..8] != MODEL_FILE_MAGIC {
            return Err(file_err(path, ModelFileProblem::NotAModelFile));
        }
        if bytes.len() < HEADER_LEN {
            return Err(file_err(path, short));
        }
        let version = le_u32(&bytes[8..12]);
        if version > MODEL_FILE_VERSION {
            return Err(file_err(
                path,
                ModelFileProblem::NewerVersion {
                    version,
                    supported: MODEL_FILE_VERSION,
                },
            ));
        }
        if version == 0 {
            return Err(file_err(path, ModelFileProblem::ZeroVersion));
        }
        let len = le_u64(&bytes[12..20]);
        let checksum = &bytes[20..52];
        let body = &bytes[HEADER_LEN..];
        let found = body.len() as u64;
        if found < len {
            return Err(file_err(
                path,
                ModelFileProblem::TruncatedBody {
                    announced: len,
                    found,
                },
            ));
        }
        if found > len {
            return Err(file_err(
                path,
                ModelFileProblem::TrailingBytes {
                    extra: found - len,
                    announced: len,
                },
            ));
        }
        let digest = Sha256::digest(body);
        if digest.as_slice() != checksum {
            return Err(file_err(
                path,
                ModelFileProblem::Checksum {
                    stored: hex(checksum),
                    computed: hex(&digest),
                },
            ));
        }
        let (decoded, used) = decode_body(body).map_err(|e| {
            file_err(
                path,
                ModelFileProblem::Decode {
                    reason: describe_decode_error(&e),
                },
            )
        })?;
        if used != body.len() {
            return Err(file_err(
                path,
                ModelFileProblem::UnusedBytes {
                    bytes: body.len() - used,
                },
            ));
        }
        let provenance = Provenance {
            description: decoded.provenance.description,
            path: Some(path.to_path_buf()),
            sha256: Some(hex(&Sha256::digest(bytes))),
        };
        let mut model = MorphableModel::new(
            decoded.mean,
            decoded.basis,
            decoded.sigma,
            decoded.triangles,
            provenance,
        )
        .map_err(|e| file_err(path, ModelFileProblem::InvalidArrays(Box::new(e))))?
        .with_sigma_meaning(decoded.sigma_meaning);
        for scheme in decoded.schemes {
            model
                .add_scheme(scheme)
                .map_err(|e| file_err(path, ModelFileProblem::InvalidScheme(Box::new(e))))?;
        }
        Ok(model)
    }

    /// The complete model file as bytes (see [`MorphableModel::write_model_file`]).
    pub fn to_model_file_bytes(&self) -> Result<Vec<u8>, ModelError> {
        let body = Body {
            mean: self.mean.clone(),
            basis: self.basis.clone(),
            sigma: self.sigma.clone(),
            triangles: self.triangles.clone(),
            schemes: self.schemes.clone(),
            provenance: self.provenance.clone(),
            sigma_meaning: self.sigma_meaning,
        };
        let body =
            bincode::serde::encode_to_vec(&body, bincode::config::standard()).map_err(|e| {
                ModelError::ModelFile {
                    path: self.provenance.path.clone().unwrap_or_default(),
                    problem: ModelFileProblem::Encode {
                        message: e.to_string(),
                    },
                }
            })?;
        let mut out = Vec::with_capacity(HEADER_LEN + body.len());
        out.extend_from_slice(&MODEL_FILE_MAGIC);
        out.extend_from_slice(&MODEL_FILE_VERSION.to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&Sha256::digest(&body));
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// Writes the project's model file atomically (`cafm-atomic`): into a temporary file in
    /// the target's folder, then renamed over `path`, so readers never see a partial file; a
    /// symlink, device, FIFO or folder at `path` is refused.
    pub fn write_model_file(&self, path: &Path) -> Result<(), ModelError> {
        let bytes = self.to_model_file_bytes().map_err(|e| match e {
            ModelError::ModelFile { problem, .. } => file_err(path, problem),
            other => other,
        })?;
        cafm_atomic::write(path, &bytes).map_err(|e| {
            let (path, source) = e.into_parts();
            ModelError::Io { path, source }
        })
    }
}
