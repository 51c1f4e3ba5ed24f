//! The CLI under faults: full disk and closed pipes on stdout/stderr, exit codes, messages,
//! and outputs that would replace inputs. Each test spawns the built binary on the demo
//! model (copied to a temporary folder, so nothing in the repository can be touched).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

const XTASK: &str = env!("CARGO_BIN_EXE_xtask");

/// 128 + SIGPIPE: a command the reader stopped before its work was done.
const CLOSED_PIPE: i32 = 141;

/// A temporary folder with a copy of the demo model and landmarks.
fn demo() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/demo");
    for f in ["model.cafm", "landmarks.csv"] {
        std::fs::copy(src.join(f), tmp.path().join(f)).unwrap();
    }
    tmp
}

/// A spawned child that is killed and reaped when dropped: a failed assertion between the
/// spawn and the wait never leaves the command running.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        // Both fail only when the child has already been reaped.
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(XTASK);
    c.args(args).stdin(Stdio::null());
    c
}

fn run(args: &[&str]) -> Output {
    cmd(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `/dev/full` as a file to hand to a child: every write to it fails with ENOSPC.
fn dev_full() -> Option<std::fs::File> {
    let f = std::fs::OpenOptions::new().write(true).open("/dev/full");
    if f.is_err() {
        // Not on Linux: the test has nothing to write to and says so.
        cafm_testdata::skip("cli_faults", "no /dev/full on this system");
    }
    f.ok()
}

fn fit_args<'a>(dir: &'a Path, out: &'a Path) -> Vec<String> {
    [
        "fit-dataset",
        "--model",
        s(&dir.join("model.cafm")),
        "--landmarks",
        s(&dir.join("landmarks.csv")),
        "--out",
        s(out),
        "--outputs",
        "params",
    ]
    .map(String::from)
    .to_vec()
}

fn assert_no_panic(o: &Output) {
    let err = stderr(o);
    assert_ne!(o.status.code(), Some(101), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn model_report_to_a_full_disk_is_an_error_not_a_panic() {
    let tmp = demo();
    let model = tmp.path().join("model.cafm");
    for extra in [&[][..], &["--json", "-"][..]] {
        let Some(full) = dev_full() else { return };
        let o = cmd(&["model-report", "--model", s(&model)])
            .args(extra)
            .stdout(full)
            .output()
            .unwrap();
        assert_no_panic(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("error: writing to standard output: No space left on device"),
            "{err}"
        );
    }
}

#[test]
fn fit_dataset_with_stderr_on_a_full_disk_exits_1_and_writes_nothing() {
    let tmp = demo();
    let out = tmp.path().join("out");
    let Some(full) = dev_full() else { return };
    let o = Command::new(XTASK)
        .args(fit_args(tmp.path(), &out))
        .stderr(full)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(!out.exists(), "the run stopped before writing");
}

#[test]
fn help_to_a_full_disk_is_an_error() {
    let Some(full) = dev_full() else { return };
    let o = cmd(&["fit-dataset", "--help"])
        .stdout(full)
        .output()
        .unwrap();
    assert_no_panic(&o);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("No space left on device"));
}

/// Runs `args` with the read end of stdout (or stderr) closed before the child writes.
fn with_closed(args: &[String], stream: &str) -> Output {
    // The read end is closed before the child starts, so every write it makes to that
    // stream fails with EPIPE however the two processes are scheduled (closing it after
    // spawn raced with a child that had already written and finished under load).
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut c = Command::new(XTASK);
    c.args(args).stdin(Stdio::null());
    match stream {
        "stdout" => c.stdout(Stdio::from(writer)).stderr(Stdio::piped()),
        _ => c.stderr(Stdio::from(writer)).stdout(Stdio::piped()),
    };
    c.output().unwrap()
}

/// The render commands print their closing line after the picture is written: with stderr
/// closed they end quietly with 0 and the picture is there.
#[test]
fn render_commands_with_stderr_closed_end_quietly_with_0() {
    let tmp = demo();
    let model = tmp.path().join("model.cafm");
    let mesh = tmp.path().join("mean.obj");
    let o = run(&["shape", "--model", s(&model), "--out", s(&mesh)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for (args, out) in [
        (
            vec!["render-model", "--model", s(&model), "--components", "1"],
            tmp.path().join("grid.png"),
        ),
        (
            vec![
                "render-mesh",
                "--mesh",
                s(&mesh),
                "--width",
                "64",
                "--height",
                "64",
            ],
            tmp.path().join("mesh.png"),
        ),
    ] {
        let mut args: Vec<String> = args.into_iter().map(String::from).collect();
        args.extend(["--out".into(), s(&out).into()]);
        let o = with_closed(&args, "stderr");
        assert_no_panic(&o);
        assert_eq!(o.status.code(), Some(0), "{args:?}");
        assert!(
            std::fs::metadata(&out).is_ok_and(|m| m.len() > 0),
            "{args:?}"
        );
    }
}

#[test]
fn model_report_into_a_closed_pipe_ends_quietly_with_0() {
    let tmp = demo();
    let model = tmp.path().join("model.cafm");
    for json in [false, true] {
        let mut args = vec![
            "model-report".to_string(),
            "--model".into(),
            s(&model).into(),
        ];
        if json {
            args.extend(["--json".into(), "-".into()]);
        }
        let o = with_closed(&args, "stdout");
        assert_no_panic(&o);
        // The report was computed; the reader chose not to read it: as `rg | head`.
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_eq!(stderr(&o), "", "quietly");
    }
}

#[test]
fn fit_dataset_with_stderr_closed_at_once_stops_before_writing() {
    let tmp = demo();
    let out = tmp.path().join("out");
    let o = with_closed(&fit_args(tmp.path(), &out), "stderr");
    assert_no_panic(&o);
    assert_eq!(o.status.code(), Some(CLOSED_PIPE));
    assert!(!out.exists(), "the run stopped before writing anything");
}

/// `fit-dataset … 2>&1 | head -1`: the reader takes one line and goes. Whenever the pipe
/// closes, the command never panics, and either stopped before writing (141) or committed
/// every output (its usual code, 0 here).
#[test]
fn fit_dataset_piped_into_head_never_panics_and_never_half_writes() {
    let tmp = demo();
    for lines_read in [1, 3, 6] {
        let out = tmp.path().join(format!("out{lines_read}"));
        let mut child = Reaped(
            Command::new(XTASK)
                .args(fit_args(tmp.path(), &out))
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        );
        let mut reader = BufReader::new(child.0.stderr.take().unwrap());
        let mut seen = Vec::new();
        for _ in 0..lines_read {
            let mut line = String::new();
            if reader.read_line(&mut line).unwrap() == 0 {
                break;
            }
            seen.push(line);
        }
        drop(reader);
        let status = child.0.wait().unwrap();
        assert!(!seen.iter().any(|l| l.contains("panicked")), "{seen:?}");
        match status.code() {
            Some(CLOSED_PIPE) => assert!(!out.exists(), "after {lines_read} lines"),
            Some(0) => {
                let params = std::fs::read_to_string(out.join("params.csv")).unwrap();
                assert_eq!(params.lines().count(), 101, "header + 100 demo rows");
                assert!(out.join("summary.json").is_file());
            }
            other => panic!("after {lines_read} lines: exit {other:?}"),
        }
    }
}

/// The closing line is printed after the outputs are committed: a pipe closed then loses
/// only that line, and the exit status is the run's.
#[test]
fn a_pipe_closed_after_the_run_started_keeps_the_runs_exit_code() {
    let tmp = demo();
    let out = tmp.path().join("out");
    let mut child = Reaped(
        Command::new(XTASK)
            .args(fit_args(tmp.path(), &out))
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut reader = BufReader::new(child.0.stderr.take().unwrap());
    let mut line = String::new();
    // `expected output size: …` is the last line before the run (no --out default note, no
    // progress bar off a terminal); the next write is the closing line.
    while !line.starts_with("expected output size:") {
        line.clear();
        assert_ne!(
            reader.read_line(&mut line).unwrap(),
            0,
            "no `expected output size:` line"
        );
    }
    drop(reader);
    let status = child.0.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    let params = std::fs::read_to_string(out.join("params.csv")).unwrap();
    assert_eq!(params.lines().count(), 101);
}

#[test]
fn bad_options_exit_1_help_and_version_exit_0() {
    for args in [
        &["fit-dataset", "--bogus"][..],
        &["fit-dataset", "--method", "newton"],
        &["fit-dataset", "--iterations", "many"],
        &["fit-dataset", "--iterations", "0"],
        &["fit-dataset", "--threads", "0"],
        &["fit-dataset", "--image-height", "-5"],
        &["fit-dataset", "--image-height", "nan"],
        &["fit-dataset", "--outputs", "params,bogus"],
        &["shape"],
        &["no-such-command"],
        &[],
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        // clap says what is wrong, or (no command at all) shows the usage.
        let err = stderr(&o);
        assert!(
            err.starts_with("error: ") || err.contains("Usage:"),
            "{args:?}: {err}"
        );
    }
    for args in [
        &["--help"][..],
        &["--version"],
        &["fit-dataset", "--help"],
        &["help", "shape"],
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert!(!o.stdout.is_empty(), "{args:?}");
    }
}

#[test]
fn lambda_outside_its_range_is_refused_before_anything_runs() {
    let tmp = demo();
    let out = tmp.path().join("out");
    for lambda in ["1e-320", "0", "-1", "1e-13", "2e9", "inf", "NaN", "x"] {
        let mut args = fit_args(tmp.path(), &out);
        args.extend(["--lambda".into(), lambda.into()]);
        let o = Command::new(XTASK).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "λ = {lambda}: {}", stderr(&o));
        assert!(stderr(&o).contains("--lambda"), "{}", stderr(&o));
        assert!(!out.exists());
    }
    // The range's ends are accepted and fit every demo row.
    for lambda in ["1e-12", "1e9"] {
        let mut args = fit_args(tmp.path(), &out);
        args.extend(["--lambda".into(), lambda.into()]);
        let o = Command::new(XTASK).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "λ = {lambda}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("100 rows: 100 fitted") && err.contains(" 0 failed"),
            "{err}"
        );
    }
    let o = run(&["fit-dataset", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("1e-12 to 1e9"));
}

#[test]
fn empty_inputs_exit_1_naming_the_file() {
    let tmp = demo();
    let header = std::fs::read_to_string(tmp.path().join("landmarks.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    let header_only = tmp.path().join("header_only.csv");
    std::fs::write(&header_only, header + "\n").unwrap();
    let empty_dir = tmp.path().join("no_cat_files");
    std::fs::create_dir(&empty_dir).unwrap();
    for (landmarks, format) in [(&header_only, "csv"), (&empty_dir, "cat9")] {
        let out = tmp.path().join("out");
        let o = run(&[
            "fit-dataset",
            "--model",
            s(&tmp.path().join("model.cafm")),
            "--landmarks",
            s(landmarks),
            "--format",
            format,
            "--out",
            s(&out),
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let name = landmarks.file_name().unwrap().to_str().unwrap();
        assert!(stderr(&o).contains(name), "{}", stderr(&o));
    }
}

#[test]
fn an_os_error_is_printed_once() {
    let tmp = demo();
    let o = run(&[
        "fit-dataset",
        "--model",
        s(&tmp.path().join("nope.cafm")),
        "--landmarks",
        s(&tmp.path().join("landmarks.csv")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    // ENOENT's text as this system prints it ("No such file or directory (os error 2)").
    let os = std::io::Error::from_raw_os_error(2).to_string();
    assert!(err.contains("nope.cafm"), "{err}");
    assert_eq!(err.matches(&os).count(), 1, "{err}");
}

#[test]
fn export_gltf_components_out_of_range_speaks_of_the_model() {
    let tmp = demo();
    let model = tmp.path().join("model.cafm");
    let out = tmp.path().join("m.glb");
    for k in ["21", "0"] {
        let o = run(&[
            "export-gltf",
            "--model",
            s(&model),
            "--out",
            s(&out),
            "--components",
            k,
        ]);
        assert_eq!(o.status.code(), Some(1));
        let err = stderr(&o);
        assert!(
            err.contains(&format!("--components {k}: "))
                && err.contains("model.cafm has 20 components"),
            "{err}"
        );
        assert!(!err.contains("meshes"), "build-model's wording: {err}");
        assert!(!out.exists());
    }
}

/// Writes four OBJ heads in dense correspondence (a bumped grid) into `dir`.
fn meshes(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    let (nu, nv) = (6usize, 5usize);
    let mut triangles = Vec::new();
    for i in 0..nv - 1 {
        for j in 0..nu - 1 {
            let v = |a: usize, b: usize| (a * nu + b) as u32;
            triangles.push([v(i, j), v(i, j + 1), v(i + 1, j + 1)]);
            triangles.push([v(i, j), v(i + 1, j + 1), v(i + 1, j)]);
        }
    }
    for m in 0..4 {
        let positions = (0..nv * nu)
            .map(|k| {
                let (u, v) = ((k % nu) as f64, (k / nu) as f64);
                let bump = (m as f64 + 1.0) * 0.1 * ((u + 2.0 * v + m as f64).sin());
                [u, v, bump]
            })
            .collect();
        let mesh = cafm::mesh::TriMesh {
            positions,
            triangles: triangles.clone(),
        };
        let path = dir.join(format!("h{m}.obj"));
        cafm::mesh::write(&path, &mesh, cafm::mesh::MeshFormat::Obj).unwrap();
    }
}

/// Every way the issue found to replace an input, plus links to inputs: refused with exit 1
/// and a message naming the output, and the input byte for byte unchanged.
#[test]
fn outputs_that_would_replace_inputs_are_refused() {
    let tmp = demo();
    let d = tmp.path();
    let model = d.join("model.cafm");
    let m = s(&model);
    let mesh_dir = d.join("meshes_in");
    meshes(&mesh_dir);
    let h0 = mesh_dir.join("h0.obj");
    let before = |p: &Path| std::fs::read(p).unwrap();
    let (model_bytes, h0_bytes) = (before(&model), before(&h0));
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&model, d.join("link.json")).unwrap();
        std::os::unix::fs::symlink(&model, d.join("link.glb")).unwrap();
        std::os::unix::fs::symlink(&model, d.join("link.obj")).unwrap();
        std::os::unix::fs::symlink(&h0, d.join("link.cafm")).unwrap();
    }
    std::fs::hard_link(&model, d.join("hard.glb")).unwrap();
    let params_in = d.join("params.csv");
    std::fs::copy(d.join("landmarks.csv"), &params_in).unwrap();
    let params_bytes = before(&params_in);

    std::fs::create_dir(d.join("meshes")).unwrap();
    std::fs::copy(d.join("landmarks.csv"), d.join("meshes/in.csv")).unwrap();

    let j = |name: &str| d.join(name).to_str().unwrap().to_string();
    let v = |args: &[&str]| args.iter().map(|a| a.to_string()).collect::<Vec<_>>();
    let (hard, link_json, link_glb, link_obj, link_cafm, meshes_in_csv) = (
        j("hard.glb"),
        j("link.json"),
        j("link.glb"),
        j("link.obj"),
        j("link.cafm"),
        j("meshes/in.csv"),
    );
    let mut cases = vec![
        // The issue's three reproducers, and shape's (wrong extension, and the input itself).
        (
            v(&["build-model", "--meshes", s(&mesh_dir), "--out", s(&h0)]),
            "h0.obj",
        ),
        (
            v(&["model-report", "--model", m, "--json", m]),
            "model.cafm",
        ),
        (v(&["export-gltf", "--model", m, "--out", m]), "model.cafm"),
        (v(&["shape", "--model", m, "--out", m]), "model.cafm"),
        // The right extension, but the file is an input under another name.
        (
            v(&["export-gltf", "--model", m, "--out", &hard]),
            "hard.glb",
        ),
        (
            v(&[
                "fit-dataset",
                "--model",
                m,
                "--landmarks",
                s(&params_in),
                "--out",
                s(d),
            ]),
            "params.csv",
        ),
        // The run replaces `meshes/` as a whole, and the input is in it.
        (
            v(&[
                "fit-dataset",
                "--model",
                m,
                "--landmarks",
                &meshes_in_csv,
                "--out",
                s(d),
            ]),
            "meshes",
        ),
    ];
    #[cfg(unix)]
    cases.extend([
        (
            v(&["model-report", "--model", m, "--json", &link_json]),
            "link.json",
        ),
        (
            v(&["export-gltf", "--model", m, "--out", &link_glb]),
            "link.glb",
        ),
        (v(&["shape", "--model", m, "--out", &link_obj]), "link.obj"),
        (
            v(&["build-model", "--meshes", s(&mesh_dir), "--out", &link_cafm]),
            "link.cafm",
        ),
    ]);
    for (args, named) in &cases {
        let o = Command::new(XTASK).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(named), "{args:?}: {err}");
    }
    assert_eq!(before(&model), model_bytes);
    assert_eq!(before(&h0), h0_bytes);
    assert_eq!(before(&params_in), params_bytes);
    assert!(d.join("meshes/in.csv").is_file());
    // Not a refusal: a model file beside the meshes it was built from.
    let o = run(&[
        "build-model",
        "--meshes",
        s(&mesh_dir),
        "--out",
        &j("meshes_in/m.cafm"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn output_extensions_must_match_the_format_written() {
    let tmp = demo();
    let d = tmp.path();
    let m = d.join("model.cafm");
    let mesh_dir = d.join("meshes_in");
    meshes(&mesh_dir);
    let refused: [(&[&str], &str); 4] = [
        (&["export-gltf", "--model", s(&m), "--out"], "x.obj"),
        (&["build-model", "--meshes", s(&mesh_dir), "--out"], "x.glb"),
        (&["model-report", "--model", s(&m), "--json"], "x.txt"),
        (&["shape", "--model", s(&m), "--out"], "x.gltf"),
    ];
    for (args, name) in refused {
        let out = d.join(name);
        let o = cmd(args).arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?} {name}: {}", stderr(&o));
        assert!(stderr(&o).contains(name), "{}", stderr(&o));
        assert!(!out.exists());
    }
    let accepted: [(&[&str], &str); 4] = [
        (&["export-gltf", "--model", s(&m), "--out"], "x.GLB"),
        (
            &["build-model", "--meshes", s(&mesh_dir), "--out"],
            "x.cafm",
        ),
        (&["model-report", "--model", s(&m), "--json"], "x.json"),
        (&["shape", "--model", s(&m), "--out"], "x.ascii.ply"),
    ];
    for (args, name) in accepted {
        let out = d.join(name);
        let o = cmd(args).arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{args:?} {name}: {}", stderr(&o));
        assert!(out.is_file());
    }
}

/// Runs `fit-dataset` with standard error on a terminal (a pseudo-terminal made by Python's
/// `pty`, which is not the child's controlling terminal, so no SIGHUP), waits until the
/// progress bar has drawn, then closes the terminal: every later write fails with EIO.
/// The bar must not panic; the outputs are complete; the closing line's failed write is an
/// error (exit 1).
#[test]
fn a_progress_bar_on_a_terminal_that_goes_away_does_not_panic() {
    let python = Command::new("python3").arg("-c").arg("import pty").output();
    if !python.is_ok_and(|o| o.status.success()) {
        // Opening a pseudo-terminal takes ioctls (unsafe code); Python does it for us.
        cafm_testdata::skip(
            "a_progress_bar_on_a_terminal_that_goes_away_does_not_panic",
            "no python3 with pty",
        );
        return;
    }
    let tmp = demo();
    let rows = std::fs::read_to_string(tmp.path().join("landmarks.csv")).unwrap();
    let mut lines = rows.lines();
    let mut big = format!("{}\n", lines.next().unwrap());
    let body: Vec<&str> = lines.collect();
    for copy in 0..300 {
        for line in &body {
            // Unique image names: `NAME-copy`.
            let (image, rest) = line.split_once(',').unwrap();
            big.push_str(&format!("{image}-{copy},{rest}\n"));
        }
    }
    let csv = tmp.path().join("big.csv");
    std::fs::write(&csv, big).unwrap();
    let out = tmp.path().join("out");
    let script = r#"
import os, pty, subprocess, sys
master, slave = pty.openpty()
child = subprocess.Popen(sys.argv[1:], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=slave)
os.close(slave)
seen = b""
while "░".encode() not in seen and "█".encode() not in seen:
    try:
        chunk = os.read(master, 4096)
    except OSError:
        break
    if not chunk:
        break
    seen += chunk
os.close(master)
drew = b"1" if ("░".encode() in seen or "█".encode() in seen) else b"0"
code = child.wait()
sys.stdout.write(f"{drew.decode()} {code}")
"#;
    let o = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(XTASK)
        .args([
            "fit-dataset",
            "--model",
            s(&tmp.path().join("model.cafm")),
            "--landmarks",
            s(&csv),
            "--out",
            s(&out),
            "--outputs",
            "params",
        ])
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&o.stdout);
    assert_eq!(report, "1 1", "bar drawn, then exit 1: {}", stderr(&o));
    let params = std::fs::read_to_string(out.join("params.csv")).unwrap();
    assert_eq!(params.lines().count(), 1 + 300 * body.len());
}

/// `model-report --json FILE` goes through the atomic write: a complete file with the usual
/// mode, no temporary left beside it, and a symlink at the target is refused, not followed
/// or replaced.
#[test]
fn the_json_report_is_written_atomically_and_never_through_a_symlink() {
    let tmp = demo();
    let d = tmp.path();
    let model = d.join("model.cafm");
    let json = d.join("r.json");
    let o = run(&["model-report", "--model", s(&model), "--json", s(&json)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let value: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert!(value.is_object());
    let names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(names.is_empty(), "temporary files left: {names:?}");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&json).unwrap().permissions().mode() & 0o777;
        // Whatever the umask, group and others are not shut out as tempfile's 0600 would.
        assert_ne!(mode, 0o600, "{mode:o}");
        let target = d.join("elsewhere.txt");
        std::fs::write(&target, "keep").unwrap();
        let link = d.join("link.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let o = run(&["model-report", "--model", s(&model), "--json", s(&link)]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("link.json"), "{}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
    }
}

/// A small tmpfs, mounted for one test and unmounted (and removed) on drop.
struct Tmpfs(std::path::PathBuf);

impl Tmpfs {
    /// Mounts a `size`-byte tmpfs, or `None` where that is not allowed (not root, no mount).
    fn mount(size: &str) -> Option<Self> {
        let dir = std::env::temp_dir().join(format!("cafm-cli-tmpfs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            let _ = std::fs::remove_dir(&dir);
            return None;
        }
        Some(Self(dir))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir(&self.0);
    }
}

/// On a full disk every command fails with exit 1 and a message naming the file (not the
/// temporary name it was written under), the file it would have replaced is intact, and no
/// temporary is left behind.
#[test]
fn a_full_disk_is_an_error_naming_the_file_and_the_old_file_survives() {
    let Some(fs) = Tmpfs::mount("64k") else {
        cafm_testdata::skip(
            "a_full_disk_is_an_error_naming_the_file_and_the_old_file_survives",
            "cannot mount a tmpfs here (needs root)",
        );
        return;
    };
    let tmp = demo();
    let model = tmp.path().join("model.cafm");
    let m = s(&model);
    let old = |name: &str| {
        let p = fs.0.join(name);
        std::fs::write(&p, format!("old {name}")).unwrap();
        p
    };
    let (json, glb, obj) = (old("r.json"), old("m.glb"), old("s.obj"));
    // Fill what is left.
    let filler = fs.0.join("filler");
    let mut f = std::fs::File::create(&filler).unwrap();
    let block = vec![0u8; 4096];
    while std::io::Write::write_all(&mut f, &block).is_ok() {}
    drop(f);
    for (args, target) in [
        (
            vec!["model-report", "--model", m, "--json", s(&json)],
            &json,
        ),
        (vec!["export-gltf", "--model", m, "--out", s(&glb)], &glb),
        (vec!["shape", "--model", m, "--out", s(&obj)], &obj),
    ] {
        let o = run(&args);
        assert_no_panic(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        let name = target.file_name().unwrap().to_str().unwrap();
        assert!(err.contains(name), "{args:?}: {err}");
        assert!(err.contains("No space left on device"), "{args:?}: {err}");
        // The file the user named, never the temporary it was written under (issue 25).
        assert!(
            !err.contains(".cafm.partial") && !err.contains("at path"),
            "{args:?}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(target).unwrap(),
            format!("old {name}"),
            "{args:?}"
        );
    }
    let mut left: Vec<String> = std::fs::read_dir(&fs.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["filler", "m.glb", "r.json", "s.obj"]);
}

/// The closing line tells how the rows were fitted, with the counts of `summary.json`:
/// `Exact` rows whose convergence test did not pass, `Paper` rows that ran Algorithm 1's
/// fixed iterations.
#[test]
fn the_closing_line_counts_what_did_not_converge() {
    let tmp = demo();
    for (method, iterations) in [("exact", "10"), ("paper", "4"), ("exact", "1")] {
        let out = tmp.path().join(format!("out-{method}-{iterations}"));
        let mut args = fit_args(tmp.path(), &out);
        args.extend(["--method".into(), method.into()]);
        args.extend(["--iterations".into(), iterations.into()]);
        let o = Command::new(XTASK).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let err = stderr(&o);
        let sum: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        let (fitted, not_converged, fixed) = (
            sum["fitted"].as_u64().unwrap(),
            sum["not_converged"].as_u64().unwrap(),
            sum["fixed_iterations"].as_u64().unwrap(),
        );
        let expected = match method {
            "paper" => {
                assert_eq!((fixed, not_converged), (fitted, 0));
                format!(
                    "100 rows: {fitted} fitted ({fixed} by Algorithm 1's fixed {iterations} \
                     iterations, no convergence test), 0 failed"
                )
            }
            _ => {
                assert_eq!(fixed, 0);
                format!("100 rows: {fitted} fitted ({not_converged} did not converge), 0 failed")
            }
        };
        assert!(err.contains(&expected), "{expected}\n{err}");
    }
}

/// Issue 8: OS errors were printed twice (`…: No such file or directory (os error 2): No
/// such file or directory (os error 2)`). Every command that reads a file, given one that
/// does not exist, names it and prints the OS error exactly once.
#[test]
fn every_command_prints_a_missing_files_os_error_once() {
    let tmp = demo();
    let d = tmp.path();
    let (model, landmarks) = (d.join("model.cafm"), d.join("landmarks.csv"));
    let (nope_model, nope_csv, nope_dir) =
        (d.join("nope.cafm"), d.join("nope.csv"), d.join("nope"));
    let out = |name: &str| d.join(name);
    let cases: Vec<Vec<String>> = [
        vec!["model-report", "--model", s(&nope_model)],
        vec![
            "export-gltf",
            "--model",
            s(&nope_model),
            "--out",
            s(&out("x.glb")),
        ],
        vec![
            "build-model",
            "--meshes",
            s(&nope_dir),
            "--out",
            s(&out("m.cafm")),
        ],
        vec![
            "shape",
            "--model",
            s(&nope_model),
            "--out",
            s(&out("s.obj")),
        ],
        vec![
            "evaluate",
            "--model",
            s(&nope_model),
            "--landmarks",
            s(&landmarks),
        ],
        vec![
            "evaluate",
            "--model",
            s(&model),
            "--landmarks",
            s(&nope_csv),
        ],
        vec![
            "fit-dataset",
            "--model",
            s(&model),
            "--landmarks",
            s(&nope_csv),
            "--out",
            s(&out("o")),
        ],
        vec![
            "render-model",
            "--model",
            s(&nope_model),
            "--out",
            s(&out("r.png")),
        ],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect();
    let os = std::io::Error::from_raw_os_error(2).to_string();
    for args in cases {
        let o = Command::new(XTASK)
            .args(&args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("nope"), "{args:?}: {err}");
        assert_eq!(err.matches(&os).count(), 1, "{args:?}: {err}");
        // The path itself once too: `loading the model X: X: …` said it twice.
        let name = args.iter().find(|a| a.contains("nope")).unwrap();
        assert_eq!(err.matches(name.as_str()).count(), 1, "{args:?}: {err}");
    }
}

/// Issue 8: an empty file, `/dev/null`, UTF-16, a tab-separated file and an upper-case
/// header all got `the model has no landmark scheme "cafm13"`. Each now exits 1 saying that
/// the header was not recognised, naming the file, what was found and what was expected.
#[test]
fn unrecognised_headers_name_the_file_and_what_was_expected() {
    let tmp = demo();
    let d = tmp.path();
    let text = std::fs::read_to_string(d.join("landmarks.csv")).unwrap();
    let (header, rows) = text.split_once('\n').unwrap();
    let utf16: Vec<u8> = [0xFF, 0xFE]
        .into_iter()
        .chain(text.encode_utf16().flat_map(u16::to_le_bytes))
        .collect();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("empty.csv", Vec::new(), "the file is empty"),
        ("utf16.csv", utf16, "UTF-16"),
        (
            "tabs.csv",
            text.replace(',', "\t").into_bytes(),
            "separated by tabs",
        ),
        (
            "upper.csv",
            format!("{}\n{rows}", header.to_uppercase()).into_bytes(),
            "lower-case",
        ),
    ];
    let mut inputs: Vec<(std::path::PathBuf, &str)> = Vec::new();
    for (name, bytes, why) in &cases {
        std::fs::write(d.join(name), bytes).unwrap();
        inputs.push((d.join(name), why));
    }
    inputs.push(("/dev/null".into(), "the file is empty"));
    for (path, why) in inputs {
        let o = run(&[
            "fit-dataset",
            "--model",
            s(&d.join("model.cafm")),
            "--landmarks",
            s(&path),
            "--out",
            s(&d.join("out")),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{path:?}: {err}");
        assert!(
            err.contains(&format!(
                "{}: the header was not recognised",
                path.display()
            )),
            "{path:?}: {err}"
        );
        assert!(err.contains(why), "{path:?}: {err}");
        assert!(
            err.contains("expected a comma-separated UTF-8 header"),
            "{err}"
        );
        assert!(!err.contains("has no landmark scheme"), "{path:?}: {err}");
        assert!(!d.join("out").exists(), "{path:?}: nothing written");
    }
}

/// Issue 8: `--landmarks <(cat f.csv)` failed because detection consumed the header of a
/// pipe. The landmarks come through a pipe (standard input, as `/dev/stdin`): every row is
/// fitted, none is lost to the readers that look at the file before the run.
#[test]
fn landmarks_from_a_pipe_are_read_whole() {
    use std::io::Write;
    let tmp = demo();
    let d = tmp.path();
    let text = std::fs::read(d.join("landmarks.csv")).unwrap();
    let out = d.join("out");
    let mut child = Reaped(
        Command::new(XTASK)
            .args([
                "fit-dataset",
                "--model",
                s(&d.join("model.cafm")),
                "--landmarks",
                "/dev/stdin",
                "--out",
                s(&out),
                "--outputs",
                "params",
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut stdin = child.0.stdin.take().unwrap();
    // A writer thread, as `cat` would be: the child reads while we write.
    let writer = std::thread::spawn(move || stdin.write_all(&text));
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.0.stderr.take().unwrap(), &mut err).unwrap();
    let status = child.0.wait().unwrap();
    writer.join().unwrap().unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    let params = std::fs::read_to_string(out.join("params.csv")).unwrap();
    assert_eq!(params.lines().count(), 101, "header + 100 demo rows: {err}");
}

/// Issue 25: `--threads 100000` (or 2³²) on the 100 demo rows started threads without bound
/// and never finished. The run now caps the workers at the rows and at a few per core, says
/// so in its description, records what was asked in `summary.json`, and fits every row.
#[test]
fn a_huge_thread_count_is_capped_and_said() {
    let tmp = demo();
    for asked in ["100000", "4294967296"] {
        let out = tmp.path().join(format!("out{asked}"));
        let mut args = fit_args(tmp.path(), &out);
        args.extend(["--threads".into(), asked.into()]);
        let o = Command::new(XTASK).args(&args).output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(0), "{err}");
        let line = err.lines().find(|l| l.starts_with("fit: ")).unwrap();
        assert!(
            line.contains(&format!("({asked} asked, capped at ")),
            "{line}"
        );
        assert!(err.contains("100 rows: 100 fitted"), "{err}");
        let sum: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        let threads = sum["timing"]["threads"].as_u64().unwrap();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
        assert!(
            threads >= 1 && threads <= 4 * cores && threads <= 100,
            "{threads}"
        );
        assert_eq!(sum["timing"]["threads_asked"].to_string(), asked);
    }
}

/// Issue 25: a CSV with every field quoted (header included) and one with CR-only line ends
/// were refused (exit 1); a `.cat` file with a UTF-8 byte-order mark failed its row. Each is
/// now read as the plain file is: every row fitted, exit 0.
#[test]
fn quoted_cr_only_and_bom_inputs_are_read() {
    let tmp = demo();
    let d = tmp.path();
    let text = std::fs::read_to_string(d.join("landmarks.csv")).unwrap();
    let quoted: String = text
        .lines()
        .map(|l| {
            l.split(',')
                .map(|f| format!("\"{f}\""))
                .collect::<Vec<_>>()
                .join(",")
                + "\r\n"
        })
        .collect();
    let cases = [
        ("quoted.csv", quoted.clone()),
        ("cr.csv", text.replace('\n', "\r")),
        ("quoted-cr.csv", quoted.replace("\r\n", "\r")),
    ];
    // `fit_args` with another landmark input.
    let fit = |input: &Path, out: &str| {
        let mut args = fit_args(d, &d.join(out));
        args[4] = s(input).to_string();
        Command::new(XTASK).args(&args).output().unwrap()
    };
    for (name, body) in cases {
        let input = d.join(name);
        std::fs::write(&input, body).unwrap();
        let o = fit(&input, &format!("out-{name}"));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(0), "{name}: {err}");
        assert!(err.contains("100 rows: 100 fitted"), "{name}: {err}");
    }
    // A CAT folder whose one file (the first demo row's points) starts with a byte-order
    // mark, fitted with the demo model's cat9 scheme.
    let cats = d.join("cats");
    std::fs::create_dir(&cats).unwrap();
    let first: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let cat = format!("\u{feff}9 {}\r\n", first[1..19].join(" "));
    std::fs::write(cats.join("a.jpg.cat"), cat).unwrap();
    let o = fit(&cats, "out-cat");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("1 rows: 1 fitted"), "{err}");
}

/// Outputs of `evaluate`, `calibrate-scheme`, `render-model` and `render-mesh` that would
/// replace an input are refused like every other command's (issue 25: one guard for all).
#[test]
fn every_command_refuses_to_write_over_its_inputs() {
    let tmp = demo();
    let d = tmp.path();
    let (model, landmarks) = (d.join("model.cafm"), d.join("landmarks.csv"));
    let (m, l) = (s(&model), s(&landmarks));
    let mesh = d.join("mean.obj");
    let o = run(&["shape", "--model", m, "--out", s(&mesh)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let before = |p: &Path| std::fs::read(p).unwrap();
    let (model_bytes, landmark_bytes, mesh_bytes) =
        (before(&model), before(&landmarks), before(&mesh));
    let cases: [(Vec<&str>, &str); 5] = [
        (
            vec!["evaluate", "--model", m, "--landmarks", l, "--json", m],
            "--json",
        ),
        (
            vec![
                "evaluate",
                "--model",
                m,
                "--landmarks",
                l,
                "--flag",
                "3",
                "--flag-out",
                l,
            ],
            "--flag-out",
        ),
        (
            vec![
                "calibrate-scheme",
                "--model",
                m,
                "--landmarks",
                l,
                "--folds",
                "2",
                "--json",
                l,
            ],
            "--json",
        ),
        (vec!["render-model", "--model", m, "--out", m], "--out"),
        (
            vec!["render-mesh", "--mesh", s(&mesh), "--out", s(&mesh)],
            "--out",
        ),
    ];
    for (args, flag) in &cases {
        let o = run(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(&format!("error: {flag} ")) && err.contains("refusing to replace it"),
            "{args:?}: {err}"
        );
    }
    assert_eq!(before(&model), model_bytes);
    assert_eq!(before(&landmarks), landmark_bytes);
    assert_eq!(before(&mesh), mesh_bytes);
}
