//! The atomic writer against the file system: content, mode, refusals, and what a failure
//! leaves behind.

use std::io::Write;
use std::path::Path;
use std::process::Command;

use cafm_atomic::{AtomicError, AtomicFile, TargetKind, check_target, is_temp_name, write};

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The process's umask, from `/proc/self/status` (reading it through libc would need unsafe).
fn umask() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Umask:"))?;
    u32::from_str_radix(line["Umask:".len()..].trim(), 8).ok()
}

#[test]
fn writes_the_content_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.txt");
    write(&path, b"first\n").unwrap();
    write(&path, b"second\n").unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"second\n");
    assert_eq!(names(dir.path()), ["a.txt"]);
}

#[cfg(unix)]
#[test]
fn new_files_get_the_umask_mode_not_0600() {
    use std::os::unix::fs::PermissionsExt;
    let Some(mask) = umask() else {
        cafm_testdata::skip(
            "new_files_get_the_umask_mode_not_0600",
            "no /proc/self/status",
        );
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.bin");
    write(&path, b"x").unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o666 & !mask, "umask {mask:o}");
}

#[test]
fn a_drop_before_commit_leaves_the_old_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("keep.csv");
    write(&path, b"old\n").unwrap();
    {
        let mut f = AtomicFile::create(&path).unwrap();
        f.write_all(b"half a new fi").unwrap();
        // The temporary is visible in the folder under the recognisable name.
        let tmp: Vec<String> = names(dir.path())
            .into_iter()
            .filter(|n| n != "keep.csv")
            .collect();
        assert_eq!(tmp.len(), 1);
        assert!(is_temp_name(tmp[0].as_ref()), "{tmp:?}");
        assert!(tmp[0].starts_with(".keep.csv."), "{tmp:?}");
    }
    assert_eq!(std::fs::read(&path).unwrap(), b"old\n");
    assert_eq!(names(dir.path()), ["keep.csv"]);
}

#[test]
fn a_missing_folder_is_an_error_naming_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/folder/x.csv");
    let err = write(&path, b"x").unwrap_err();
    assert!(matches!(err, AtomicError::Io { .. }), "{err:?}");
    assert_eq!(err.path(), path);
    let msg = err.to_string();
    assert!(msg.contains("no/such/folder/x.csv"), "{msg}");
    // The file asked for, never the temporary name it would have been written under
    // (`.x.csv.AbC123.cafm.partial`): issue 25. xtask's full-disk test covers the writes.
    assert!(
        !msg.contains(".cafm.partial") && !msg.contains("at path"),
        "{msg}"
    );
}

fn refused(path: &Path, kind: TargetKind) {
    let err = write(path, b"x").unwrap_err();
    match &err {
        AtomicError::NotRegular { path: p, kind: k } => {
            assert_eq!(p, path);
            assert_eq!(*k, kind);
        }
        other => panic!("{}: expected a refusal, got {other:?}", path.display()),
    }
    let msg = err.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains(&kind.to_string()), "{msg}");
}

#[cfg(unix)]
#[test]
fn symlinks_are_refused_and_neither_link_nor_file_changes() {
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real.txt");
    std::fs::write(&real, b"real\n").unwrap();
    let link = dir.path().join("link.txt");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    refused(&link, TargetKind::Symlink);
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read(&real).unwrap(), b"real\n");
    // A dangling link too: renaming over it would silently drop the link.
    let dangling = dir.path().join("dangling");
    std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
    refused(&dangling, TargetKind::Symlink);
    assert_eq!(names(dir.path()), ["dangling", "link.txt", "real.txt"]);
}

#[test]
fn folders_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    refused(&sub, TargetKind::Directory);
    assert!(sub.is_dir());
    assert_eq!(names(dir.path()), ["sub"]);
}

#[cfg(unix)]
#[test]
fn fifos_are_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    if !Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        cafm_testdata::skip("fifos_are_refused_without_blocking", "mkfifo unavailable");
        return;
    }
    refused(&fifo, TargetKind::Fifo);
    assert_eq!(names(dir.path()), ["pipe"]);
}

#[cfg(unix)]
#[test]
fn device_nodes_are_refused_even_as_root() {
    use std::os::unix::fs::FileTypeExt;
    // /dev/full and /dev/null are only inspected, never written: the refusal is checked on a
    // private copy of /dev/full's node (major 1, minor 7) where mknod is allowed.
    for dev in ["/dev/full", "/dev/null"] {
        let err = check_target(Path::new(dev)).unwrap_err();
        assert!(matches!(
            err,
            AtomicError::NotRegular {
                kind: TargetKind::CharDevice,
                ..
            }
        ));
    }
    let dir = tempfile::tempdir().unwrap();
    let node = dir.path().join("full");
    if !Command::new("mknod")
        .arg(&node)
        .args(["c", "1", "7"])
        .status()
        .is_ok_and(|s| s.success())
    {
        cafm_testdata::skip(
            "device_nodes_are_refused_even_as_root",
            "mknod not permitted",
        );
        return;
    }
    refused(&node, TargetKind::CharDevice);
    assert!(
        std::fs::symlink_metadata(&node)
            .unwrap()
            .file_type()
            .is_char_device()
    );
    assert_eq!(names(dir.path()), ["full"]);
}
