//! Atomic file writes, through the project's one writer (`cafm-atomic`): a temporary file next
//! to the target, renamed over it, so readers never see a partial file and a failed write
//! changes nothing; symlinks, devices, FIFOs and folders at the target are refused.

use std::io::Write;
use std::path::Path;

use crate::MeshError;

fn atomic_err(e: cafm_atomic::AtomicError) -> MeshError {
    let (path, source) = e.into_parts();
    MeshError::Io { path, source }
}

/// Writes `path` atomically with `body`, which writes the whole content to its writer.
pub(crate) fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> Result<(), MeshError>,
) -> Result<(), MeshError> {
    let mut out = cafm_atomic::AtomicFile::create(path).map_err(atomic_err)?;
    // On any error `out` is dropped here, which deletes the temporary; the target is untouched.
    body(&mut out).map_err(|e| e.at(path))?;
    out.commit().map_err(atomic_err)
}
