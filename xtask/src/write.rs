//! The one way xtask writes a file itself (the library crates write their own outputs).
//!
//! Until `cafm-atomic` is on main this is a small stand-in with its rules: a temporary file
//! in the target's folder, fsynced and renamed over the target, so a reader sees the old
//! file or the whole new one; a target that exists and is not a regular file (a symlink, a
//! device such as `/dev/full`, a FIFO, a folder) is refused, as a rename would replace the
//! node itself; new files get the usual mode (0666 less the umask), not tempfile's 0600.

use std::io::Write as _;
use std::path::Path;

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
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // The mode applies before the umask, as for File::create.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let write = || -> std::io::Result<()> {
        let mut tmp = builder.tempfile_in(dir)?;
        tmp.write_all(bytes)?;
        tmp.as_file().sync_all()?;
        tmp.persist(path).map_err(|e| e.error)?;
        Ok(())
    };
    write().with_context(|| format!("writing {}", path.display()))
}
