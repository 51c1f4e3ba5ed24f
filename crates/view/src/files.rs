//! `/files/…`: a path of the run resolved so that nothing outside it is ever reached.
//!
//! Each segment is percent-decoded once and refused when it is empty, `.` or `..`, holds a
//! NUL, `/` or `\`, or starts with a dot (the lock, the generations and temporary names are
//! not the run's files). The file is then opened, and the path resolved with every symlink
//! followed must lie inside the generation (or, for a report beside the run, be a regular
//! file directly in `OUT`) and be the file that was opened: a symlink inside the run that
//! points out is refused like `..`, also when it is swapped in between the check and the
//! open. Unix checks the opened file by device and inode (Linux lists a folder through its
//! open descriptor); other platforms check the path just before opening it.

use std::fs::{self, File};
use std::path::{Path, PathBuf};

/// What a `/files/…` path names.
#[derive(Debug)]
pub(crate) enum Found {
    /// A regular file, opened, with its length.
    File(File, u64, PathBuf),
    /// A folder of the run: its visible entries (name, is a folder, bytes), sorted.
    Dir(Vec<(String, bool, u64)>),
}

/// Why a `/files/…` path is not served.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Refused {
    /// A segment that is never a name of the run (`..`, NUL, a dot name, bad encoding).
    BadPath,
    /// Nothing there, or something outside the run.
    NotFound,
}

/// The decoded segments of `raw` (the part after `/files/`, still percent-encoded).
pub(crate) fn segments(raw: &str) -> Result<Vec<String>, Refused> {
    if raw.is_empty() {
        return Ok(Vec::new());
    }
    let raw = raw.strip_suffix('/').unwrap_or(raw);
    raw.split('/')
        .map(|s| {
            let seg = urlencoding::decode(s).map_err(|_| Refused::BadPath)?;
            let bad = seg.is_empty() || seg.starts_with('.') || seg.contains(['\0', '/', '\\']);
            if bad {
                Err(Refused::BadPath)
            } else {
                Ok(seg.into_owned())
            }
        })
        .collect()
}

/// Resolves `segs` in the run whose generation folder is `gen_dir` inside `out`.
pub(crate) fn find(out: &Path, gen_dir: &Path, segs: &[String]) -> Result<Found, Refused> {
    let rel: PathBuf = segs.iter().collect();
    let in_gen = gen_dir.join(&rel);
    let (base, path) = if segs.is_empty() || fs::symlink_metadata(gen_dir.join(&segs[0])).is_ok() {
        (gen_dir.to_path_buf(), in_gen)
    } else if segs.len() == 1
        && fs::symlink_metadata(out.join(&segs[0])).is_ok_and(|m| m.file_type().is_file())
    {
        (out.to_path_buf(), out.join(&segs[0]))
    } else {
        return Err(Refused::NotFound);
    };
    let base = fs::canonicalize(base).map_err(|_| Refused::NotFound)?;
    // Opened first, then checked: what is served is the file opened, so a symlink swapped
    // in after the check cannot redirect it.
    let file = File::open(&path).map_err(|_| Refused::NotFound)?;
    let (file, real) = verify(file, &path, &base)?;
    let meta = file.metadata().map_err(|_| Refused::NotFound)?;
    if meta.is_dir() {
        let mut entries: Vec<(String, bool, u64)> = list(&file, &real)?
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                let m = e.metadata().ok()?;
                (!name.starts_with('.')).then_some((name, m.is_dir(), m.len()))
            })
            .collect();
        entries.sort();
        return Ok(Found::Dir(entries));
    }
    if !meta.is_file() {
        return Err(Refused::NotFound);
    }
    Ok(Found::File(file, meta.len(), real))
}

/// The open `file` and its real path, if `path` (what was opened) resolves inside `base`
/// (canonical) to that same file.
fn verify(file: File, path: &Path, base: &Path) -> Result<(File, PathBuf), Refused> {
    let real = fs::canonicalize(path).map_err(|_| Refused::NotFound)?;
    if real.starts_with(base) && same_file(&file, &real) {
        Ok((file, real))
    } else {
        Err(Refused::NotFound)
    }
}

/// Whether the open `file` is the file at `real` (a path with no symlink left, inside the
/// run). On Unix by device and inode: a file opened through a link that pointed out of
/// the run is another inode than the one inside it. Elsewhere the path was checked just
/// before it was opened, and that is all.
#[cfg(unix)]
fn same_file(file: &File, real: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(real)) {
        (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, _real: &Path) -> bool {
    true
}

/// The entries of the open folder `dir`: on Linux read through the descriptor itself
/// (`/proc/self/fd/N`), so the listing is of the folder checked; elsewhere of `real`.
fn list(dir: &File, real: &Path) -> Result<fs::ReadDir, Refused> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        if let Ok(r) = fs::read_dir(format!("/proc/self/fd/{}", dir.as_raw_fd())) {
            return Ok(r);
        }
    }
    let _ = dir;
    fs::read_dir(real).map_err(|_| Refused::NotFound)
}

/// The `Content-Type` for a file name.
pub(crate) fn content_type(name: &str) -> &'static str {
    let ext = name
        .rsplit_once('.')
        .map_or("", |(_, e)| e)
        .to_ascii_lowercase();
    match ext.as_str() {
        "csv" => "text/csv; charset=utf-8",
        "json" => "application/json",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "glb" => "model/gltf-binary",
        "gltf" => "model/gltf+json",
        "obj" | "txt" => "text/plain; charset=utf-8",
        "ply" => "application/octet-stream",
        "npy" => "application/octet-stream",
        "html" => "text/html; charset=utf-8",
        "js" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "svg" => "image/svg+xml",
        _ => "application/octet-stream",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_every_traversal_spelling() {
        for raw in [
            "..",
            "../x",
            "a/../../x",
            "%2e%2e/x",
            "%2E%2E",
            "a%2f..%2f..",
            "a%5c..",
            "x%00",
            ".cafm.lock",
            ".cafm-gen-1/params.csv",
            "a//b",
            "%2fetc%2fpasswd",
            "%ff",
        ] {
            assert_eq!(segments(raw).err(), Some(Refused::BadPath), "{raw}");
        }
        assert_eq!(segments("meshes/a%20b.glb").unwrap(), ["meshes", "a b.glb"]);
        // Decoded once: `%252e` is the name `%2e`, which is not a traversal.
        assert_eq!(segments("%252e%252e").unwrap(), ["%2e%2e"]);
    }

    /// A run folder, a folder outside it holding `secret.txt`, and the generation folder
    /// (with `sub`, which may be empty, made inside it).
    fn run_and_secret(sub: &str) -> (tempfile::TempDir, tempfile::TempDir, PathBuf) {
        let out = tempfile::tempdir().unwrap();
        let secret = tempfile::tempdir().unwrap();
        fs::write(secret.path().join("secret.txt"), "secret").unwrap();
        let gen_dir = out.path().join(".cafm-gen-1");
        fs::create_dir_all(gen_dir.join(sub)).unwrap();
        (out, secret, gen_dir)
    }

    #[test]
    fn a_link_swapped_between_open_and_check_is_refused() {
        let (_out, secret, gen_dir) = run_and_secret("");
        fs::write(gen_dir.join("inside.csv"), "inside").unwrap();
        let link = gen_dir.join("swap.csv");
        std::os::unix::fs::symlink(secret.path().join("secret.txt"), &link).unwrap();
        // Opened while the link pointed out; by the check it points in.
        let opened = File::open(&link).unwrap();
        fs::remove_file(&link).unwrap();
        std::os::unix::fs::symlink(gen_dir.join("inside.csv"), &link).unwrap();
        let base = fs::canonicalize(&gen_dir).unwrap();
        assert_eq!(verify(opened, &link, &base).err(), Some(Refused::NotFound));
        let opened = File::open(&link).unwrap();
        assert!(
            verify(opened, &link, &base).is_ok(),
            "a link inside the run is served"
        );
    }

    #[test]
    fn a_symlink_out_of_the_run_is_not_followed() {
        let (out, secret, gen_dir) = run_and_secret("meshes");
        fs::write(gen_dir.join("meshes/a.obj"), "v 0 0 0\n").unwrap();
        std::os::unix::fs::symlink(secret.path(), gen_dir.join("meshes/out")).unwrap();
        std::os::unix::fs::symlink(secret.path().join("secret.txt"), gen_dir.join("s.txt"))
            .unwrap();
        let seg = |s: &str| segments(s).unwrap();
        assert!(matches!(
            find(out.path(), &gen_dir, &seg("meshes/a.obj")),
            Ok(Found::File(..))
        ));
        for p in ["meshes/out/secret.txt", "meshes/out", "s.txt", "nothing"] {
            assert_eq!(
                find(out.path(), &gen_dir, &seg(p)).err(),
                Some(Refused::NotFound),
                "{p}"
            );
        }
        let Ok(Found::Dir(list)) = find(out.path(), &gen_dir, &seg("meshes")) else {
            panic!("meshes/ is listed");
        };
        assert_eq!(
            list.iter().map(|e| e.0.as_str()).collect::<Vec<_>>(),
            ["a.obj", "out"]
        );
    }
}
