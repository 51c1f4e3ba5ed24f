//! The expected size of a run's outputs, known before anything is written, so a run that
//! cannot fit on the disk fails at once instead of after an hour with a full disk.

use std::io::Read;
use std::path::Path;

use cafm_mesh::{MeshFormat, TriMesh};
use cafm_model::MorphableModel;

use crate::error::{DatasetError, human_bytes};
use crate::names::{
    CAFM_FILES, LANDMARKS_FILE, MESHES_DIR, OVERLAYS_DIR, PARAMS_FILE, PROJECTED_FILE,
    SUMMARY_FILE, TEXTURES_DIR, VERTEX_SIGMA_FILE,
};
use crate::options::{OverlayFormat, RunOptions};

/// Bytes of a float in the CSV outputs: Rust's shortest round-trip text is at most 24
/// characters (`-1.2345678901234567e-300`), typically about 19; plus the comma.
const CSV_FLOAT: u64 = 22;
/// Bytes of an image name and status cells in a CSV row (the input's names are not read
/// ahead; the real CAT and cafm15 names are 20–40 characters).
const CSV_NAME: u64 = 48;
/// Space a file takes at least on a typical file system (one 4 KiB block).
const BLOCK: u64 = 4096;
/// `summary.json` without failures.
const FIXED: u64 = 16 * 1024;
/// One overlay PNG (the 200 CAT photos' overlays average 0.57 MB).
const OVERLAY_BYTES: u64 = 600_000;
/// One overlay JPEG at [`crate::OVERLAY_JPEG_QUALITY`] (`--overlay-format jpeg`): measured
/// on the overlays of the 200 CAT photos (`CAFM_CAT9_PHOTOS_DIR`, `fit-dataset --outputs
/// params,overlays --overlay-format jpeg`): 87.2 kB on average (17.44 MB for 200), against
/// 562 kB for their PNGs; rounded up.
const OVERLAY_JPEG_BYTES: u64 = 90_000;
/// The fixed-length header of every `.npy` file written.
const NPY_HEADER: u64 = crate::npy::HEADER_LEN as u64;

/// The expected size of one output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FileEstimate {
    /// The output's name in the output folder (`meshes/` for the mesh folder).
    pub name: String,
    /// Expected bytes.
    pub bytes: u64,
}

/// The expected size of a run's outputs: rows × bytes per row for each output (exact for the
/// `.npy` arrays, from one written mesh for `meshes/`, from the widest float text for the CSV
/// files), rows counted (a `cat9` folder) or estimated from the input's size and the length of
/// its first lines.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputEstimate {
    /// The rows the estimate is for.
    pub rows: u64,
    /// Whether `rows` is a count (`true`) or estimated from the input's size.
    pub rows_exact: bool,
    /// Each output.
    pub files: Vec<FileEstimate>,
    /// The sum, in bytes.
    pub total: u64,
}

impl OutputEstimate {
    /// One line for the user: `expected output size: about 2.7 GB for 44800 rows (…)`.
    pub fn describe(&self) -> String {
        let mut parts: Vec<(u64, &str)> = self
            .files
            .iter()
            .map(|f| (f.bytes, f.name.as_str()))
            .collect();
        parts.sort_by_key(|p| std::cmp::Reverse(p.0));
        let largest: Vec<String> = parts
            .iter()
            .take(3)
            .map(|(b, n)| format!("{n} {}", human_bytes(*b)))
            .collect();
        format!(
            "expected output size: about {} for {}{} rows ({})",
            human_bytes(self.total),
            if self.rows_exact { "" } else { "about " },
            self.rows,
            largest.join(", ")
        )
    }
}

/// The rows of a landmark file, estimated from its size and the mean length of its first
/// 64 KiB of lines (the header counted as a row: a small over-estimate). `None` when it
/// cannot be read.
pub(crate) fn estimate_csv_rows(path: &Path) -> Option<u64> {
    let meta = std::fs::metadata(path).ok()?;
    // Only a regular file can be read twice: bytes taken from a pipe here would be lost to
    // the reader that fits them.
    if !meta.is_file() {
        return None;
    }
    let size = meta.len();
    let mut head = Vec::with_capacity(1 << 16);
    std::fs::File::open(path)
        .ok()?
        .take(1 << 16)
        .read_to_end(&mut head)
        .ok()?;
    let lines = head.iter().filter(|&&b| b == b'\n').count() as u64;
    if head.len() as u64 == size {
        // All of it was read: count, with a last line without a newline.
        return Some(lines + u64::from(head.last().is_some_and(|&b| b != b'\n')));
    }
    let mean = (head.len() as u64).div_ceil(lines.max(1));
    Some(size.div_ceil(mean.max(1)))
}

/// What a run with these outputs writes for `rows` rows.
pub(crate) fn estimate(
    model: &MorphableModel,
    scheme_len: usize,
    options: &RunOptions,
    rows: u64,
    rows_exact: bool,
) -> OutputEstimate {
    let outputs = &options.outputs;
    let texture_size = options.texture_size;
    let n = model.vertex_count() as u64;
    let k = model.component_count() as u64;
    let mut files = Vec::new();
    // image, status, reason, 21 numeric columns and image_height/height_source, K alphas.
    files.push((
        PARAMS_FILE.to_string(),
        rows * (CSV_NAME + (23 + k) * CSV_FLOAT),
    ));
    if !options.fit.loss.is_squared() {
        // `loss_objective`.
        files[0].1 += rows * CSV_FLOAT;
    }
    if outputs.projected {
        files.push((PROJECTED_FILE.to_string(), NPY_HEADER + rows * 16 * n));
    }
    if outputs.landmarks {
        files.push((
            LANDMARKS_FILE.to_string(),
            rows * (CSV_NAME + (2 * scheme_len as u64 + 1) * CSV_FLOAT),
        ));
    }
    if outputs.cafm {
        let per_row = [8, 72, 24, 24, 24 * n, 24 * n];
        for (name, b) in CAFM_FILES.iter().zip(per_row) {
            files.push((name.to_string(), NPY_HEADER + rows * b));
        }
    }
    if outputs.uncertainty {
        // One f64 per vertex and row; five more numeric columns in params.csv.
        files.push((VERTEX_SIGMA_FILE.to_string(), NPY_HEADER + rows * 8 * n));
        files[0].1 += rows * 5 * CSV_FLOAT;
    }
    if let Some(format) = outputs.meshes {
        let per_mesh = mesh_bytes(model, format).div_ceil(BLOCK) * BLOCK;
        files.push((format!("{MESHES_DIR}/"), rows * per_mesh));
    }
    if outputs.overlays {
        // An overlay PNG of a CAT photo (about 500 × 375) is 0.57 MB on average, plus a
        // contact sheet of at most 64 thumbnails (always PNG). Rows without a photo are PNG
        // in either format; a run is estimated as if every row had one.
        let per_row = match options.overlay_format {
            OverlayFormat::Png => OVERLAY_BYTES,
            OverlayFormat::Jpeg => OVERLAY_JPEG_BYTES,
        };
        files.push((format!("{OVERLAYS_DIR}/"), rows * per_row + (8 << 20)));
    }
    if outputs.texture {
        // An RGBA PNG of a texture: half its raw size, which the fills' smooth colour keeps
        // it under; textured GLB and OBJ meshes carry (or sit beside) a copy.
        let png = 2 * u64::from(texture_size) * u64::from(texture_size);
        files.push((format!("{TEXTURES_DIR}/"), rows * png));
        if let Some(last) = files.iter_mut().find(|f| f.0 == format!("{MESHES_DIR}/")) {
            last.1 += rows * png;
        }
    }
    files.push((SUMMARY_FILE.to_string(), FIXED));
    let files: Vec<FileEstimate> = files
        .into_iter()
        .map(|(name, bytes)| FileEstimate { name, bytes })
        .collect();
    let total = files.iter().map(|f| f.bytes).sum();
    OutputEstimate {
        rows,
        rows_exact,
        files,
        total,
    }
}

/// The size of the mean shape written in `format`: a fitted shape has the same counts and
/// numbers of about the same length.
fn mesh_bytes(model: &MorphableModel, format: MeshFormat) -> u64 {
    let mesh = TriMesh {
        positions: model.mean().to_vec(),
        triangles: model.triangles().to_vec(),
    };
    let mut buf: Vec<u8> = Vec::new();
    let written = match format {
        MeshFormat::Obj => cafm_mesh::write_obj_to(&mut buf, &mesh),
        MeshFormat::PlyAscii => cafm_mesh::write_ply_to(&mut buf, &mesh, false),
        MeshFormat::PlyBinary => cafm_mesh::write_ply_to(&mut buf, &mesh, true),
        MeshFormat::Glb => cafm_mesh::write_glb_to(&mut buf, &mesh),
        // A format added later: a generous per-vertex bound.
        #[allow(unreachable_patterns, reason = "MeshFormat may gain variants")]
        _ => return 64 * (mesh.positions.len() + mesh.triangles.len()) as u64,
    };
    match written {
        Ok(()) => buf.len() as u64,
        Err(_) => 64 * (mesh.positions.len() + mesh.triangles.len()) as u64,
    }
}

/// Free space for this user on the file system of `dir` (or of its nearest existing
/// ancestor, when `dir` does not exist yet). Uses `fs4` (statvfs without `unsafe`).
pub(crate) fn available_space(dir: &Path) -> std::io::Result<u64> {
    let mut p = dir;
    loop {
        if p.exists() {
            return fs4::available_space(p);
        }
        match p.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => p = parent,
            _ => return fs4::available_space("."),
        }
    }
}

/// Estimates the outputs of a run (`rows` when known, else from the landmark file's size) and
/// fails with [`DatasetError::DiskSpace`] when the disk holding `out` has less free space,
/// counting what the leftovers of killed runs in `out` would free.
pub(crate) fn check_space(
    model: &MorphableModel,
    scheme_len: usize,
    options: &RunOptions,
    rows: Option<u64>,
) -> Result<OutputEstimate, DatasetError> {
    let (landmarks, out) = (&options.landmarks, &options.out);
    let (rows, exact) = match rows {
        Some(r) => (r, true),
        None => (estimate_csv_rows(landmarks).unwrap_or(0), false),
    };
    let expected = estimate(model, scheme_len, options, rows, exact);
    let free = available_space(out).map_err(|e| DatasetError::io(out, e))?;
    let reclaimable: u64 = crate::generation::leftovers(out)
        .iter()
        .map(|(_, b)| b)
        .sum();
    let available = free.saturating_add(reclaimable);
    if available < expected.total {
        return Err(DatasetError::DiskSpace {
            path: out.to_path_buf(),
            needed: expected.total,
            available,
        });
    }
    Ok(expected)
}
