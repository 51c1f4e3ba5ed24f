//! Atomic file writes, through the project's one writer (`cafm-atomic`): a temporary file next
//! to the target, renamed over it, so readers never see a partial file and a failed write
//! changes nothing; symlinks, devices, FIFOs and folders at the target are refused.

use std::io::Write;
use std::path::Path;

use crate::error::MeshError;

fn atomic_err(e: cafm_atomic::AtomicError) -> MeshError {
    let (path, source) = e.into_parts();
    MeshError::Io { path, source }
}

/// An I/O error without the temporary file's name: the temporary file's writer reports
/// `<error> at path "<dir>/.NAME.XXXXXX.cafm.partial"`, a name the user never chose and
/// that is gone once the write fails; the error names the user's path instead.
fn without_temp_path(e: std::io::Error) -> std::io::Error {
    let text = e.to_string();
    match text.find(" at path \"") {
        Some(at) if e.get_ref().is_some() => std::io::Error::new(e.kind(), &text[..at]),
        _ => e,
    }
}

/// Writes `path` atomically with `body`, which writes the whole content to its writer.
pub(crate) fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> Result<(), MeshError>,
) -> Result<(), MeshError> {
    let mut out = cafm_atomic::AtomicFile::create(path).map_err(atomic_err)?;
    // On any error `out` is dropped here, which deletes the temporary; the target is untouched.
    body(&mut out).map_err(|e| match e.at(path) {
        MeshError::Io { path, source } => MeshError::Io {
            path,
            source: without_temp_path(source),
        },
        other => other,
    })?;
    out.commit().map_err(atomic_err)
}

#[cfg(test)]
mod tests {
    use std::io::{Seek, Write};

    /// A real write error of the temporary file's writer (a read-only handle behind a
    /// `NamedTempFile`): its message names the temporary path until it is stripped.
    #[test]
    fn write_errors_do_not_name_the_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let tmp = dir.path().join(".mesh.ply.AbC123.cafm.partial");
        std::fs::write(&tmp, b"").unwrap();
        let read_only = std::fs::File::open(&tmp).unwrap();
        let mut named = tempfile::NamedTempFile::from_parts(
            read_only,
            tempfile::TempPath::try_from_path(&tmp).unwrap(),
        );
        let _ = named.rewind();
        let e = named.write_all(b"ply\n").unwrap_err();
        assert!(e.to_string().contains("cafm.partial"), "{e}");
        let kind = e.kind();
        let e = super::without_temp_path(e);
        assert!(!e.to_string().contains("cafm.partial"), "{e}");
        assert_eq!(e.kind(), kind);
    }
}
