//! Outputs that would replace an input are refused, and output extensions must say what
//! is written: `model-report --json m.cafm` must not replace the model it reports on.
//!
//! A command lists what it reads ([`Inputs`]) and asks [`Inputs::check_output`] about each
//! file it will write before it writes anything. Files are compared by device and inode
//! (unix; canonical path elsewhere), so a symlink or a hard link to an input is caught too.

use std::path::{Path, PathBuf};

use anyhow::bail;

/// What identifies a file: its device and inode where there are such, else its canonical path.
#[derive(Debug, Clone, PartialEq, Eq)]
struct FileId {
    #[cfg(unix)]
    dev_ino: (u64, u64),
    #[cfg(not(unix))]
    canonical: PathBuf,
}

impl FileId {
    /// The file `path` names (following symlinks), or `None` when it does not exist.
    fn of(path: &Path) -> Option<Self> {
        let meta = std::fs::metadata(path).ok()?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            Some(Self {
                dev_ino: (meta.dev(), meta.ino()),
            })
        }
        #[cfg(not(unix))]
        {
            let _ = meta;
            Some(Self {
                canonical: path.canonicalize().ok()?,
            })
        }
    }
}

/// One file or folder a command reads.
#[derive(Debug)]
struct Input {
    /// As the user named it (for messages).
    shown: PathBuf,
    id: Option<FileId>,
    canonical: Option<PathBuf>,
}

/// Everything a command reads, listed before it writes.
#[derive(Debug, Default)]
pub struct Inputs {
    items: Vec<Input>,
}

impl Inputs {
    /// No inputs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A file (or folder) the command reads; one that does not exist is skipped (reading
    /// it will fail with its own message).
    pub fn file(&mut self, path: &Path) -> &mut Self {
        if let Some(id) = FileId::of(path) {
            self.items.push(Input {
                shown: path.to_owned(),
                id: Some(id),
                canonical: path.canonicalize().ok(),
            });
        }
        self
    }

    /// The files in `dir` that `pick` selects (by path), searched recursively when asked,
    /// and `dir` itself.
    pub fn dir(&mut self, dir: &Path, recursive: bool, pick: &dyn Fn(&Path) -> bool) -> &mut Self {
        self.file(dir);
        let Ok(entries) = std::fs::read_dir(dir) else {
            return self;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            // `file_type` does not follow symlinks, so a link cycle cannot recurse forever.
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            if is_dir && recursive {
                self.dir(&path, true, pick);
            } else if !is_dir && pick(&path) {
                self.file(&path);
            }
        }
        self
    }

    /// A model as [`cafm::model::MorphableModel::load`] reads it: a model file, or the
    /// release folder's `.npy` files.
    pub fn model(&mut self, path: &Path) -> &mut Self {
        if path.is_dir() {
            self.dir(path, false, &|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| cafm::model::CAFM_RELEASE_FILES.contains(&n))
            })
        } else {
            self.file(path)
        }
    }

    /// Refuses `out` (what the command calls it: `what`, e.g. `--out`) when it is one of the
    /// inputs or an existing folder.
    pub fn check_output(&self, what: &str, out: &Path) -> anyhow::Result<()> {
        let Some(id) = FileId::of(out) else {
            return Ok(());
        };
        if let Some(input) = self.items.iter().find(|i| i.id.as_ref() == Some(&id)) {
            if input.shown == out {
                bail!(
                    "{what} {}: that is an input of this command; refusing to replace it",
                    out.display()
                );
            }
            bail!(
                "{what} {}: that is the input {}; refusing to replace it",
                out.display(),
                input.shown.display()
            );
        }
        if out.is_dir() {
            bail!("{what} {}: is a folder, not a file", out.display());
        }
        Ok(())
    }

    /// Refuses a folder that the command replaces as a whole (`meshes/`) when an input is in it.
    pub fn check_replaced_dir(&self, what: &str, dir: &Path) -> anyhow::Result<()> {
        let Ok(canonical) = dir.canonicalize() else {
            return Ok(());
        };
        if let Some(input) = self.items.iter().find(|i| {
            i.canonical
                .as_ref()
                .is_some_and(|c| c.starts_with(&canonical))
        }) {
            bail!(
                "{what}: the folder {} is replaced by this command, and it holds the input {}",
                dir.display(),
                input.shown.display()
            );
        }
        Ok(())
    }
}

/// Refuses `out` unless its extension is one of `extensions` (lower case, without the dot;
/// compared case-insensitively): the file's name must say what is in it.
pub fn check_extension(what: &str, out: &Path, extensions: &[&str]) -> anyhow::Result<()> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref().is_some_and(|e| extensions.contains(&e)) {
        return Ok(());
    }
    let expected = extensions
        .iter()
        .map(|e| format!(".{e}"))
        .collect::<Vec<_>>()
        .join(" or ");
    bail!(
        "{what} {}: the file written is {expected}; name it so",
        out.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_under_another_name_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let input = tmp.path().join("m.cafm");
        std::fs::write(&input, "model").unwrap();
        let mut inputs = Inputs::new();
        inputs.file(&input);
        // The same file through a `..` detour and through a hard link.
        let detour = tmp.path().join("sub/../m.cafm");
        std::fs::create_dir(tmp.path().join("sub")).unwrap();
        assert!(inputs.check_output("--out", &detour).is_err());
        let link = tmp.path().join("hard.cafm");
        std::fs::hard_link(&input, &link).unwrap();
        let err = inputs.check_output("--out", &link).unwrap_err().to_string();
        assert!(err.contains("hard.cafm") && err.contains("m.cafm"), "{err}");
        // A new file and an unrelated one are fine.
        assert!(
            inputs
                .check_output("--out", &tmp.path().join("new.cafm"))
                .is_ok()
        );
        std::fs::write(tmp.path().join("other.cafm"), "x").unwrap();
        assert!(
            inputs
                .check_output("--out", &tmp.path().join("other.cafm"))
                .is_ok()
        );
    }

    #[test]
    fn folder_inputs_cover_the_files_picked_and_replaced_folders_their_contents() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("d");
        std::fs::create_dir_all(d.join("deep")).unwrap();
        for f in ["a.obj", "notes.txt", "deep/b.obj"] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        let is_obj = |p: &Path| p.extension().is_some_and(|e| e == "obj");
        let mut flat = Inputs::new();
        flat.dir(&d, false, &is_obj);
        assert!(flat.check_output("--out", &d.join("a.obj")).is_err());
        assert!(flat.check_output("--out", &d.join("notes.txt")).is_ok());
        assert!(flat.check_output("--out", &d.join("deep/b.obj")).is_ok());
        let mut deep = Inputs::new();
        deep.dir(&d, true, &is_obj);
        assert!(deep.check_output("--out", &d.join("deep/b.obj")).is_err());
        assert!(deep.check_replaced_dir("--out", &d.join("deep")).is_err());
        assert!(
            deep.check_replaced_dir("--out", &tmp.path().join("e"))
                .is_ok()
        );
    }

    #[test]
    fn extensions_are_checked_case_insensitively() {
        assert!(check_extension("--out", Path::new("x.GLB"), &["glb"]).is_ok());
        let err = check_extension("--out", Path::new("m.cafm"), &["glb"]).unwrap_err();
        assert!(
            err.to_string().contains("m.cafm: the file written is .glb"),
            "{err}"
        );
        assert!(check_extension("--out", Path::new("noext"), &["obj", "ply"]).is_err());
    }
}
