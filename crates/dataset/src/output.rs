//! Output files of a run, each written under a temporary name in the run's generation folder
//! and renamed into place by [`Writers::commit`] only once the whole run has succeeded; the
//! generation then becomes visible as a whole (`generation.rs`, `commit.rs`).

use std::collections::HashSet;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use cafm_atomic::AtomicFile;
use cafm_mesh::{MeshFormat, TriMesh};

use crate::error::DatasetError;
use crate::failpoint::Failpoint;
use crate::names::{
    CAFM_FILES, LANDMARKS_FILE, MESHES_DIR, OVERLAYS_DIR, PARAMS_FILE, PROJECTED_FILE,
    SUMMARY_FILE, SWAPS_FILE, TEXTURES_DIR, VERTEX_SIGMA_FILE,
};
use crate::npy::NpyWriter;

/// Shortest round-trip text of a float (Rust's `{:?}`: `3000.0`, `0.1`, `1e-7`).
#[cfg(test)]
pub(crate) fn num(x: f64) -> String {
    format!("{x:?}")
}

/// A CSV field, quoted when it holds a comma, quote or line break.
pub(crate) fn push_field(line: &mut String, text: &str) {
    if text.contains([',', '"', '\n', '\r']) {
        line.push('"');
        line.push_str(&text.replace('"', "\"\""));
        line.push('"');
    } else {
        line.push_str(text);
    }
}

/// Appends a float's shortest round-trip text, laid out as Rust's `{:?}` (`3000.0`, `0.1`,
/// `1e-7`).
///
/// Where `{:?}` prints plain decimals (0 and 1e-4 ≤ |x| < 1e16: every pose and α value in
/// practice) zmij writes it, as it is several times faster and formatting is a large part of
/// a `Paper` run; outside that range the two lay out exponents differently and `{:?}`
/// itself writes the value. The digits are the shortest
/// that read back to the same f64 either way; only an exact tie between two shortest
/// candidates (values above 1e8 that are multiples of a power of two) may end in the
/// other candidate's last digit, as zmij rounds half to even and `{:?}` half up.
pub(crate) fn push_num(line: &mut String, x: f64) {
    let a = x.abs();
    if a == 0.0 || (1e-4..1e16).contains(&a) {
        line.push_str(zmij::Buffer::new().format_finite(x));
    } else {
        let _ = write!(line, "{x:?}");
    }
}

/// One row of the reference's arrays (see the crate docs for the shapes).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CafmRow {
    pub scale: f64,
    pub rotation: [f64; 9],
    pub angles: [f64; 3],
    pub translation: [f64; 3],
    pub generated: Vec<f64>,
    pub transformed: Vec<f64>,
}

type TempWriter = AtomicFile;

fn temp_in(dir: &Path, name: &str) -> Result<TempWriter, DatasetError> {
    Ok(AtomicFile::create(&dir.join(name))?)
}

/// All open outputs of one run, written into its generation folder (see `generation.rs`).
pub(crate) struct Writers {
    out: PathBuf,
    params: TempWriter,
    projected: Option<NpyWriter<TempWriter>>,
    landmarks: Option<TempWriter>,
    cafm: Option<Vec<NpyWriter<TempWriter>>>,
    meshes: Option<(PathBuf, MeshFormat)>,
    vertex_sigma: Option<NpyWriter<TempWriter>>,
    overlays: Option<PathBuf>,
    textures: Option<PathBuf>,
    swaps: Option<TempWriter>,
}

/// Which optional outputs to open and the array sizes they need.
pub(crate) struct WriterSpec<'a> {
    pub params_header: &'a str,
    pub projected_vertices: Option<usize>,
    pub landmarks_header: Option<&'a str>,
    pub cafm_vertices: Option<usize>,
    pub meshes: Option<MeshFormat>,
    pub vertex_sigma_vertices: Option<usize>,
    pub overlays: bool,
    pub textures: bool,
    /// `swaps.csv`'s header (`check_swaps`).
    pub swaps_header: Option<&'a str>,
}

impl WriterSpec<'_> {
    /// The top-level names the run will publish (a folder with a trailing `/`), `summary.json`
    /// last.
    pub(crate) fn names(&self) -> Vec<String> {
        let mut names = vec![PARAMS_FILE.to_string()];
        if self.projected_vertices.is_some() {
            names.push(PROJECTED_FILE.into());
        }
        if self.landmarks_header.is_some() {
            names.push(LANDMARKS_FILE.into());
        }
        if self.cafm_vertices.is_some() {
            names.extend(CAFM_FILES.iter().map(|n| n.to_string()));
        }
        if self.vertex_sigma_vertices.is_some() {
            names.push(VERTEX_SIGMA_FILE.into());
        }
        if self.swaps_header.is_some() {
            names.push(SWAPS_FILE.into());
        }
        if self.meshes.is_some() {
            names.push(format!("{MESHES_DIR}/"));
        }
        if self.overlays {
            names.push(format!("{OVERLAYS_DIR}/"));
        }
        if self.textures {
            names.push(format!("{TEXTURES_DIR}/"));
        }
        names.push(SUMMARY_FILE.into());
        names
    }
}

impl Writers {
    /// Opens every output in `dir` (a fresh generation folder).
    pub(crate) fn create(dir: &Path, spec: &WriterSpec<'_>) -> Result<Self, DatasetError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |e| DatasetError::io(path, e)
        };
        let out = dir;
        let mut params = temp_in(out, PARAMS_FILE)?;
        params
            .write_all(spec.params_header.as_bytes())
            .map_err(io(&out.join(PARAMS_FILE)))?;
        let projected = match spec.projected_vertices {
            Some(n) => Some(
                NpyWriter::new(temp_in(out, PROJECTED_FILE)?, &[n, 2])
                    .map_err(io(&out.join(PROJECTED_FILE)))?,
            ),
            None => None,
        };
        let landmarks = match spec.landmarks_header {
            Some(header) => {
                let mut w = temp_in(out, LANDMARKS_FILE)?;
                w.write_all(header.as_bytes())
                    .map_err(io(&out.join(LANDMARKS_FILE)))?;
                Some(w)
            }
            None => None,
        };
        let cafm = match spec.cafm_vertices {
            Some(n) => {
                let inner: [&[usize]; 6] = [&[], &[3, 3], &[3], &[3], &[3 * n, 1], &[n, 3]];
                let mut ws = Vec::with_capacity(6);
                for (name, inner) in CAFM_FILES.iter().zip(inner) {
                    ws.push(
                        NpyWriter::new(temp_in(out, name)?, inner).map_err(io(&out.join(name)))?,
                    );
                }
                Some(ws)
            }
            None => None,
        };
        let meshes = match spec.meshes {
            Some(format) => {
                let d = out.join(MESHES_DIR);
                std::fs::create_dir(&d).map_err(|e| DatasetError::io(&d, e))?;
                Some((d, format))
            }
            None => None,
        };
        let vertex_sigma = match spec.vertex_sigma_vertices {
            Some(n) => Some(
                NpyWriter::new(temp_in(out, VERTEX_SIGMA_FILE)?, &[n])
                    .map_err(io(&out.join(VERTEX_SIGMA_FILE)))?,
            ),
            None => None,
        };
        let overlays = if spec.overlays {
            let d = out.join(OVERLAYS_DIR);
            std::fs::create_dir(&d).map_err(|e| DatasetError::io(&d, e))?;
            Some(d)
        } else {
            None
        };
        let textures = if spec.textures {
            let d = out.join(TEXTURES_DIR);
            std::fs::create_dir(&d).map_err(|e| DatasetError::io(&d, e))?;
            Some(d)
        } else {
            None
        };
        let swaps = match spec.swaps_header {
            Some(header) => {
                let mut w = temp_in(out, SWAPS_FILE)?;
                w.write_all(header.as_bytes())
                    .map_err(io(&out.join(SWAPS_FILE)))?;
                Some(w)
            }
            None => None,
        };
        Ok(Self {
            textures,
            swaps,
            out: out.to_path_buf(),
            params,
            projected,
            landmarks,
            cafm,
            meshes,
            vertex_sigma,
            overlays,
        })
    }

    /// The folder overlays go to.
    #[cfg(feature = "overlays")]
    pub(crate) fn overlay_dir(&self) -> Option<&Path> {
        self.overlays.as_deref()
    }

    /// The folder textures go to.
    #[cfg(feature = "texture")]
    pub(crate) fn texture_dir(&self) -> Option<&Path> {
        self.textures.as_deref()
    }

    /// The folder meshes go to, and their format.
    pub(crate) fn mesh_dir(&self) -> Option<(&Path, MeshFormat)> {
        self.meshes.as_ref().map(|(d, f)| (d.as_path(), *f))
    }

    pub(crate) fn write_params(&mut self, line: &str) -> Result<(), DatasetError> {
        let path = self.out.join(PARAMS_FILE);
        self.params
            .write_all(line.as_bytes())
            .map_err(|e| DatasetError::io(path, e))
    }

    pub(crate) fn write_landmarks(&mut self, line: &str) -> Result<(), DatasetError> {
        if let Some(w) = &mut self.landmarks {
            w.write_all(line.as_bytes())
                .map_err(|e| DatasetError::io(self.out.join(LANDMARKS_FILE), e))?;
        }
        Ok(())
    }

    /// Appends a line to `swaps.csv` (when the run writes it).
    pub(crate) fn write_swap(&mut self, line: &str) -> Result<(), DatasetError> {
        if let Some(w) = &mut self.swaps {
            w.write_all(line.as_bytes())
                .map_err(|e| DatasetError::io(self.out.join(SWAPS_FILE), e))?;
        }
        Ok(())
    }

    /// Appends a `projected.npy` row (NaN when `values` is `None`).
    pub(crate) fn write_projected(&mut self, values: Option<&[f64]>) -> Result<(), DatasetError> {
        if let Some(w) = &mut self.projected {
            match values {
                Some(v) => w.write_row(v),
                None => w.write_nan_row(),
            }
            .map_err(|e| DatasetError::io(self.out.join(PROJECTED_FILE), e))?;
        }
        Ok(())
    }

    /// Appends a `vertex_sigma.npy` row (NaN when `values` is `None`).
    pub(crate) fn write_vertex_sigma(
        &mut self,
        values: Option<&[f64]>,
    ) -> Result<(), DatasetError> {
        if let Some(w) = &mut self.vertex_sigma {
            match values {
                Some(v) => w.write_row(v),
                None => w.write_nan_row(),
            }
            .map_err(|e| DatasetError::io(self.out.join(VERTEX_SIGMA_FILE), e))?;
        }
        Ok(())
    }

    /// Appends a row to each of the reference's arrays (NaN rows when `row` is `None`).
    pub(crate) fn write_cafm(&mut self, row: Option<&CafmRow>) -> Result<(), DatasetError> {
        let Some(ws) = &mut self.cafm else {
            return Ok(());
        };
        for (i, w) in ws.iter_mut().enumerate() {
            let result = match row {
                None => w.write_nan_row(),
                Some(r) => match i {
                    0 => w.write_row(&[r.scale]),
                    1 => w.write_row(&r.rotation),
                    2 => w.write_row(&r.angles),
                    3 => w.write_row(&r.translation),
                    4 => w.write_row(&r.generated),
                    _ => w.write_row(&r.transformed),
                },
            };
            result.map_err(|e| DatasetError::io(self.out.join(CAFM_FILES[i]), e))?;
        }
        Ok(())
    }

    /// Finishes every file inside the generation folder (each an atomic rename, counted by
    /// `fp`), `summary.json` last; returns the top-level names (a folder with a trailing `/`).
    pub(crate) fn commit(
        self,
        summary: impl FnOnce(&[String]) -> Vec<u8>,
        fp: &mut Failpoint,
    ) -> Result<Vec<String>, DatasetError> {
        let out = self.out;
        let mut staged: Vec<TempWriter> = vec![self.params];
        if let Some(w) = self.projected {
            staged.push(
                w.finish()
                    .map_err(|e| DatasetError::io(out.join(PROJECTED_FILE), e))?,
            );
        }
        if let Some(w) = self.landmarks {
            staged.push(w);
        }
        if let Some(ws) = self.cafm {
            for (w, name) in ws.into_iter().zip(CAFM_FILES) {
                staged.push(
                    w.finish()
                        .map_err(|e| DatasetError::io(out.join(name), e))?,
                );
            }
        }
        if let Some(w) = self.vertex_sigma {
            staged.push(
                w.finish()
                    .map_err(|e| DatasetError::io(out.join(VERTEX_SIGMA_FILE), e))?,
            );
        }
        if let Some(w) = self.swaps {
            staged.push(w);
        }
        let mut names: Vec<String> = staged
            .iter()
            .map(|f| {
                f.target()
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect();
        if self.meshes.is_some() {
            names.push(format!("{MESHES_DIR}/"));
        }
        if self.overlays.is_some() {
            names.push(format!("{OVERLAYS_DIR}/"));
        }
        if self.textures.is_some() {
            names.push(format!("{TEXTURES_DIR}/"));
        }
        names.push(SUMMARY_FILE.to_string());
        let mut summary_file = temp_in(&out, SUMMARY_FILE)?;
        summary_file
            .write_all(&summary(&names))
            .map_err(|e| DatasetError::io(out.join(SUMMARY_FILE), e))?;
        staged.push(summary_file);
        for file in staged {
            fp.step(file.target());
            file.commit()?;
        }
        Ok(names)
    }
}

/// Writes one row's mesh into the generation's `meshes/` folder: atomically (`cafm-atomic`),
/// its content fsynced, the folder fsynced once for all meshes when the run is published.
pub(crate) fn write_mesh(
    path: &Path,
    mesh: &TriMesh,
    format: MeshFormat,
    colors: Option<&[[u8; 3]]>,
) -> Result<(), DatasetError> {
    let mut f = AtomicFile::create(path)?;
    let written = match (format, colors) {
        (MeshFormat::PlyAscii, Some(c)) => cafm_mesh::write_ply_colored_to(&mut f, mesh, c, false),
        (MeshFormat::PlyBinary, Some(c)) => cafm_mesh::write_ply_colored_to(&mut f, mesh, c, true),
        (MeshFormat::Glb, Some(c)) => cafm_mesh::write_glb_colored_to(&mut f, mesh, c),
        (MeshFormat::Obj, _) => cafm_mesh::write_obj_to(&mut f, mesh),
        (MeshFormat::PlyAscii, _) => cafm_mesh::write_ply_to(&mut f, mesh, false),
        (MeshFormat::PlyBinary, _) => cafm_mesh::write_ply_to(&mut f, mesh, true),
        (MeshFormat::Glb, _) => cafm_mesh::write_glb_to(&mut f, mesh),
        #[allow(unreachable_patterns, reason = "MeshFormat may gain variants")]
        _ => return Ok(cafm_mesh::write(path, mesh, format)?),
    };
    written.map_err(|e| match e {
        cafm_mesh::MeshError::Io { source, .. } => DatasetError::io(path, source),
        other => DatasetError::Mesh(other),
    })?;
    Ok(f.commit_without_dir_sync()?)
}

/// Vertex colours for a row's posterior sd (`vertex_sigma.npy`'s row): white where the
/// shape is surest, red where it is least sure, linear in the sd between the row's smallest
/// and largest value (a per-mesh scale: it shows where, not how much; the numbers are in
/// `vertex_sigma.npy`).
pub(crate) fn uncertainty_colors(sd: &[f64]) -> Vec<[u8; 3]> {
    let lo = sd.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = sd.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    sd.iter()
        .map(|&s| {
            let t = if hi > lo { (s - lo) / (hi - lo) } else { 0.0 };
            let gb = (255.0 * (1.0 - t.clamp(0.0, 1.0))).round() as u8;
            [255, gb, gb]
        })
        .collect()
}

/// Gives each row a distinct, safe file stem derived from its image name: the stem of its
/// mesh, overlay and texture files. Given the rows in `params.csv` order it reproduces a run's
/// names, which is how `cafm-view` finds a row's files.
#[derive(Debug, Default)]
pub struct MeshNamer {
    used: HashSet<String>,
}

impl MeshNamer {
    /// `image` without its last extension, every character outside `[A-Za-z0-9._-]` replaced by
    /// `_`, no leading dot, at most 120 characters, made unique (case-insensitively, for
    /// case-insensitive file systems) with a `-2`, `-3`, … suffix.
    pub fn name(&mut self, image: &str, row: u64) -> String {
        let stem = match image.rsplit_once('.') {
            Some((stem, ext)) if !stem.is_empty() && !ext.contains(['/', '\\']) => stem,
            _ => image,
        };
        let mut base: String = stem
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                    c
                } else {
                    '_'
                }
            })
            .take(120)
            .collect();
        let trimmed = base.trim_start_matches('.');
        base = if trimmed.is_empty() {
            format!("row{row}")
        } else {
            trimmed.to_string()
        };
        let mut name = base.clone();
        let mut k = 2u64;
        while !self.used.insert(name.to_ascii_lowercase()) {
            name = format!("{base}-{k}");
            k += 1;
        }
        name
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `push_num` is `{:?}`'s layout with shortest round-trip digits: over random bit
    /// patterns (every exponent), random values of every decade, and the edges of the
    /// range where it uses zmij, the text reads back to the same bits, has `{:?}`'s length
    /// (so as few digits), and is `{:?}` itself below 1e8, where ties cannot arise in
    /// practice (none in these values).
    #[test]
    fn push_num_is_debug_formatting() {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut values = vec![
            0.0,
            -0.0,
            1e-4,
            -1e-4,
            1e-4f64.next_down(),
            1e-4f64.next_up(),
            1e16,
            1e16f64.next_down(),
            -1e16f64.next_down(),
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            3000.0,
            0.1,
            1e-7,
        ];
        for i in 0..200_000 {
            values.push(f64::from_bits(next()));
            let unit = next() as f64 / u64::MAX as f64 - 0.5;
            values.push(unit * 10f64.powi((i % 40) - 20));
        }
        for x in values {
            let mut line = String::new();
            push_num(&mut line, x);
            let debug = format!("{x:?}");
            if x.is_nan() {
                assert_eq!(line, "NaN");
                continue;
            }
            let back: f64 = line.parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{line} for {debug}");
            assert_eq!(line.len(), debug.len(), "{line} for {debug}");
            if x.abs() < 1e8 {
                assert_eq!(line, debug);
            }
        }
    }

    #[test]
    fn mesh_names_are_safe_and_unique() {
        let mut n = MeshNamer::default();
        assert_eq!(n.name("CAT_00/00000001_000.jpg", 0), "CAT_00_00000001_000");
        assert_eq!(n.name("a b.jpg", 1), "a_b");
        assert_eq!(n.name("a b.png", 2), "a_b-2");
        assert_eq!(n.name("A_B.jpg", 3), "A_B-3");
        assert_eq!(n.name("../../etc/passwd", 4), "_.._etc_passwd");
        assert_eq!(n.name("...", 5), "row5");
        assert_eq!(n.name("", 6), "row6");
        assert_eq!(n.name("é.jpg", 7), "_");
    }

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        let mut s = String::new();
        push_field(&mut s, "plain.jpg");
        s.push(',');
        push_field(&mut s, "a,\"b\"");
        assert_eq!(s, "plain.jpg,\"a,\"\"b\"\"\"");
    }

    #[test]
    fn floats_use_the_shortest_round_trip_text() {
        for x in [0.1, 3000.0, 1e-7, -2.5e300, 1.0 / 3.0] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x);
        }
        assert_eq!(num(0.1), "0.1");
        assert_eq!(num(3000.0), "3000.0");
    }
}
