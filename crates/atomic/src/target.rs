//! What sits at a path cafm is about to write: a regular file or nothing is fine; anything
//! else is refused before a byte is written.

use std::fs;
use std::io;
use std::path::Path;

use crate::error::{AtomicError, TargetKind};

/// Checks that `path` is a regular file or absent, without writing anything. Commands call
/// this for every output before long work, so a bad `--out` fails at once.
pub fn check_target(path: &Path) -> Result<(), AtomicError> {
    match fs::symlink_metadata(path) {
        Ok(meta) => match kind_of(&meta.file_type()) {
            None => Ok(()),
            Some(kind) => Err(AtomicError::NotRegular {
                path: path.to_path_buf(),
                kind,
            }),
        },
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(AtomicError::io(path, e)),
    }
}

/// What a path that is not a regular file is, in the words readers' errors use: "a
/// folder", "a FIFO", "a device", "a socket", else "not a regular file". One wording for
/// every crate that refuses to open special files (mesh, landmark and model readers).
pub fn kind_name(meta: &fs::Metadata) -> &'static str {
    match kind_of(&meta.file_type()) {
        Some(TargetKind::Directory) => "a folder",
        Some(TargetKind::Fifo) => "a FIFO",
        Some(TargetKind::CharDevice | TargetKind::BlockDevice) => "a device",
        Some(TargetKind::Socket) => "a socket",
        _ => "not a regular file",
    }
}

/// `None` for a regular file, else what it is.
fn kind_of(t: &fs::FileType) -> Option<TargetKind> {
    if t.is_file() {
        return None;
    }
    if t.is_symlink() {
        return Some(TargetKind::Symlink);
    }
    if t.is_dir() {
        return Some(TargetKind::Directory);
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some(TargetKind::Fifo);
        }
        if t.is_char_device() {
            return Some(TargetKind::CharDevice);
        }
        if t.is_block_device() {
            return Some(TargetKind::BlockDevice);
        }
        if t.is_socket() {
            return Some(TargetKind::Socket);
        }
    }
    Some(TargetKind::Other)
}
