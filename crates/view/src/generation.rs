//! Which generation of `OUT` a request reads: `current` is resolved once per request and
//! everything of that response is read below the folder it names, so a response never mixes
//! two runs while a new `fit-dataset` commits (see `cafm_dataset`'s generation protocol).

use std::fs;
use std::path::{Path, PathBuf};

use cafm_dataset::{CURRENT_LINK, GENERATION_PREFIX, PARAMS_FILE};

use crate::error::ViewError;

/// One generation of a run: the folder every file of a response is read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Generation {
    /// The run id (`summary.json`'s `run`), or `""` for a folder of the layout before
    /// generations (files directly in `OUT`).
    pub(crate) id: String,
    /// The folder that holds the run's files.
    pub(crate) dir: PathBuf,
}

/// The generation `out/current` names now, or `out` itself when it holds a plain
/// `params.csv` (cafm's layout before generations).
pub(crate) fn resolve(out: &Path) -> Result<Generation, ViewError> {
    if let Ok(target) = fs::read_link(out.join(CURRENT_LINK)) {
        let name = target.to_str().unwrap_or("");
        // Only a sibling `.cafm-gen-RUN` is a generation: a link elsewhere is not followed.
        if let Some(id) = name.strip_prefix(GENERATION_PREFIX)
            && !id.is_empty()
            && id.bytes().all(|b| b.is_ascii_digit())
        {
            let dir = out.join(name);
            if dir.join(PARAMS_FILE).is_file() {
                return Ok(Generation {
                    id: id.to_string(),
                    dir,
                });
            }
        }
    }
    let plain = out.join(PARAMS_FILE);
    match fs::symlink_metadata(&plain) {
        Ok(m) if m.is_file() => Ok(Generation {
            id: String::new(),
            dir: out.to_path_buf(),
        }),
        _ => Err(ViewError::NoRun {
            path: out.to_path_buf(),
        }),
    }
}

/// Checks that `out` is a folder holding a run (the server's start-up check).
pub(crate) fn check_out(out: &Path) -> Result<Generation, ViewError> {
    if !out.is_dir() {
        return Err(ViewError::NoFolder {
            path: out.to_path_buf(),
        });
    }
    resolve(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_current_and_refuses_an_empty_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        assert!(matches!(check_out(out), Err(ViewError::NoRun { .. })));
        assert!(matches!(
            check_out(&out.join("missing")),
            Err(ViewError::NoFolder { .. })
        ));
        fs::create_dir(out.join(".cafm-gen-7")).unwrap();
        fs::write(out.join(".cafm-gen-7/params.csv"), "image\n").unwrap();
        std::os::unix::fs::symlink(".cafm-gen-7", out.join("current")).unwrap();
        let g = check_out(out).unwrap();
        assert_eq!(g.id, "7");
        assert_eq!(g.dir, out.join(".cafm-gen-7"));
    }

    #[test]
    fn a_current_link_out_of_the_folder_is_not_followed() {
        let tmp = tempfile::tempdir().unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        fs::write(elsewhere.path().join("params.csv"), "image\n").unwrap();
        std::os::unix::fs::symlink(elsewhere.path(), tmp.path().join("current")).unwrap();
        assert!(matches!(resolve(tmp.path()), Err(ViewError::NoRun { .. })));
    }
}
