//! Temporary names: `.NAME.XXXXXX.cafm.partial` beside the target, created exclusively, so a
//! later run can recognise (and remove) what a killed one left, and only that.

use std::ffi::OsStr;
use std::fs::{File, OpenOptions};
use std::hash::{BuildHasher, Hasher};
use std::io;
use std::path::{Path, PathBuf};

/// The suffix of every temporary file or folder cafm creates while writing.
pub const TEMP_SUFFIX: &str = ".cafm.partial";

/// Length of the random part of a temporary name.
const RANDOM_LEN: usize = 6;

/// Names tried before giving up (each taken only by a file that already has it).
const ATTEMPTS: u32 = 1 << 10;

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

/// Six random alphanumeric characters. The standard library's per-process random hash keys
/// are the source: unpredictable enough for a name that is created exclusively anyway.
fn random_part() -> String {
    const ALNUM: &[u8] = b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
    let mut h = std::hash::RandomState::new().build_hasher();
    h.write_u64(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64),
    );
    let mut bits = h.finish();
    (0..RANDOM_LEN)
        .map(|_| {
            let c = ALNUM[(bits % ALNUM.len() as u64) as usize] as char;
            bits /= ALNUM.len() as u64;
            c
        })
        .collect()
}

/// A temporary name for `name` in `dir` that nothing has yet: `.NAME.XXXXXX.cafm.partial`
/// (checked, not reserved: for symlinks and folders, which are created by the caller).
pub fn temp_path(dir: &Path, name: &str) -> PathBuf {
    loop {
        let p = dir.join(format!(".{name}.{}{TEMP_SUFFIX}", random_part()));
        if std::fs::symlink_metadata(&p).is_err() {
            return p;
        }
    }
}

/// Creates a new temporary file for the target file name `name` in `dir`, exclusively, with
/// the mode `File::create` gives (`0o666` less the umask). The error is the OS error alone:
/// the caller names the target, not the temporary.
pub(crate) fn create_temp(dir: &Path, name: &OsStr) -> io::Result<(File, PathBuf)> {
    let name = name.to_string_lossy();
    for _ in 0..ATTEMPTS {
        let path = dir.join(format!(".{name}.{}{TEMP_SUFFIX}", random_part()));
        let mut options = OpenOptions::new();
        options.read(true).write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            // Passed to open(2), which applies the umask, as File::create does.
            options.mode(0o666);
        }
        match options.open(&path) {
            Ok(file) => return Ok((file, path)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AlreadyExists,
        "no free temporary name beside the file",
    ))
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

    #[test]
    fn made_names_are_temp_names_and_differ() {
        let dir = Path::new("/nonexistent-cafm-dir");
        let a = temp_path(dir, "params.csv");
        let b = temp_path(dir, "params.csv");
        assert_ne!(a, b);
        for p in [a, b] {
            assert!(is_temp_name(p.file_name().unwrap()), "{}", p.display());
        }
    }
}
