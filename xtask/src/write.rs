//! The one way xtask writes a file itself (the library crates write their own outputs):
//! through `cafm::atomic`, the project's single atomic-write path. A temporary file in the
//! target's folder is fsynced and renamed over the target, so a reader sees the old file or
//! the whole new one; a target that exists and is not a regular file (a symlink, a device
//! such as `/dev/full`, a FIFO, a folder) is refused, as a rename would replace the node
//! itself; new files get `File::create`'s mode (0666 less the umask).

use std::path::Path;

/// Writes `bytes` to `path` atomically. The error names the file and the OS error once
/// (`PATH: No space left on device (os error 28)`).
pub fn file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    Ok(cafm::atomic::write(path, bytes)?)
}
