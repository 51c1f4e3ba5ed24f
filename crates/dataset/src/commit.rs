//! One run's hold on its output folder, from the lock to the flip ([`Commit`]), and the names
//! its errors show: a file staged in the generation folder is named as the output it becomes.

use std::path::{Path, PathBuf};

use crate::error::DatasetError;
use crate::failpoint::Failpoint;
use crate::generation::{Generation, OutLock, check_layout, clean_leftovers, lock, next_run_id};
use crate::names::GENERATION_PREFIX;
use crate::output::Writers;

/// One run's hold on its output folder, from the lock to the flip: [`Commit::begin`] before
/// the first byte, [`Commit::finish`] after the last row.
#[derive(Debug)]
pub(crate) struct Commit {
    shown: ShownPaths,
    generation: Generation,
    failpoint: Failpoint,
    // Declared last: released after the generation is published or removed.
    _lock: OutLock,
}

/// Maps paths in a run's generation folder (`OUT/.cafm-gen-RUN.cafm.partial/params.csv`,
/// `OUT/.cafm-gen-RUN/meshes/a.obj`) to the outputs the user asked for (`OUT/params.csv`,
/// `OUT/meshes/a.obj`), for error messages.
#[derive(Debug, Clone)]
pub(crate) struct ShownPaths {
    out: PathBuf,
    run: String,
}

impl ShownPaths {
    /// The name the user knows for `path`.
    pub(crate) fn path(&self, path: PathBuf) -> PathBuf {
        let base = format!("{GENERATION_PREFIX}{}", self.run);
        let partial = format!("{base}{}", cafm_atomic::TEMP_SUFFIX);
        for generation in [self.out.join(partial), self.out.join(base)] {
            if let Ok(rest) = path.strip_prefix(&generation) {
                return if rest.as_os_str().is_empty() {
                    self.out.clone()
                } else {
                    self.out.join(rest)
                };
            }
        }
        path
    }

    /// `e` with its output paths shown as the user knows them.
    pub(crate) fn error(&self, e: DatasetError) -> DatasetError {
        e.map_output_path(|p| self.path(p))
    }
}

impl Commit {
    /// Locks `out` (refusing if another run holds it), checks that each of `names` (the
    /// outputs this run publishes) can go there, removes what killed runs left, and creates
    /// this run's generation folder.
    pub(crate) fn begin(out: &Path, names: &[String]) -> Result<Self, DatasetError> {
        let lock = lock(out)?;
        let plain: Vec<&str> = names.iter().map(|n| n.trim_end_matches('/')).collect();
        check_layout(out, &plain)?;
        clean_leftovers(out)?;
        let shown = ShownPaths {
            out: out.to_path_buf(),
            run: next_run_id(out),
        };
        let generation = Generation::create(out, &shown.run).map_err(|e| shown.error(e))?;
        Ok(Self {
            shown,
            generation,
            failpoint: Failpoint::from_env(),
            _lock: lock,
        })
    }

    /// The run id (`summary.json`'s `run`; the generation is `.cafm-gen-RUN`).
    pub(crate) fn run(&self) -> &str {
        &self.shown.run
    }

    /// The folder the outputs are written to.
    pub(crate) fn dir(&self) -> &Path {
        self.generation.dir()
    }

    /// How errors name the files of this run.
    pub(crate) fn shown(&self) -> &ShownPaths {
        &self.shown
    }

    /// Finishes the files (`summary` gets the published names and returns `summary.json`'s
    /// bytes) and publishes the generation; returns the names.
    pub(crate) fn finish(
        mut self,
        writers: Writers,
        summary: impl FnOnce(&[String]) -> Vec<u8>,
    ) -> Result<Vec<String>, DatasetError> {
        let names = writers
            .commit(summary, &mut self.failpoint)
            .map_err(|e| self.shown.error(e))?;
        self.generation
            .publish(&names, &mut self.failpoint)
            .map_err(|e| self.shown.error(e))?;
        Ok(names)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staged_paths_are_shown_as_the_outputs_they_become() {
        let shown = ShownPaths {
            out: PathBuf::from("o"),
            run: "3".into(),
        };
        let p = |s: &str| shown.path(PathBuf::from(s));
        assert_eq!(
            p("o/.cafm-gen-3.cafm.partial/params.csv"),
            Path::new("o/params.csv")
        );
        assert_eq!(p("o/.cafm-gen-3/meshes/a.obj"), Path::new("o/meshes/a.obj"));
        assert_eq!(p("o/.cafm-gen-3.cafm.partial"), Path::new("o"));
        assert_eq!(
            p("o/.cafm-gen-2/params.csv"),
            Path::new("o/.cafm-gen-2/params.csv")
        );
        assert_eq!(p("elsewhere.csv"), Path::new("elsewhere.csv"));
    }

    /// A file of the generation that cannot be committed (a folder where it goes) is named
    /// as the user's output, not under the generation's temporary name.
    #[test]
    fn a_failed_commit_names_the_users_file() {
        let dir = std::env::temp_dir().join(format!("cafm-commit-{}", std::process::id()));
        let out = dir.join("out");
        let _ = std::fs::remove_dir_all(&dir);
        let names = vec![crate::names::PARAMS_FILE.to_string()];
        let commit = Commit::begin(&out, &names).unwrap();
        let spec = crate::output::WriterSpec {
            params_header: "image\n",
            projected_vertices: None,
            landmarks_header: None,
            cafm_vertices: None,
            meshes: None,
            vertex_sigma_vertices: None,
            overlays: false,
            textures: false,
            swaps_header: None,
        };
        let writers = Writers::create(commit.dir(), &spec).unwrap();
        std::fs::create_dir(commit.dir().join(crate::names::SUMMARY_FILE)).unwrap();
        let err = commit.finish(writers, |_| b"{}".to_vec()).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.starts_with(&out.join("summary.json").display().to_string()),
            "{msg}"
        );
        assert!(!msg.contains(".cafm-gen-"), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
