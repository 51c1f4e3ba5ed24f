//! The one way cafm writes a file.
//!
//! [`AtomicFile`] writes to a temporary file in the target's own folder (so the final rename
//! stays on one file system, where `rename(2)` is atomic), fsyncs it, and renames it over the
//! target only on [`AtomicFile::commit`]. A reader sees the old file or the complete new one,
//! never a part; an error or a drop before the commit deletes the temporary file and leaves
//! the target untouched.
//!
//! The target must be a regular file or absent. A symlink, folder, FIFO, socket or device
//! node at the target is refused with [`AtomicError::NotRegular`] before anything is written:
//! a rename would replace the node itself (as root, `--out /dev/full` would otherwise turn
//! `/dev/full` into a regular file).
//!
//! New files get the mode `File::create` gives (`0o666` less the umask, so `0o644` under the
//! usual `022`), not tempfile's private `0o600`.
//!
//! Temporary names are `.NAME.XXXXXX.cafm.partial` ([`is_temp_name`] recognises them), so a
//! later run can remove what a killed one left behind, and only that.
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("hello.txt");
//! let mut f = cafm_atomic::AtomicFile::create(&path)?;
//! f.write_all(b"hello\n")?;
//! assert!(!path.exists()); // nothing is visible before the commit
//! f.commit()?;
//! assert_eq!(std::fs::read(&path)?, b"hello\n");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::ffi::OsStr;
use std::fmt;
use std::fs;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

/// The suffix of every temporary file or folder cafm creates while writing.
pub const TEMP_SUFFIX: &str = ".cafm.partial";

/// Length of the random part of a temporary name (tempfile's default).
const RANDOM_LEN: usize = 6;

/// What a non-regular target is, for the error message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TargetKind {
    /// A symbolic link (dangling or not).
    Symlink,
    /// A folder.
    Directory,
    /// A named pipe.
    Fifo,
    /// A character device such as `/dev/full` or `/dev/null`.
    CharDevice,
    /// A block device.
    BlockDevice,
    /// A Unix socket.
    Socket,
    /// Anything else that is not a regular file.
    Other,
}

impl fmt::Display for TargetKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TargetKind::Symlink => "symbolic link",
            TargetKind::Directory => "folder",
            TargetKind::Fifo => "named pipe (FIFO)",
            TargetKind::CharDevice => "character device",
            TargetKind::BlockDevice => "block device",
            TargetKind::Socket => "socket",
            TargetKind::Other => "special file",
        })
    }
}

/// Why a file could not be written. The target is untouched in every case.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AtomicError {
    /// Creating, writing, syncing or renaming failed (a full disk, a missing or read-only
    /// folder, …).
    #[error("{path}: {source}")]
    Io {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The target exists and is not a regular file.
    #[error("{path}: is a {kind}; cafm writes only regular files and will not replace it")]
    NotRegular {
        /// The target.
        path: PathBuf,
        /// What is there.
        kind: TargetKind,
    },
}

impl AtomicError {
    /// The target file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            AtomicError::Io { path, .. } | AtomicError::NotRegular { path, .. } => path,
        }
    }

    /// The target and an `io::Error` whose message does not repeat the path: for crates whose
    /// error type has an `Io { path, source }` variant of its own.
    pub fn into_parts(self) -> (PathBuf, io::Error) {
        match self {
            AtomicError::Io { path, source } => (path, source),
            AtomicError::NotRegular { path, kind } => (
                path,
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("is a {kind}; cafm writes only regular files and will not replace it"),
                ),
            ),
        }
    }

    fn io(path: &Path, source: io::Error) -> Self {
        AtomicError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

impl From<AtomicError> for io::Error {
    fn from(e: AtomicError) -> Self {
        let kind = match &e {
            AtomicError::Io { source, .. } => source.kind(),
            AtomicError::NotRegular { .. } => io::ErrorKind::InvalidInput,
        };
        io::Error::new(kind, e)
    }
}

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

/// The folder a path's file lives in (`.` for a bare file name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A tempfile builder for a temporary sibling of `name`: `.NAME.XXXXXX.cafm.partial`, created
/// with the umask-honouring default mode.
fn temp_builder(prefix: &str) -> tempfile::Builder<'_, 'static> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix).suffix(TEMP_SUFFIX).rand_bytes(RANDOM_LEN);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // The mode is passed to open(2), which applies the umask, as File::create does.
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    b
}

/// Whether `name` (a file name, not a path) has the shape of a temporary name cafm creates:
/// `.NAME.XXXXXX.cafm.partial` with six random alphanumeric characters.
pub fn is_temp_name(name: &OsStr) -> bool {
    let Some(name) = name.to_str() else {
        return false;
    };
    let Some(rest) = name.strip_suffix(TEMP_SUFFIX) else {
        return false;
    };
    let Some(rest) = rest.strip_prefix('.') else {
        return false;
    };
    let Some((stem, random)) = rest.rsplit_once('.') else {
        return false;
    };
    !stem.is_empty()
        && random.len() == RANDOM_LEN
        && random.bytes().all(|b| b.is_ascii_alphanumeric())
}

/// A file being written under a temporary name next to its target; [`AtomicFile::commit`]
/// puts it in place. Writes are buffered. Dropping it without a commit deletes the temporary
/// file.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    tmp: BufWriter<NamedTempFile>,
}

impl AtomicFile {
    /// Starts writing `path`: checks the target ([`check_target`]) and creates the temporary
    /// file in its folder (which must exist).
    pub fn create(path: &Path) -> Result<Self, AtomicError> {
        Self::with_capacity(path, 1 << 16)
    }

    /// As [`AtomicFile::create`], with a write buffer of `capacity` bytes.
    pub fn with_capacity(path: &Path, capacity: usize) -> Result<Self, AtomicError> {
        let Some(name) = path.file_name() else {
            return Err(AtomicError::io(
                path,
                io::Error::new(io::ErrorKind::InvalidInput, "not a file path"),
            ));
        };
        check_target(path)?;
        let prefix = format!(".{}.", name.to_string_lossy());
        let tmp = temp_builder(&prefix)
            .tempfile_in(parent_of(path))
            .map_err(|e| AtomicError::io(path, e))?;
        Ok(Self {
            target: path.to_path_buf(),
            tmp: BufWriter::with_capacity(capacity, tmp),
        })
    }

    /// The file this will become.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes and fsyncs the content, checks the target again, renames the temporary file
    /// over it and fsyncs the folder. On error the target is unchanged and the temporary file
    /// is deleted.
    pub fn commit(self) -> Result<(), AtomicError> {
        let dir = parent_of(&self.target).to_path_buf();
        let path = self.target.clone();
        self.commit_without_dir_sync()?;
        sync_dir(&dir).map_err(|e| AtomicError::io(&path, e))
    }

    /// As [`AtomicFile::commit`] but without the folder's fsync, for many files written into
    /// one folder that the caller syncs once with [`sync_dir`] before relying on them (a
    /// folder fsync costs as much as a file's: 4 ms here, per mesh of a 44,800-row run).
    pub fn commit_without_dir_sync(self) -> Result<(), AtomicError> {
        let path = self.target;
        let io = |e| AtomicError::io(&path, e);
        let tmp = self.tmp.into_inner().map_err(|e| io(e.into_error()))?;
        tmp.as_file().sync_all().map_err(io)?;
        // Narrows the window in which a node created after `create` would be replaced.
        check_target(&path)?;
        tmp.persist(&path).map_err(|e| io(e.error))?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.tmp.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.tmp.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.tmp.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.tmp.seek(pos)
    }
}

/// Writes `contents` to `path` atomically (the whole-buffer form of [`AtomicFile`]).
pub fn write(path: &Path, contents: impl AsRef<[u8]>) -> Result<(), AtomicError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(contents.as_ref())
        .map_err(|e| AtomicError::io(path, e))?;
    f.commit()
}

/// Fsyncs a folder so a rename in it survives a power cut. Some file systems cannot sync a
/// folder (they report `InvalidInput` or `Unsupported`); that is not an error of the write.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        match fs::File::open(dir).and_then(|d| d.sync_all()) {
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::InvalidInput | io::ErrorKind::Unsupported
                ) =>
            {
                Ok(())
            }
            r => r,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_are_recognised_and_nothing_else() {
        assert!(is_temp_name(OsStr::new(".params.csv.a1B2c3.cafm.partial")));
        assert!(is_temp_name(OsStr::new(".x.000000.cafm.partial")));
        for other in [
            "params.csv",
            ".params.csv.a1B2c3.partial",
            "params.csv.a1B2c3.cafm.partial",
            ".params.csv.a1B2c.cafm.partial",
            ".params.csv.a1B2c!.cafm.partial",
            "..a1B2c3.cafm.partial",
            ".cafm.partial",
        ] {
            assert!(!is_temp_name(OsStr::new(other)), "{other}");
        }
    }
}
