//! Atomic file writes: write a temporary file next to the target, then rename it over
//! the target, so readers never see a partial file and a failed write changes nothing.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::MeshError;

/// Writes `path` atomically with `body`, which writes the whole content to its writer.
///
/// The temporary file lives in the target's directory so the final rename stays on one
/// file system (a cross-device rename is not atomic).
pub(crate) fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> Result<(), MeshError>,
) -> Result<(), MeshError> {
    let io = |source: std::io::Error| MeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // tempfile creates 0600 files; an exported mesh should be readable like any file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let tmp = builder.tempfile_in(dir).map_err(io)?;
    let mut out = BufWriter::new(tmp);
    // On any error `tmp` is dropped here, which deletes it; the target is untouched.
    body(&mut out).map_err(|e| e.at(path))?;
    let tmp = out.into_inner().map_err(|e| io(e.into_error()))?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}
