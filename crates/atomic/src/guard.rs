//! No output replaces one of its inputs: `model-report --json m.cafm` must not replace the
//! model it reports on, nor a dataset run's output folder the landmark file it reads.
//!
//! A command (or a dataset run) lists what it reads ([`Inputs`]) and asks about each output
//! before it writes anything: [`Inputs::check_file`] for a file, [`Inputs::check_replaced_dir`]
//! for a folder replaced as a whole, [`Inputs::check_folder`] for an output folder whose
//! named entries are replaced. Files are compared by device and inode (unix; canonical path
//! elsewhere), so a symlink or a hard link to an input is caught too.

use std::ffi::OsStr;
use std::fmt;
use std::fs;
use std::path::{Component, Path, PathBuf};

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
        let meta = fs::metadata(path).ok()?;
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

/// One file or folder that is read.
#[derive(Debug, Clone)]
struct Input {
    /// What it is to the reader (`model`, `landmark input`, …), for messages.
    role: &'static str,
    /// As the user named it.
    shown: PathBuf,
    id: FileId,
    canonical: PathBuf,
}

/// Why an output was refused. Nothing has been written when it is returned.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum GuardError {
    /// The output file is an input (the same file, perhaps through a link).
    #[error("{output}: {}; refusing to replace it", InputNamed { output, input, role })]
    IsInput {
        /// The output as given.
        output: PathBuf,
        /// The input as given.
        input: PathBuf,
        /// What the input is (`model`, `landmark input`, …).
        role: &'static str,
    },
    /// The output file exists and is a folder.
    #[error("{output}: is a folder, not a file")]
    IsFolder {
        /// The output as given.
        output: PathBuf,
    },
    /// A folder that is replaced as a whole holds an input.
    #[error("the folder {folder} is replaced as a whole, and it holds the {role} {input}")]
    HoldsInput {
        /// The folder.
        folder: PathBuf,
        /// The input in it.
        input: PathBuf,
        /// What the input is.
        role: &'static str,
    },
    /// An output folder is, or would replace, one of the inputs.
    #[error("{folder}: the {role} {input} {collision}")]
    FolderOverInput {
        /// The output folder.
        folder: PathBuf,
        /// The input.
        input: PathBuf,
        /// What the input is.
        role: &'static str,
        /// How they collide.
        collision: Collision,
    },
}

/// How an input collides with an output folder ([`GuardError::FolderOverInput`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Collision {
    /// The input is the output folder itself.
    IsTheFolder,
    /// The input is (inside) one of the outputs the run replaces.
    IsAnOutput,
    /// The input is the same file as an existing output (a link to it, or a hard link).
    SameFileAs(PathBuf),
}

impl fmt::Display for Collision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Collision::IsTheFolder => f.write_str("is the output folder"),
            Collision::IsAnOutput => f.write_str("is one of the outputs, which the run replaces"),
            Collision::SameFileAs(o) => {
                write!(f, "is the same file as the output {}", o.display())
            }
        }
    }
}

/// `that is the model m.cafm`, or `that is an input (the model)` when the output was given
/// under the input's own name.
struct InputNamed<'a> {
    output: &'a Path,
    input: &'a Path,
    role: &'a str,
}

impl fmt::Display for InputNamed<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.output == self.input {
            write!(f, "that is an input (the {})", self.role)
        } else {
            write!(f, "that is the {} {}", self.role, self.input.display())
        }
    }
}

/// Everything a command reads, listed before it writes.
#[derive(Debug, Default, Clone)]
pub struct Inputs {
    items: Vec<Input>,
}

impl Inputs {
    /// No inputs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A file (or folder) read as `role`; one that does not exist is skipped (reading it
    /// fails with its own message).
    pub fn file(&mut self, role: &'static str, path: &Path) -> &mut Self {
        if let Some(id) = FileId::of(path) {
            self.items.push(Input {
                role,
                shown: path.to_owned(),
                id,
                canonical: canonical_lenient(path),
            });
        }
        self
    }

    /// The folder `dir` and the files in it that `pick` selects (by path), searched
    /// recursively when asked, all read as `role`.
    pub fn dir(
        &mut self,
        role: &'static str,
        dir: &Path,
        recursive: bool,
        pick: &dyn Fn(&Path) -> bool,
    ) -> &mut Self {
        self.file(role, dir);
        let Ok(entries) = fs::read_dir(dir) else {
            return self;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            // `file_type` does not follow symlinks, so a link cycle cannot recurse forever.
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            if is_dir && recursive {
                self.dir(role, &path, true, pick);
            } else if !is_dir && pick(&path) {
                self.file(role, &path);
            }
        }
        self
    }

    /// Refuses the output file `output` when it is one of the inputs (through any link) or
    /// an existing folder.
    pub fn check_file(&self, output: &Path) -> Result<(), GuardError> {
        let Some(id) = FileId::of(output) else {
            return Ok(());
        };
        if let Some(input) = self.items.iter().find(|i| i.id == id) {
            return Err(GuardError::IsInput {
                output: output.to_owned(),
                input: input.shown.clone(),
                role: input.role,
            });
        }
        if output.is_dir() {
            return Err(GuardError::IsFolder {
                output: output.to_owned(),
            });
        }
        Ok(())
    }

    /// Refuses a folder that is replaced as a whole (a `meshes/` folder) when an input is in it.
    pub fn check_replaced_dir(&self, dir: &Path) -> Result<(), GuardError> {
        let Ok(canonical) = dir.canonicalize() else {
            return Ok(());
        };
        match self
            .items
            .iter()
            .find(|i| i.canonical.starts_with(&canonical))
        {
            Some(input) => Err(GuardError::HoldsInput {
                folder: dir.to_owned(),
                input: input.shown.clone(),
                role: input.role,
            }),
            None => Ok(()),
        }
    }

    /// Refuses an output folder that is one of the inputs or would replace one: the folder
    /// itself, anything inside an entry that `is_output` names (by its file name: the
    /// entries the run replaces), and any input that is the same file as such an existing
    /// entry (a link into the folder, a hard link) or lies below one (a linked folder).
    pub fn check_folder(
        &self,
        folder: &Path,
        is_output: &dyn Fn(&OsStr) -> bool,
    ) -> Result<(), GuardError> {
        let folder_c = canonical_lenient(folder);
        // Existing outputs, resolved: their identity and their canonical path.
        let mut outputs: Vec<(PathBuf, FileId, PathBuf)> = Vec::new();
        if let Ok(entries) = fs::read_dir(folder) {
            for e in entries.flatten() {
                if is_output(&e.file_name())
                    && let Some(id) = FileId::of(&e.path())
                {
                    outputs.push((e.path(), id, canonical_lenient(&e.path())));
                }
            }
        }
        for input in &self.items {
            let refuse = |collision| GuardError::FolderOverInput {
                folder: folder.to_owned(),
                input: input.shown.clone(),
                role: input.role,
                collision,
            };
            if input.canonical == folder_c {
                return Err(refuse(Collision::IsTheFolder));
            }
            if let Ok(rel) = input.canonical.strip_prefix(&folder_c)
                && let Some(Component::Normal(first)) = rel.components().next()
                && is_output(first)
            {
                return Err(refuse(Collision::IsAnOutput));
            }
            if let Some((path, ..)) = outputs
                .iter()
                .find(|(_, id, c)| *id == input.id || input.canonical.starts_with(c))
            {
                return Err(refuse(Collision::SameFileAs(path.clone())));
            }
        }
        Ok(())
    }
}

/// `path` made absolute and free of `.`/`..` and symlinks as far as it exists.
fn canonical_lenient(path: &Path) -> PathBuf {
    if let Ok(p) = fs::canonicalize(path) {
        return p;
    }
    let mut rest = Vec::new();
    let mut p = path;
    loop {
        match (p.parent(), p.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                p = parent;
                let base = if p.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    p
                };
                if let Ok(mut c) = fs::canonicalize(base) {
                    c.extend(rest.iter().rev());
                    return c;
                }
            }
            _ => return path.to_path_buf(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_under_another_name_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let input = dir.join("m.cafm");
        fs::write(&input, "model").unwrap();
        let mut inputs = Inputs::new();
        inputs.file("model", &input);
        // The same file through a `..` detour and through a hard link.
        fs::create_dir(dir.join("sub")).unwrap();
        let detour = dir.join("sub/../m.cafm");
        assert!(matches!(
            inputs.check_file(&detour),
            Err(GuardError::IsInput { role: "model", .. })
        ));
        let link = dir.join("hard.cafm");
        fs::hard_link(&input, &link).unwrap();
        let err = inputs.check_file(&link).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("hard.cafm") && text.contains("the model"),
            "{text}"
        );
        assert!(
            inputs
                .check_file(&input)
                .unwrap_err()
                .to_string()
                .contains("that is an input (the model)")
        );
        // A new file and an unrelated one are fine; a folder is not a file.
        assert!(inputs.check_file(&dir.join("new.cafm")).is_ok());
        fs::write(dir.join("other.cafm"), "x").unwrap();
        assert!(inputs.check_file(&dir.join("other.cafm")).is_ok());
        assert!(matches!(
            inputs.check_file(&dir.join("sub")),
            Err(GuardError::IsFolder { .. })
        ));
    }

    #[test]
    fn folder_inputs_cover_the_files_picked_and_replaced_folders_their_contents() {
        let is_obj = |p: &Path| p.extension().is_some_and(|e| e == "obj");
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("d");
        fs::create_dir_all(d.join("deep")).unwrap();
        for f in ["a.obj", "notes.txt", "deep/b.obj"] {
            fs::write(d.join(f), "x").unwrap();
        }
        let mut flat = Inputs::new();
        flat.dir("meshes", &d, false, &is_obj);
        assert!(flat.check_file(&d.join("a.obj")).is_err());
        assert!(flat.check_file(&d.join("notes.txt")).is_ok());
        assert!(flat.check_file(&d.join("deep/b.obj")).is_ok());
        let mut deep = Inputs::new();
        deep.dir("meshes", &d, true, &is_obj);
        assert!(deep.check_file(&d.join("deep/b.obj")).is_err());
        assert!(matches!(
            deep.check_replaced_dir(&d.join("deep")),
            Err(GuardError::HoldsInput { .. })
        ));
        assert!(deep.check_replaced_dir(&tmp.path().join("e")).is_ok());
    }

    #[test]
    fn an_output_folder_over_an_input_is_refused_and_one_beside_it_is_not() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let out = dir.join("out");
        fs::create_dir_all(out.join("gen")).unwrap();
        fs::write(out.join("gen/params.csv"), "p").unwrap();
        fs::write(out.join("beside.csv"), "b").unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink("gen/params.csv", out.join("params.csv")).unwrap();
        let is_output = |n: &OsStr| n == "params.csv" || n == "gen";
        let check = |input: &Path| {
            let mut inputs = Inputs::new();
            inputs.file("landmark input", input);
            inputs.check_folder(&out, &is_output)
        };
        let collision = |input: &Path| match check(input) {
            Err(GuardError::FolderOverInput { collision, .. }) => Some(collision),
            _ => None,
        };
        assert_eq!(collision(&out), Some(Collision::IsTheFolder));
        assert_eq!(
            collision(&out.join("gen/params.csv")),
            Some(Collision::IsAnOutput)
        );
        let hard = dir.join("hard.csv");
        fs::hard_link(out.join("gen/params.csv"), &hard).unwrap();
        assert!(matches!(collision(&hard), Some(Collision::SameFileAs(_))));
        assert!(check(&out.join("beside.csv")).is_ok());
        assert!(check(&dir.join("nope.csv")).is_ok());
    }
}
