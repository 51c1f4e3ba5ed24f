//! Reading a file's bytes with the rules that make a file from the internet harmless:
//! regular files only, and never more bytes than the file has (or a caller's limit).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::error::MeshError;

/// The bytes of the regular file `path` (symlinks followed), at most `limit` of them
/// (`None`: the whole file). The type is checked before opening, so a FIFO is never
/// opened (which would block) and a device such as `/dev/zero` is never read; the read
/// is capped by the size the file had when opened.
pub(crate) fn read_regular_file(path: &Path, limit: Option<u64>) -> Result<Vec<u8>, MeshError> {
    let io = |source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(MeshError::NotRegularFile {
            path: path.to_path_buf(),
            kind: cafm_atomic::kind_name(&meta),
        });
    }
    let file = File::open(path).map_err(io)?;
    // Checked again on the open handle: the path may have been replaced in between.
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(MeshError::NotRegularFile {
            path: path.to_path_buf(),
            kind: cafm_atomic::kind_name(&meta),
        });
    }
    let cap = limit.map_or(meta.len(), |l| l.min(meta.len()));
    let mut bytes = Vec::with_capacity(usize::try_from(cap).unwrap_or(0));
    file.take(cap).read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}
