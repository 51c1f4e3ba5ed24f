//! Output files of a run, each written under a temporary name in the output folder and renamed
//! into place by [`Writers::commit`] only once the whole run has succeeded.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use cafm_mesh::MeshFormat;
use tempfile::{NamedTempFile, TempDir};

use crate::error::DatasetError;
use crate::npy::NpyWriter;

/// `params.csv`.
pub const PARAMS_FILE: &str = "params.csv";
/// `summary.json`.
pub const SUMMARY_FILE: &str = "summary.json";
/// `projected.npy`.
pub const PROJECTED_FILE: &str = "projected.npy";
/// `fitted_landmarks.csv`.
pub const LANDMARKS_FILE: &str = "fitted_landmarks.csv";
/// The folder of per-row meshes.
pub const MESHES_DIR: &str = "meshes";
/// The file names of the reference's arrays (`cafm` output), in this order.
pub const CAFM_FILES: [&str; 6] = [
    "Scaler.npy",
    "Rotation.npy",
    "Angles.npy",
    "Translation.npy",
    "generated_Shape.npy",
    "transformed_Shape.npy",
];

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

/// Appends a float's shortest round-trip text (Rust's `{:?}`: `3000.0`, `0.1`, `1e-7`).
pub(crate) fn push_num(line: &mut String, x: f64) {
    let _ = write!(line, "{x:?}");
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

type TempWriter = BufWriter<NamedTempFile>;

/// tempfile creates 0600 files and 0700 folders; outputs should be readable like any file.
fn builder<'a>(prefix: &'a str, folder: bool) -> tempfile::Builder<'a, 'static> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix).suffix(".partial");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(if folder {
            0o755
        } else {
            0o644
        }));
    }
    #[cfg(not(unix))]
    let _ = folder;
    b
}

fn temp_in(dir: &Path, name: &str) -> Result<TempWriter, DatasetError> {
    let prefix = format!(".{name}.");
    let file = builder(&prefix, false)
        .tempfile_in(dir)
        .map_err(|e| DatasetError::io(dir, e))?;
    Ok(BufWriter::with_capacity(1 << 16, file))
}

/// All open outputs of one run.
pub(crate) struct Writers {
    out: PathBuf,
    params: TempWriter,
    projected: Option<NpyWriter<TempWriter>>,
    landmarks: Option<TempWriter>,
    cafm: Option<Vec<NpyWriter<TempWriter>>>,
    meshes: Option<(TempDir, MeshFormat)>,
    overlays: Option<TempDir>,
}

/// Which optional outputs to open and the array sizes they need.
pub(crate) struct WriterSpec<'a> {
    pub params_header: &'a str,
    pub projected_vertices: Option<usize>,
    pub landmarks_header: Option<&'a str>,
    pub cafm_vertices: Option<usize>,
    pub meshes: Option<MeshFormat>,
    pub overlays: bool,
}

impl Writers {
    pub(crate) fn create(out: &Path, spec: &WriterSpec<'_>) -> Result<Self, DatasetError> {
        std::fs::create_dir_all(out).map_err(|e| DatasetError::io(out, e))?;
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |e| DatasetError::io(path, e)
        };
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
                let dir = builder(".meshes.", true)
                    .tempdir_in(out)
                    .map_err(|e| DatasetError::io(out, e))?;
                Some((dir, format))
            }
            None => None,
        };
        let overlays = match spec.overlays {
            true => Some(
                builder(".overlays.", true)
                    .tempdir_in(out)
                    .map_err(|e| DatasetError::io(out, e))?,
            ),
            false => None,
        };
        Ok(Self {
            out: out.to_path_buf(),
            params,
            projected,
            landmarks,
            cafm,
            meshes,
            overlays,
        })
    }

    /// The temporary folder overlays go to.
    #[cfg(feature = "overlays")]
    pub(crate) fn overlay_dir(&self) -> Option<&Path> {
        self.overlays.as_ref().map(|d| d.path())
    }

    /// The temporary folder meshes go to, and their format.
    pub(crate) fn mesh_dir(&self) -> Option<(&Path, MeshFormat)> {
        self.meshes.as_ref().map(|(d, f)| (d.path(), *f))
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

    /// Finishes every file and renames them into place, `summary` last; returns the final names
    /// (relative to the output folder).
    pub(crate) fn commit(
        self,
        summary: impl FnOnce(&[String]) -> Vec<u8>,
    ) -> Result<Vec<String>, DatasetError> {
        let out = self.out;
        let mut staged: Vec<(NamedTempFile, &str)> = Vec::new();
        let finish_buf = |w: TempWriter, name: &str| -> Result<NamedTempFile, DatasetError> {
            let path = out.join(name);
            let file = w
                .into_inner()
                .map_err(|e| DatasetError::io(&path, e.into_error()))?;
            file.as_file()
                .sync_data()
                .map_err(|e| DatasetError::io(&path, e))?;
            Ok(file)
        };
        let finish_npy =
            |w: NpyWriter<TempWriter>, name: &str| -> Result<NamedTempFile, DatasetError> {
                let path = out.join(name);
                let buf = w.finish().map_err(|e| DatasetError::io(&path, e))?;
                finish_buf(buf, name)
            };
        staged.push((finish_buf(self.params, PARAMS_FILE)?, PARAMS_FILE));
        if let Some(w) = self.projected {
            staged.push((finish_npy(w, PROJECTED_FILE)?, PROJECTED_FILE));
        }
        if let Some(w) = self.landmarks {
            staged.push((finish_buf(w, LANDMARKS_FILE)?, LANDMARKS_FILE));
        }
        if let Some(ws) = self.cafm {
            for (w, name) in ws.into_iter().zip(CAFM_FILES) {
                staged.push((finish_npy(w, name)?, name));
            }
        }
        let mut names: Vec<String> = staged.iter().map(|(_, n)| n.to_string()).collect();
        if self.meshes.is_some() {
            names.push(format!("{MESHES_DIR}/"));
        }
        if self.overlays.is_some() {
            names.push("overlays/".to_string());
        }
        names.push(SUMMARY_FILE.to_string());

        let mut summary_file = temp_in(&out, SUMMARY_FILE)?;
        summary_file
            .write_all(&summary(&names))
            .map_err(|e| DatasetError::io(out.join(SUMMARY_FILE), e))?;
        let summary_file = finish_buf(summary_file, SUMMARY_FILE)?;

        for (file, name) in staged {
            let path = out.join(name);
            file.persist(&path)
                .map_err(|e| DatasetError::io(&path, e.error))?;
        }
        if let Some((dir, _)) = self.meshes {
            replace_dir(dir, &out.join(MESHES_DIR))?;
        }
        if let Some(dir) = self.overlays {
            replace_dir(dir, &out.join("overlays"))?;
        }
        let path = out.join(SUMMARY_FILE);
        summary_file
            .persist(&path)
            .map_err(|e| DatasetError::io(&path, e.error))?;
        Ok(names)
    }
}

/// Puts the finished `new` folder at `target`, moving an old one aside first and deleting it
/// after, so `target` is always either the old or the new complete folder.
fn replace_dir(new: TempDir, target: &Path) -> Result<(), DatasetError> {
    let parent = target.parent().unwrap_or(Path::new("."));
    let new_path = new.keep();
    let io = |e| DatasetError::io(target, e);
    if target.exists() {
        let old = tempfile::Builder::new()
            .prefix(".meshes.")
            .suffix(".old")
            .tempdir_in(parent)
            .map_err(io)?;
        // Rename onto the (empty) placeholder folder, then delete it with its contents.
        std::fs::rename(target, old.path()).map_err(io)?;
        std::fs::rename(&new_path, target).map_err(io)?;
        drop(old);
    } else {
        std::fs::rename(&new_path, target).map_err(io)?;
    }
    Ok(())
}

/// Gives each row a distinct, safe mesh file name derived from its image name.
#[derive(Debug, Default)]
pub(crate) struct MeshNamer {
    used: HashSet<String>,
}

impl MeshNamer {
    /// `image` without its last extension, every character outside `[A-Za-z0-9._-]` replaced by
    /// `_`, no leading dot, at most 120 characters, made unique (case-insensitively, for
    /// case-insensitive file systems) with a `-2`, `-3`, … suffix.
    pub(crate) fn name(&mut self, image: &str, row: u64) -> String {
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
