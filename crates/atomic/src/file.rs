//! [`AtomicFile`]: a file written under a temporary name beside its target and renamed over
//! it once complete.

use std::fs::{self, File};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use tempfile::TempPath;

use crate::error::AtomicError;
use crate::target::check_target;
use crate::temp::create_temp;

/// The folder a path's file lives in (`.` for a bare file name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A file being written under a temporary name next to its target; [`AtomicFile::commit`]
/// puts it in place. Writes are buffered. Dropping it without a commit deletes the temporary
/// file.
///
/// Every error names the target. The temporary file is written through a plain [`File`]
/// (tempfile's own writer would add `at path "….cafm.partial"` to each error, a name the user
/// never chose and that is gone once the write fails).
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    file: BufWriter<File>,
    /// Deletes the temporary file when dropped before the commit.
    temp: TempPath,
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
        let (file, temp) =
            create_temp(parent_of(path), name).map_err(|e| AtomicError::io(path, e))?;
        let temp = TempPath::try_from_path(&temp).map_err(|e| {
            let _ = fs::remove_file(&temp);
            AtomicError::io(path, e)
        })?;
        Ok(Self {
            target: path.to_path_buf(),
            file: BufWriter::with_capacity(capacity, file),
            temp,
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
    /// folder fsync costs as much as a file's).
    pub fn commit_without_dir_sync(self) -> Result<(), AtomicError> {
        let Self { target, file, temp } = self;
        let io = |e| AtomicError::io(&target, e);
        let file = file.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        drop(file);
        // Narrows the window in which a node created after `create` would be replaced.
        check_target(&target)?;
        temp.persist(&target).map_err(|e| io(e.error))?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.file.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.file.seek(pos)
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
