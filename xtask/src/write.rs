//! The one way xtask writes a file itself (the library crates write their own outputs).
//!
//! Until `cafm-atomic` is on main this is a small stand-in with its rules, on std alone
//! (ARCHITECTURE.md keeps `tempfile` in the file-format crates): a temporary file in the
//! target's folder, fsynced and renamed over the target, so a reader sees the old file or
//! the whole new one; a target that exists and is not a regular file (a symlink, a device
//! such as `/dev/full`, a FIFO, a folder) is refused, as a rename would replace the node
//! itself; new files get `File::create`'s mode (0666 less the umask).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};

/// Writes `bytes` to `path` atomically.
pub fn file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if let Ok(meta) = std::fs::symlink_metadata(path)
        && !meta.file_type().is_file()
    {
        bail!(
            "{}: not a regular file; refusing to replace it",
            path.display()
        );
    }
    let tmp = temp_path(path);
    let write = || -> std::io::Result<()> {
        // `create_new`: never opens (and truncates) something that is already there.
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write()
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
        .with_context(|| format!("writing {}", path.display()))
}

/// `.NAME.PID.tmp` beside `path`: in its folder, so the rename stays on one file system.
fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}
