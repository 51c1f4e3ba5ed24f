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

use std::ffi::{OsStr, OsString};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write as _};
use std::path::{Component, Path, PathBuf};

use crate::error::DatasetError;
use crate::output::{
    CAFM_FILES, LANDMARKS_FILE, MESHES_DIR, OVERLAYS_DIR, PARAMS_FILE, PROJECTED_FILE,
    SUMMARY_FILE, VERTEX_SIGMA_FILE,
};

/// The lock file in an output folder.
pub const LOCK_FILE: &str = ".cafm.lock";
/// The symlink naming the current generation.
pub const CURRENT_LINK: &str = "current";
/// Generation folders are named `.cafm-gen-RUN`.
pub const GENERATION_PREFIX: &str = ".cafm-gen-";
/// Test hook: with `CAFM_FAILPOINT_RENAME=N` the process exits with [`FAILPOINT_EXIT`] just
/// before the Nth rename, link or removal of the commit (counted from 1), as a kill would.
pub const FAILPOINT_VAR: &str = "CAFM_FAILPOINT_RENAME";
/// The exit code of a process stopped by [`FAILPOINT_VAR`].
pub const FAILPOINT_EXIT: i32 = 86;

/// Every top-level name a run can publish.
fn is_output_name(name: &str) -> bool {
    [
        PARAMS_FILE,
        SUMMARY_FILE,
        PROJECTED_FILE,
        LANDMARKS_FILE,
        MESHES_DIR,
        OVERLAYS_DIR,
        VERTEX_SIGMA_FILE,
    ]
    .contains(&name)
        || CAFM_FILES.contains(&name)
}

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

fn is_run_id(s: &str) -> bool {
    !s.is_empty() && s.len() <= 20 && s.bytes().all(|b| b.is_ascii_digit())
}

/// The run id of a generation folder's name (complete, or `….cafm.partial` while being
/// written), if it is one.
fn generation_run(name: &OsStr) -> Option<&str> {
    let run = name.to_str()?.strip_prefix(GENERATION_PREFIX)?;
    let run = run.strip_suffix(cafm_atomic::TEMP_SUFFIX).unwrap_or(run);
    is_run_id(run).then_some(run)
}

/// Counts the commit's steps and stops the process at the one [`FAILPOINT_VAR`] names.
#[derive(Debug)]
pub(crate) struct Failpoint {
    at: Option<u64>,
    step: u64,
}

impl Failpoint {
    /// Reads [`FAILPOINT_VAR`]; honoured only by the commit code.
    pub(crate) fn from_env() -> Self {
        Self {
            at: std::env::var(FAILPOINT_VAR)
                .ok()
                .and_then(|v| v.trim().parse().ok()),
            step: 0,
        }
    }

    /// Called before each step; exits like a kill (no destructors, no cleanup) at the chosen one.
    pub(crate) fn step(&mut self, what: &Path) {
        self.step += 1;
        if self.at == Some(self.step) {
            let _ = writeln!(
                io::stderr().lock(),
                "{FAILPOINT_VAR}={}: stopping before {}",
                self.step,
                what.display()
            );
            std::process::exit(FAILPOINT_EXIT);
        }
    }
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

/// Outputs that are folders.
fn is_dir_output(name: &str) -> bool {
    name == MESHES_DIR || name == OVERLAYS_DIR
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
        message: format!(
            "is not an output cafm made (expected absent, a symlink to {} or a regular {})",
            link_target(name).display(),
            if is_dir_output(name) {
                "folder"
            } else {
                "file"
            }
        ),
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
                message: format!(
                    "is not cafm's link to the current generation (a symlink to {GENERATION_PREFIX}RUN)"
                ),
            });
        }
    }
    for name in names {
        slot(out, name)?;
    }
    Ok(())
}

/// A random `.NAME.XXXXXX.cafm.partial` path in `dir` that does not exist yet.
fn temp_path(dir: &Path, name: &str) -> PathBuf {
    const ALNUM: &[u8] = b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
    loop {
        let random: String = (0..6)
            .map(|_| ALNUM[rand::random_range(0..ALNUM.len())] as char)
            .collect();
        let p = dir.join(format!(".{name}.{random}{}", cafm_atomic::TEMP_SUFFIX));
        if fs::symlink_metadata(&p).is_err() {
            return p;
        }
    }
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
    let tmp = temp_path(out, name);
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
                let aside = temp_path(&out, name);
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

#[cfg(unix)]
fn same_file(a: &fs::Metadata, b: &fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &fs::Metadata, _: &fs::Metadata) -> bool {
    false
}

/// Refuses an output folder that is one of the run's inputs or would replace one: `out`
/// itself, any output path (through links, generations, `current`, the lock file), or the
/// same file (device and inode) as an existing output.
///
/// Also refuses an `out` that exists and is not a folder (a file, a device such as
/// `/dev/full`, a FIFO): `--out` names the output folder.
pub(crate) fn check_not_inputs(out: &Path, inputs: &[(&str, &Path)]) -> Result<(), DatasetError> {
    let out_c = canonical_lenient(out);
    // Existing outputs, resolved (a hard link to an input is the same inode).
    let mut outputs: Vec<fs::Metadata> = Vec::new();
    if let Ok(entries) = fs::read_dir(out) {
        for e in entries.flatten() {
            let name = e.file_name();
            let n = name.to_str().unwrap_or("");
            if (is_output_name(n) || n == CURRENT_LINK || generation_run(&name).is_some())
                && let Ok(m) = fs::metadata(e.path())
            {
                outputs.push(m);
            }
        }
    }
    for &(what, input) in inputs {
        let input_c = canonical_lenient(input);
        let refuse = |why: &str| DatasetError::OutputIsInput {
            out: out.to_path_buf(),
            input: input.to_path_buf(),
            message: format!("the {what} {why}"),
        };
        if input_c == out_c {
            return Err(refuse("is the output folder"));
        }
        if let Ok(rel) = input_c.strip_prefix(&out_c)
            && let Some(Component::Normal(first)) = rel.components().next()
        {
            let f = first.to_str().unwrap_or("");
            if is_output_name(f)
                || f == CURRENT_LINK
                || f == LOCK_FILE
                || generation_run(first).is_some()
                || cafm_atomic::is_temp_name(first)
            {
                return Err(refuse("is one of the outputs, which the run replaces"));
            }
        }
        if let Ok(m) = fs::metadata(input)
            && outputs.iter().any(|o| same_file(o, &m))
        {
            return Err(refuse("is the same file as one of the outputs"));
        }
    }
    // After the input checks: `--out` at an input is better said as such.
    if let Ok(meta) = fs::metadata(out)
        && !meta.is_dir()
    {
        return Err(DatasetError::OutputOccupied {
            path: out.to_path_buf(),
            message: "is not a folder (--out names the folder the outputs go to)".into(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legacy_and_generation_names_are_recognised_and_nothing_else() {
        assert!(is_legacy_temp_name(".params.csv.AbC123.partial"));
        assert!(is_legacy_temp_name(".meshes.AbC123.old"));
        assert!(is_legacy_temp_name(".Scaler.npy.000000.partial"));
        assert!(!is_legacy_temp_name(".notes.txt.AbC123.partial"));
        assert!(!is_legacy_temp_name(".params.csv.AbC12.partial"));
        assert!(!is_legacy_temp_name("params.csv"));
        assert_eq!(generation_run(OsStr::new(".cafm-gen-17")), Some("17"));
        assert_eq!(
            generation_run(OsStr::new(".cafm-gen-3.cafm.partial")),
            Some("3")
        );
        assert!(generation_run(OsStr::new(".cafm-gen-3.partial")).is_none());
        assert!(generation_run(OsStr::new(".cafm-gen-1a")).is_none());
        assert!(generation_run(OsStr::new(".cafm-gen-")).is_none());
        assert!(generation_run(OsStr::new(".cafm-gen-x y")).is_none());
        assert!(generation_run(OsStr::new("cafm-gen-1")).is_none());
    }
}

/// One run's hold on its output folder, from the lock to the flip: [`Commit::begin`] before
/// the first byte, [`Commit::finish`] after the last row.
#[derive(Debug)]
pub(crate) struct Commit {
    run: String,
    generation: Generation,
    failpoint: Failpoint,
    // Declared last: released after the generation is published or removed.
    _lock: OutLock,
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
        let run = next_run_id(out);
        let generation = Generation::create(out, &run)?;
        Ok(Self {
            run,
            generation,
            failpoint: Failpoint::from_env(),
            _lock: lock,
        })
    }

    /// The run id (`summary.json`'s `run`; the generation is `.cafm-gen-RUN`).
    pub(crate) fn run(&self) -> &str {
        &self.run
    }

    /// The folder the outputs are written to.
    pub(crate) fn dir(&self) -> &Path {
        self.generation.dir()
    }

    /// Finishes the files (`summary` gets the published names and returns `summary.json`'s
    /// bytes) and publishes the generation; returns the names.
    pub(crate) fn finish(
        mut self,
        writers: crate::output::Writers,
        summary: impl FnOnce(&[String]) -> Vec<u8>,
    ) -> Result<Vec<String>, DatasetError> {
        let names = writers.commit(summary, &mut self.failpoint)?;
        self.generation.publish(&names, &mut self.failpoint)?;
        Ok(names)
    }
}
