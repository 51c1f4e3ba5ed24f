//! How a run's outputs become visible as one set, and who may write an output folder.
//!
//! Layout of an output folder `OUT` after a run:
//!
//! ```text
//! OUT/.cafm.lock                 held (flock) by the run writing OUT; never deleted
//! OUT/.cafm-gen-RUN/             one generation: every output of run RUN (named
//!                                .cafm-gen-RUN.cafm.partial while it is written)
//! OUT/current -> .cafm-gen-RUN   the one thing a commit flips
//! OUT/params.csv -> current/params.csv      one link per output name, so the documented
//! OUT/summary.json -> current/summary.json  paths keep working; they never change target,
//! OUT/meshes -> current/meshes              so they flip together with `current`
//! ```
//!
//! A run writes everything into a fresh generation folder, then ([`Generation::publish`])
//! adds any missing top-level link (pointing through `current`, so it shows the old
//! generation's file or nothing until the flip), and flips `current` with one `rename(2)` of a
//! new symlink over it. Only after that are older generations deleted. Killed at any step, the
//! folder shows the previous run complete (or nothing, on the first run), or the new run
//! complete. `summary.json` names its run (`run`), which is also the generation's name.
//!
//! A reader that must see one run even while another commits resolves `OUT/current` once and
//! reads below the folder it names.
//!
//! The next run on a folder deletes what a killed run left ([`clean_leftovers`]): temporary
//! names of `cafm-atomic` (`.NAME.XXXXXX.cafm.partial`), generations other than the current
//! one (`.cafm-gen-RUN`), and the temporary names of cafm's earlier layout
//! (`.params.csv.XXXXXX.partial`, `.meshes.XXXXXX.old`, …). Nothing else is touched.

use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};

use crate::error::DatasetError;
use crate::failpoint::Failpoint;
use crate::names::{
    CURRENT_LINK, GENERATION_PREFIX, LOCK_FILE, generation_run, is_dir_output, is_output_name,
};
use crate::problems::Occupant;

/// The next run id of `out`: one more than the largest generation there (1 in a fresh
/// folder). Called under the lock after the clean-up, so it is unique in the folder; it does
/// not depend on the clock, so two runs of one input in fresh folders write identical bytes.
pub(crate) fn next_run_id(out: &Path) -> String {
    let last = fs::read_dir(out)
        .map(|es| {
            es.flatten()
                .filter_map(|e| generation_run(&e.file_name()).and_then(|r| r.parse::<u64>().ok()))
                .max()
                .unwrap_or(0)
        })
        .unwrap_or(0);
    (last + 1).to_string()
}

/// The exclusive lock on an output folder, released when dropped (or when the process dies).
#[derive(Debug)]
pub(crate) struct OutLock {
    _file: File,
}

/// Creates `out` if needed and locks it. A second run on the same folder is refused at once
/// (it does not wait) with [`DatasetError::Locked`].
pub(crate) fn lock(out: &Path) -> Result<OutLock, DatasetError> {
    fs::create_dir_all(out).map_err(|e| DatasetError::io(out, e))?;
    let path = out.join(LOCK_FILE);
    cafm_atomic::check_target(&path)?;
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| DatasetError::io(&path, e))?;
    match file.try_lock() {
        Ok(()) => Ok(OutLock { _file: file }),
        Err(fs::TryLockError::WouldBlock) => Err(DatasetError::Locked {
            path: out.to_path_buf(),
        }),
        Err(fs::TryLockError::Error(e)) => Err(DatasetError::io(&path, e)),
    }
}

/// The folder `current` points to, if it is a cafm generation.
fn current_generation(out: &Path) -> Option<OsString> {
    let target = fs::read_link(out.join(CURRENT_LINK)).ok()?;
    let name = target.file_name()?;
    (target.components().count() == 1 && generation_run(name).is_some())
        .then(|| name.to_os_string())
}

/// Whether `name` is a temporary name of cafm's earlier layout: `.OUTPUT.XXXXXX.partial` or
/// `.meshes.XXXXXX.old`.
fn is_legacy_temp_name(name: &str) -> bool {
    let Some(rest) = name
        .strip_suffix(".partial")
        .or_else(|| name.strip_suffix(".old"))
    else {
        return false;
    };
    let Some((stem, random)) = rest.strip_prefix('.').and_then(|r| r.rsplit_once('.')) else {
        return false;
    };
    is_output_name(stem) && random.len() == 6 && random.bytes().all(|b| b.is_ascii_alphanumeric())
}

/// What a killed run left in `out`: paths with their size in bytes. See the module docs for
/// what qualifies; everything else is left alone.
pub(crate) fn leftovers(out: &Path) -> Vec<(PathBuf, u64)> {
    let Ok(entries) = fs::read_dir(out) else {
        return Vec::new();
    };
    let current = current_generation(out);
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Ok(meta) = fs::symlink_metadata(entry.path()) else {
            continue;
        };
        let ours = if let Some(_run) = generation_run(&name) {
            meta.is_dir() && current.as_deref() != Some(name.as_os_str())
        } else {
            cafm_atomic::is_temp_name(&name) || name.to_str().is_some_and(is_legacy_temp_name)
        };
        if ours {
            found.push((entry.path(), tree_size(&entry.path())));
        }
    }
    found.sort();
    found
}

fn tree_size(path: &Path) -> u64 {
    let Ok(meta) = fs::symlink_metadata(path) else {
        return 0;
    };
    if !meta.is_dir() {
        return meta.len();
    }
    fs::read_dir(path)
        .map(|es| es.flatten().map(|e| tree_size(&e.path())).sum())
        .unwrap_or(0)
}

fn remove_any(path: &Path) -> io::Result<()> {
    if fs::symlink_metadata(path)?.is_dir() {
        fs::remove_dir_all(path)
    } else {
        fs::remove_file(path)
    }
}

/// Deletes what a killed run left in `out` (see [`leftovers`]); returns the bytes freed.
pub(crate) fn clean_leftovers(out: &Path) -> Result<u64, DatasetError> {
    let mut freed = 0;
    for (path, size) in leftovers(out) {
        remove_any(&path).map_err(|e| DatasetError::io(&path, e))?;
        freed += size;
    }
    Ok(freed)
}

/// The link target of a top-level output `name`: through `current`.
fn link_target(name: &str) -> PathBuf {
    Path::new(CURRENT_LINK).join(name)
}

/// What sits at a top-level output name.
enum Slot {
    Absent,
    OurLink,
    /// A regular file or folder of cafm's earlier layout, replaced after the flip.
    Legacy,
}

fn slot(out: &Path, name: &str) -> Result<Slot, DatasetError> {
    let path = out.join(name);
    let meta = match fs::symlink_metadata(&path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Slot::Absent),
        Err(e) => return Err(DatasetError::io(&path, e)),
    };
    let t = meta.file_type();
    if t.is_symlink() {
        if fs::read_link(&path).is_ok_and(|l| l == link_target(name)) {
            return Ok(Slot::OurLink);
        }
    } else if (is_dir_output(name) && t.is_dir()) || (!is_dir_output(name) && t.is_file()) {
        return Ok(Slot::Legacy);
    }
    Err(DatasetError::OutputOccupied {
        path,
        expected: Occupant::Output {
            link: link_target(name),
            folder: is_dir_output(name),
        },
    })
}

/// Checks, before anything is written, that `out` has room for cafm's layout: `current` is
/// absent or a link to a generation, and each name in `names` is absent, cafm's link, or an
/// output of cafm's earlier layout.
pub(crate) fn check_layout(out: &Path, names: &[&str]) -> Result<(), DatasetError> {
    let cur = out.join(CURRENT_LINK);
    match fs::symlink_metadata(&cur) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(DatasetError::io(&cur, e)),
        Ok(m) if m.file_type().is_symlink() && current_generation(out).is_some() => {}
        Ok(_) => {
            return Err(DatasetError::OutputOccupied {
                path: cur,
                expected: Occupant::CurrentLink,
            });
        }
    }
    for name in names {
        slot(out, name)?;
    }
    Ok(())
}

fn symlink(target: &Path, link: &Path, dir: bool) -> io::Result<()> {
    #[cfg(unix)]
    {
        let _ = dir;
        std::os::unix::fs::symlink(target, link)
    }
    #[cfg(windows)]
    {
        if dir {
            std::os::windows::fs::symlink_dir(target, link)
        } else {
            std::os::windows::fs::symlink_file(target, link)
        }
    }
}

/// Puts a symlink `out/name -> target` in place with one rename (replacing what is there).
fn place_link(
    out: &Path,
    name: &str,
    target: &Path,
    dir: bool,
    fp: &mut Failpoint,
) -> Result<(), DatasetError> {
    let path = out.join(name);
    let tmp = cafm_atomic::temp_path(out, name);
    symlink(target, &tmp, dir).map_err(|e| DatasetError::io(&path, e))?;
    fp.step(&path);
    fs::rename(&tmp, &path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        DatasetError::io(&path, e)
    })
}

/// One run's generation folder, deleted when dropped unless published.
#[derive(Debug)]
pub(crate) struct Generation {
    out: PathBuf,
    run: String,
    /// Where the outputs are written: `.cafm-gen-RUN.cafm.partial` until it is complete.
    dir: PathBuf,
    published: bool,
}

impl Generation {
    /// Creates `out/.cafm-gen-RUN.cafm.partial` for run `run` (`out` must exist and be
    /// locked); [`Generation::publish`] renames it to `.cafm-gen-RUN` when complete.
    pub(crate) fn create(out: &Path, run: &str) -> Result<Self, DatasetError> {
        let dir = out.join(format!(
            "{GENERATION_PREFIX}{run}{}",
            cafm_atomic::TEMP_SUFFIX
        ));
        fs::create_dir(&dir).map_err(|e| DatasetError::io(&dir, e))?;
        Ok(Self {
            out: out.to_path_buf(),
            run: run.to_string(),
            dir,
            published: false,
        })
    }

    /// The folder the outputs are written to.
    pub(crate) fn dir(&self) -> &Path {
        &self.dir
    }

    /// Makes the generation's outputs `names` (top-level names, a folder with a trailing `/`)
    /// the visible ones, all at once: missing links first, then the flip of `current`, then
    /// (best effort: the new outputs are in place whatever happens) the removal of links to
    /// outputs this run did not write, the replacement of earlier-layout outputs and the
    /// deletion of older generations. An error before the flip leaves the previous outputs
    /// as they were and deletes nothing old.
    pub(crate) fn publish(
        &mut self,
        names: &[String],
        fp: &mut Failpoint,
    ) -> Result<(), DatasetError> {
        let out = self.out.clone();
        // Files in sub-folders (meshes) were renamed without a folder fsync each: one here.
        for n in names.iter().filter_map(|n| n.strip_suffix('/')) {
            let sub = self.dir.join(n);
            cafm_atomic::sync_dir(&sub).map_err(|e| DatasetError::io(&sub, e))?;
        }
        cafm_atomic::sync_dir(&self.dir).map_err(|e| DatasetError::io(&self.dir, e))?;
        // Complete: the folder loses its temporary suffix.
        let gen_name = format!("{GENERATION_PREFIX}{}", self.run);
        let complete = out.join(&gen_name);
        fp.step(&complete);
        fs::rename(&self.dir, &complete).map_err(|e| DatasetError::io(&complete, e))?;
        self.dir = complete;
        let names: Vec<(&str, bool)> = names
            .iter()
            .map(|n| match n.strip_suffix('/') {
                Some(d) => (d, true),
                None => (n.as_str(), false),
            })
            .collect();
        let mut legacy = Vec::new();
        for &(name, dir) in &names {
            match slot(&out, name)? {
                Slot::OurLink => {}
                Slot::Absent => place_link(&out, name, &link_target(name), dir, fp)?,
                Slot::Legacy => legacy.push((name, dir)),
            }
        }
        place_link(&out, CURRENT_LINK, Path::new(&gen_name), true, fp)?;
        self.published = true;
        // The flip happened: a failed folder fsync now must not report the run as failed.
        let _ = cafm_atomic::sync_dir(&out);

        // The new set is visible. What follows only tidies up; a failure leaves work for the
        // next run's clean-up, not a wrong set.
        for (name, dir) in legacy {
            let path = out.join(name);
            if dir {
                // A folder cannot be renamed over: move it aside under a temporary name.
                let aside = cafm_atomic::temp_path(&out, name);
                fp.step(&path);
                if fs::rename(&path, &aside).is_err() {
                    continue;
                }
            }
            let _ = place_link(&out, name, &link_target(name), dir, fp);
        }
        if let Ok(entries) = fs::read_dir(&out) {
            for entry in entries.flatten() {
                let name = entry.file_name();
                let Some(name) = name.to_str() else { continue };
                let stale = is_output_name(name)
                    && !names.iter().any(|(n, _)| *n == name)
                    && fs::read_link(entry.path()).is_ok_and(|l| l == link_target(name));
                if stale {
                    fp.step(&entry.path());
                    let _ = fs::remove_file(entry.path());
                }
            }
        }
        for (path, _) in leftovers(&out) {
            fp.step(&path);
            let _ = remove_any(&path);
        }
        Ok(())
    }
}

impl Drop for Generation {
    fn drop(&mut self) {
        if !self.published {
            // A failed run: its partial outputs go; the previous ones were never touched.
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legacy_names_are_recognised_and_nothing_else() {
        assert!(is_legacy_temp_name(".params.csv.AbC123.partial"));
        assert!(is_legacy_temp_name(".meshes.AbC123.old"));
        assert!(is_legacy_temp_name(".Scaler.npy.000000.partial"));
        assert!(!is_legacy_temp_name(".notes.txt.AbC123.partial"));
        assert!(!is_legacy_temp_name(".params.csv.AbC12.partial"));
        assert!(!is_legacy_temp_name("params.csv"));
    }
}
