//! A run's outputs commit as one set: kills at every step of the commit, concurrent runs on
//! one folder, leftovers of killed runs, a full disk, an unwritable folder, and outputs that
//! would overwrite inputs.
//!
//! Kills are real process exits: the test re-runs its own binary on the `child_run` test with
//! `CAFM_FAILPOINT_RENAME=N`, which makes the library exit just before the Nth step.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use cafm_dataset::{
    CURRENT_LINK, Collision, DatasetError, FAILPOINT_EXIT, FAILPOINT_VAR, GENERATION_PREFIX,
    GuardError, InputFormat, Job, LOCK_FILE, RunOption, RunOptions, SyntheticSpec, synthetic_rows,
    write_synthetic,
};
use cafm_model::{MorphableModel, Spread};
use common::{synthetic_model, temp_dir};

const CHILD_INPUT: &str = "CAFM_TEST_CHILD_INPUT";
const CHILD_OUT: &str = "CAFM_TEST_CHILD_OUT";
const CHILD_OUTPUTS: &str = "CAFM_TEST_CHILD_OUTPUTS";
/// The child's exit code when the folder was locked by another run.
const LOCKED_EXIT: i32 = 3;

/// Steps between the starts of two concurrent runs (a run takes a few hundred ms here).
const STAGGER_MS: u64 = 120;

const OUTPUTS: &str = "params,landmarks,cafm,meshes-obj";

fn options(landmarks: &Path, out: &Path, outputs: &str) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        outputs: outputs.parse().unwrap(),
        threads: Some(1),
        ..RunOptions::new(landmarks)
    }
}

fn input(model: &MorphableModel, dir: &Path, name: &str, rows: usize, seed: u64) -> PathBuf {
    let scheme = model.scheme("cafm13").unwrap().clone();
    let spec = SyntheticSpec {
        rows,
        seed,
        noise_px: 0.5,
        spread: Spread::Sigma,
        ..SyntheticSpec::default()
    };
    let path = dir.join(name);
    write_synthetic(
        &path,
        InputFormat::Csv,
        &scheme,
        synthetic_rows(model, &scheme, spec).unwrap(),
    )
    .unwrap();
    path
}

/// Not a test of its own: the body of a child process (does nothing unless the parent set
/// the variables).
#[test]
fn child_run() {
    let (Some(input), Some(out)) = (std::env::var_os(CHILD_INPUT), std::env::var_os(CHILD_OUT))
    else {
        return;
    };
    let outputs = std::env::var(CHILD_OUTPUTS).unwrap_or_else(|_| OUTPUTS.into());
    let model = synthetic_model();
    let o = options(Path::new(&input), Path::new(&out), &outputs);
    match cafm_dataset::run(&model, o, &mut |_| {}) {
        Ok(_) => {}
        Err(DatasetError::Locked { .. }) => std::process::exit(LOCKED_EXIT),
        Err(e) => panic!("{e}"),
    }
}

fn child(input: &Path, out: &Path, failpoint: Option<u64>) -> Command {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args(["--exact", "child_run", "--test-threads", "1", "--nocapture"])
        .env(CHILD_INPUT, input)
        .env(CHILD_OUT, out)
        .env_remove(FAILPOINT_VAR)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if let Some(n) = failpoint {
        c.env(FAILPOINT_VAR, n.to_string());
    }
    c
}

fn csv_rows(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().count() - 1
}

fn npy_rows(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    npy.shape()[0] as usize
}

/// What a reader sees at the documented top-level paths: one complete run, or nothing.
/// Returns the number of rows of that run (0 for nothing).
fn visible_run(out: &Path) -> usize {
    let summary_path = out.join("summary.json");
    if !summary_path.exists() {
        // Nothing committed yet: no output may be visible either.
        for name in ["params.csv", "fitted_landmarks.csv", "Scaler.npy", "meshes"] {
            assert!(!out.join(name).exists(), "{name} without summary.json");
        }
        return 0;
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary_path).unwrap()).unwrap();
    let run = summary["run"].as_str().unwrap();
    let current = std::fs::read_link(out.join(CURRENT_LINK)).unwrap();
    assert_eq!(current, Path::new(&format!("{GENERATION_PREFIX}{run}")));
    let rows = summary["rows"].as_u64().unwrap() as usize;
    for f in summary["files"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        assert!(out.join(f).exists(), "{f} listed but missing");
    }
    assert_eq!(csv_rows(&out.join("params.csv")), rows);
    assert_eq!(csv_rows(&out.join("fitted_landmarks.csv")), rows);
    for npy in cafm_dataset::CAFM_FILES {
        assert_eq!(npy_rows(&out.join(npy)), rows, "{npy}");
    }
    if out.join("meshes").exists() {
        let meshes = std::fs::read_dir(out.join("meshes")).unwrap().count();
        assert_eq!(meshes as u64, summary["fitted"].as_u64().unwrap());
    }
    rows
}

/// The names in `out`, sorted.
fn entries(out: &Path) -> BTreeSet<String> {
    std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// After a complete run: cafm's layout and nothing else of cafm's (no leftovers).
fn assert_clean(out: &Path, extra: &[&str]) {
    let mut expected: BTreeSet<String> = [
        "params.csv",
        "fitted_landmarks.csv",
        "meshes",
        "summary.json",
        CURRENT_LINK,
        LOCK_FILE,
    ]
    .iter()
    .chain(cafm_dataset::CAFM_FILES.iter())
    .chain(extra)
    .map(|s| s.to_string())
    .collect();
    let current = std::fs::read_link(out.join(CURRENT_LINK)).unwrap();
    expected.insert(current.to_string_lossy().into_owned());
    assert_eq!(entries(out), expected);
    let gen_entries = entries(&out.join(&current));
    assert!(
        gen_entries.iter().all(|n| !n.starts_with('.')),
        "temporary files left in the generation: {gen_entries:?}"
    );
}

#[test]
fn a_kill_at_any_step_of_the_commit_leaves_one_complete_run() {
    let model = synthetic_model();
    let dir = temp_dir("kill");
    let a = input(&model, dir.path(), "a.csv", 5, 1);
    let b = input(&model, dir.path(), "b.csv", 8, 2);
    let out = dir.path().join("out");

    // The first run's commit, killed at every step: nothing or all of it.
    let mut first_steps = 0;
    for n in 1.. {
        let status = child(&a, &out, Some(n)).status().unwrap();
        let rows = visible_run(&out);
        if status.code() == Some(0) {
            assert_eq!(rows, 5);
            first_steps = n - 1;
            break;
        }
        assert_eq!(status.code(), Some(FAILPOINT_EXIT), "step {n}");
        assert!(rows == 0 || rows == 5, "step {n}: {rows} rows");
        assert!(n < 100, "the commit never completed");
        // The next kill starts from a clean folder again.
        std::fs::remove_dir_all(&out).unwrap();
    }
    assert!(first_steps >= 10, "only {first_steps} steps");

    // Replacing run A by run B, killed at every step: A or B, complete, never a mix.
    let (mut saw_a, mut saw_b) = (0, 0);
    for n in 1.. {
        // Reset to a committed A (this run also removes what the killed run left).
        cafm_dataset::run(&model, options(&a, &out, OUTPUTS), &mut |_| {}).unwrap();
        assert_clean(&out, &[]);
        let status = child(&b, &out, Some(n)).status().unwrap();
        let rows = visible_run(&out);
        match rows {
            5 => saw_a += 1,
            8 => saw_b += 1,
            _ => panic!("step {n}: {rows} rows visible"),
        }
        if status.code() == Some(0) {
            assert_eq!(rows, 8);
            assert_clean(&out, &[]);
            break;
        }
        assert_eq!(status.code(), Some(FAILPOINT_EXIT), "step {n}");
        assert!(n < 100, "the commit never completed");
    }
    // Kills before the flip show A, kills after it B.
    assert!(saw_a >= 8 && saw_b >= 2, "A {saw_a} times, B {saw_b} times");
    let _ = std::io::Write::write_all(
        &mut std::io::stderr(),
        format!(
            "commit kill points: {first_steps} in a first run (nothing or all), {} replacing a \
             run (old run seen {saw_a} times, new run {} times, never a mix)\n",
            saw_a + saw_b - 1,
            saw_b - 1
        )
        .as_bytes(),
    );
}

#[test]
fn a_second_run_on_a_locked_folder_is_refused_and_the_first_completes() {
    let model = synthetic_model();
    let dir = temp_dir("lock");
    let a = input(&model, dir.path(), "a.csv", 300, 3);
    let b = input(&model, dir.path(), "b.csv", 7, 4);
    let out = dir.path().join("out");
    let job_a = Job::prepare(&model, options(&a, &out, "params")).unwrap();
    let (started_tx, started_rx) = std::sync::mpsc::channel();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    std::thread::scope(|s| {
        let first = s.spawn(move || {
            let mut once = Some(started_tx);
            job_a.run(&mut |_| {
                // Hold the run (and its lock) until the second run has been refused.
                if let Some(tx) = once.take() {
                    tx.send(()).unwrap();
                    go_rx.recv().unwrap();
                }
            })
        });
        started_rx.recv().unwrap();
        let result = cafm_dataset::run(&model, options(&b, &out, "params"), &mut |_| {});
        // Let the first run go before any assertion: a failed one must not leave it waiting.
        go_tx.send(()).unwrap();
        let err = result.unwrap_err();
        assert!(matches!(err, DatasetError::Locked { .. }), "{err:?}");
        assert_eq!(err.options(), [RunOption::Out]);
        let msg = err.to_string();
        assert!(
            msg.contains("another run is writing to this folder"),
            "{msg}"
        );
        assert!(msg.contains(&out.display().to_string()), "{msg}");
        let summary = first.join().unwrap().unwrap();
        assert_eq!(summary.rows, 300);
    });
    assert_eq!(csv_rows(&out.join("params.csv")), 300);
    // The lock went with the run: the next one proceeds.
    let s = cafm_dataset::run(&model, options(&b, &out, "params"), &mut |_| {}).unwrap();
    assert_eq!(s.rows, 7);
    assert_eq!(csv_rows(&out.join("params.csv")), 7);
}

#[test]
fn two_concurrent_processes_on_one_folder_never_mix() {
    let model = synthetic_model();
    let dir = temp_dir("concurrent");
    let a = input(&model, dir.path(), "a.csv", 120, 5);
    let b = input(&model, dir.path(), "b.csv", 80, 6);
    let out = dir.path().join("out");
    let mut refused = 0;
    for trial in 0..30 {
        let mut ca = child(&a, &out, None);
        let mut cb = child(&b, &out, None);
        ca.env(CHILD_OUTPUTS, "params,landmarks,cafm");
        cb.env(CHILD_OUTPUTS, "params,landmarks,cafm");
        let mut pa = ca.spawn().unwrap();
        // Staggered starts: some trials overlap fully, some only in part, some not at all.
        std::thread::sleep(std::time::Duration::from_millis(STAGGER_MS * (trial % 6)));
        let mut pb = cb.spawn().unwrap();
        let (sa, sb) = (pa.wait().unwrap(), pb.wait().unwrap());
        let codes = [sa.code(), sb.code()];
        assert!(
            codes
                .iter()
                .all(|c| *c == Some(0) || *c == Some(LOCKED_EXIT)),
            "trial {trial}: {codes:?}"
        );
        assert!(codes.contains(&Some(0)), "trial {trial}: both refused");
        refused += codes.iter().filter(|c| **c == Some(LOCKED_EXIT)).count();
        let rows = visible_run(&out);
        assert!(rows == 120 || rows == 80, "trial {trial}: {rows}");
    }
    // Both outcomes are legitimate; say how often the lock was contended.
    let _ = std::io::Write::write_all(
        &mut std::io::stderr(),
        format!("concurrent runs: {refused} of 30 trials had a refused second run\n").as_bytes(),
    );
}

#[test]
fn leftovers_of_killed_runs_are_removed_and_nothing_else() {
    let model = synthetic_model();
    let dir = temp_dir("leftovers");
    let a = input(&model, dir.path(), "a.csv", 4, 7);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    // What killed runs leave: atomic temporaries, a dead generation, the old layout's
    // temporaries (files and folders).
    let ours = [
        ".params.csv.Ab3dE9.cafm.partial",
        ".current.000000.cafm.partial",
        ".params.csv.AbC123.partial",
        ".Scaler.npy.zzzzzz.partial",
    ];
    for f in ours {
        std::fs::write(out.join(f), vec![0u8; 1000]).unwrap();
    }
    let ours_dirs = [
        ".cafm-gen-17",
        ".meshes.XyZ789.old",
        ".meshes.q1w2e3.partial",
    ];
    for d in ours_dirs {
        std::fs::create_dir_all(out.join(d).join("inner")).unwrap();
        std::fs::write(out.join(d).join("inner/x.obj"), b"v 0 0 0\n").unwrap();
    }
    // Things cafm did not create, however close the names.
    let theirs = [
        "notes.txt",
        ".hidden",
        ".params.csv.partial",
        ".notes.txt.AbC123.partial",
        ".params.csv.AbC1234.cafm.partial",
        "cafm-gen-1",
        ".cafm-gen-not ours",
    ];
    for f in theirs {
        std::fs::write(out.join(f), b"mine").unwrap();
    }
    std::fs::create_dir(out.join(".cafm-gen-")).unwrap();
    cafm_dataset::run(&model, options(&a, &out, OUTPUTS), &mut |_| {}).unwrap();
    let mut extra: Vec<&str> = theirs.to_vec();
    extra.push(".cafm-gen-");
    assert_clean(&out, &extra);
    for f in theirs {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), b"mine", "{f}");
    }
    assert_eq!(visible_run(&out), 4);
}

/// How an output folder refused for an input collides with it.
fn collision(err: &DatasetError) -> Option<&Collision> {
    match err {
        DatasetError::OutputIsInput(GuardError::FolderOverInput { collision, .. }) => {
            Some(collision)
        }
        _ => None,
    }
}

#[test]
fn outputs_that_would_overwrite_inputs_are_refused() {
    let model = synthetic_model();
    let dir = temp_dir("inputs");
    let a = input(&model, dir.path(), "a.csv", 4, 8);
    let out = dir.path().join("out");
    cafm_dataset::run(&model, options(&a, &out, OUTPUTS), &mut |_| {}).unwrap();
    let before = std::fs::read(out.join("params.csv")).unwrap();

    // The previous run's fitted landmarks fed back as input into the same folder.
    let fed_back = out.join("fitted_landmarks.csv");
    let err = Job::prepare(&model, options(&fed_back, &out, OUTPUTS)).unwrap_err();
    assert!(
        matches!(collision(&err), Some(Collision::IsAnOutput)),
        "{err:?}"
    );
    assert!(err.to_string().contains("fitted_landmarks.csv"), "{err}");
    assert_eq!(err.options(), [RunOption::Out]);
    // The same file reached through the generation folder.
    let via_gen = out
        .join(std::fs::read_link(out.join(CURRENT_LINK)).unwrap())
        .join("fitted_landmarks.csv");
    let err = Job::prepare(&model, options(&via_gen, &out, OUTPUTS)).unwrap_err();
    assert!(
        matches!(collision(&err), Some(Collision::IsAnOutput)),
        "{err:?}"
    );
    // `--out` at the landmark file itself.
    let err = Job::prepare(&model, options(&a, &a, OUTPUTS)).unwrap_err();
    assert!(
        matches!(collision(&err), Some(Collision::IsTheFolder)),
        "{err:?}"
    );
    // A hard link: another name for the input, as an old-layout params.csv.
    let legacy = dir.path().join("legacy");
    std::fs::create_dir(&legacy).unwrap();
    std::fs::hard_link(&a, legacy.join("params.csv")).unwrap();
    let err = Job::prepare(&model, options(&a, &legacy, OUTPUTS)).unwrap_err();
    assert!(
        matches!(collision(&err), Some(Collision::SameFileAs(_))),
        "{err:?}"
    );
    // An input that merely lives in the output folder is fine.
    let beside = input(&model, &out, "beside.csv", 3, 9);
    let s = cafm_dataset::run(&model, options(&beside, &out, OUTPUTS), &mut |_| {}).unwrap();
    assert_eq!(s.rows, 3);
    assert_ne!(std::fs::read(out.join("params.csv")).unwrap(), before);
    assert!(beside.exists());
}

#[cfg(unix)]
#[test]
fn something_else_at_an_output_name_is_refused_before_writing() {
    let model = synthetic_model();
    let dir = temp_dir("occupied");
    let a = input(&model, dir.path(), "a.csv", 4, 10);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let elsewhere = dir.path().join("elsewhere.csv");
    std::fs::write(&elsewhere, b"keep").unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("params.csv")).unwrap();
    let err = cafm_dataset::run(&model, options(&a, &out, OUTPUTS), &mut |_| {}).unwrap_err();
    assert!(
        matches!(err, DatasetError::OutputOccupied { .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("params.csv"), "{err}");
    assert_eq!(std::fs::read(&elsewhere).unwrap(), b"keep");
    let left: Vec<String> = entries(&out)
        .into_iter()
        .filter(|n| n != LOCK_FILE && n != "params.csv")
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn outputs_of_the_earlier_layout_are_replaced() {
    let model = synthetic_model();
    let dir = temp_dir("legacy");
    let a = input(&model, dir.path(), "a.csv", 4, 11);
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("meshes")).unwrap();
    std::fs::write(out.join("meshes/old.obj"), b"v 0 0 0\n").unwrap();
    for f in ["params.csv", "summary.json", "Scaler.npy"] {
        std::fs::write(out.join(f), b"old").unwrap();
    }
    cafm_dataset::run(&model, options(&a, &out, OUTPUTS), &mut |_| {}).unwrap();
    assert_eq!(visible_run(&out), 4);
    assert_clean(&out, &[]);
    assert!(!out.join("meshes/old.obj").exists());
}

/// Mounts a tmpfs of `size` at `dir` with `extra` options, or says why not.
fn mount_tmpfs(dir: &Path, options: &str) -> Result<(), String> {
    let status = Command::new("mount")
        .args(["-t", "tmpfs", "-o", options, "tmpfs"])
        .arg(dir)
        .stderr(Stdio::null())
        .status()
        .map_err(|e| format!("mount: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err("cannot mount a tmpfs here (needs root and mount rights)".into())
    }
}

struct Unmount(PathBuf);
impl Drop for Unmount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_is_a_clear_error_and_nothing_is_lost() {
    let test = "a_full_disk_is_a_clear_error_and_nothing_is_lost";
    let model = synthetic_model();
    let dir = temp_dir("fulldisk");
    let small = input(&model, dir.path(), "small.csv", 5, 12);
    let big = input(&model, dir.path(), "big.csv", 3000, 13);
    let mid = input(&model, dir.path(), "mid.csv", 800, 15);
    let mnt = dir.path().join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    if let Err(why) = mount_tmpfs(&mnt, "size=1m") {
        cafm_testdata::skip(test, &why);
        return;
    }
    let _unmount = Unmount(mnt.clone());
    let out = mnt.join("out");
    cafm_dataset::run(&model, options(&small, &out, OUTPUTS), &mut |_| {}).unwrap();
    let before = snapshot(&out);

    // Too big by the estimate: refused before anything is written.
    let err = Job::prepare(&model, options(&big, &out, OUTPUTS)).unwrap_err();
    assert!(matches!(err, DatasetError::DiskSpace { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("nothing was written") && msg.contains("free"),
        "{msg}"
    );
    assert_eq!(snapshot(&out), before);

    // Fits by the estimate, but the disk fills during the run (another program wrote a big
    // file): an error naming the file, the old outputs intact, no partial generation left.
    let job = Job::prepare(&model, options(&mid, &out, "params")).unwrap();
    let filler = mnt.join("filler");
    let mut f = std::fs::File::create(&filler).unwrap();
    let chunk = vec![1u8; 4096];
    while std::io::Write::write_all(&mut f, &chunk).is_ok() {}
    drop(f);
    let err = job.run(&mut |_| {}).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("No space left on device"), "{msg}");
    assert!(msg.contains(&mnt.display().to_string()), "{msg}");
    assert_eq!(snapshot(&out), before);
    std::fs::remove_file(&filler).unwrap();
    assert_clean(&out, &[]);
}

/// Every visible output's bytes, read through the documented paths.
fn snapshot(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for name in entries(out) {
        let p = out.join(&name);
        if name.starts_with('.') || name == CURRENT_LINK || p.is_dir() {
            continue;
        }
        v.push((name, std::fs::read(&p).unwrap()));
    }
    for e in std::fs::read_dir(out.join("meshes")).unwrap() {
        let e = e.unwrap();
        v.push((
            format!("meshes/{}", e.file_name().to_string_lossy()),
            std::fs::read(e.path()).unwrap(),
        ));
    }
    v.sort();
    v
}

#[test]
fn an_unwritable_folder_is_a_clear_error() {
    let test = "an_unwritable_folder_is_a_clear_error";
    let model = synthetic_model();
    let dir = temp_dir("readonly");
    let a = input(&model, dir.path(), "a.csv", 4, 14);
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    // Root ignores permission bits: use a read-only mount there.
    let _unmount = match mount_tmpfs(&ro, "ro,size=64k") {
        Ok(()) => Some(Unmount(ro.clone())),
        Err(_) => {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
            }
            if std::fs::write(ro.join("probe"), b"").is_ok() {
                cafm_testdata::skip(test, "cannot make a folder unwritable here");
                return;
            }
            None
        }
    };
    let out = ro.join("out");
    let err = cafm_dataset::run(&model, options(&a, &out, OUTPUTS), &mut |_| {}).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, DatasetError::Io { .. }), "{err:?}");
    assert!(msg.contains(&out.display().to_string()), "{msg}");
    assert!(
        msg.contains("Read-only file system") || msg.contains("Permission denied"),
        "{msg}"
    );
}

#[test]
fn an_output_folder_that_is_a_file_or_device_is_refused() {
    let model = synthetic_model();
    let dir = temp_dir("notdir");
    let a = input(&model, dir.path(), "a.csv", 4, 16);
    let file = dir.path().join("file.txt");
    std::fs::write(&file, b"keep").unwrap();
    let mut targets = vec![file.clone()];
    #[cfg(unix)]
    targets.push(PathBuf::from("/dev/full"));
    for out in targets {
        let err = Job::prepare(&model, options(&a, &out, OUTPUTS)).unwrap_err();
        assert!(
            matches!(&err, DatasetError::OutputNotAFolder { path } if *path == out),
            "{err:?}"
        );
        assert!(err.to_string().contains("is not a folder"), "{err}");
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"keep");
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = std::fs::symlink_metadata("/dev/full").unwrap().file_type();
        assert!(t.is_char_device());
    }
}

#[test]
fn the_expected_size_matches_what_is_written() {
    let model = synthetic_model();
    let dir = temp_dir("estimate");
    let a = input(&model, dir.path(), "a.csv", 300, 17);
    let out = dir.path().join("out");
    let job = Job::prepare(
        &model,
        options(&a, &out, "params,projected,landmarks,cafm,meshes-ply"),
    )
    .unwrap();
    let expected = job.expected_output().clone();
    assert!(
        expected
            .describe()
            .starts_with("expected output size: about "),
        "{}",
        expected.describe()
    );
    // The landmark file's size and first lines give the row count to within the header.
    assert!(
        !expected.rows_exact && (300..=301).contains(&expected.rows),
        "{}",
        expected.rows
    );
    let summary = job.run(&mut |_| {}).unwrap();
    assert_eq!(summary.expected_output, expected);
    let size = |name: &str| -> u64 {
        let p = out.join(name.trim_end_matches('/'));
        if p.is_dir() {
            std::fs::read_dir(&p)
                .unwrap()
                .map(|e| e.unwrap().metadata().unwrap().len())
                .sum()
        } else {
            std::fs::metadata(&p).unwrap().len()
        }
    };
    let per_row = |bytes: u64| bytes as f64 / expected.rows as f64;
    for f in &expected.files {
        let actual = size(&f.name);
        if f.name.ends_with(".npy") {
            // Exact but for the estimated row count.
            let rows = 300.0;
            let expected_rows = expected.rows as f64;
            let header = 128.0;
            let predicted = header + (f.bytes as f64 - header) * rows / expected_rows;
            assert!(
                (predicted - actual as f64).abs() < 1.0,
                "{}: {predicted} vs {actual}",
                f.name
            );
        } else if f.name != "summary.json" {
            // CSV text and meshes: an upper estimate, within a factor of 2.
            let ratio = per_row(f.bytes) / (actual as f64 / 300.0);
            assert!(
                (1.0..2.0).contains(&ratio),
                "{}: estimate/actual per row {ratio}",
                f.name
            );
        }
    }
}
