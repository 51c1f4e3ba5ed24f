//! Landmark inputs from issue 8's sweep: FIFOs, headerless cafm15, formats forced on the
//! wrong file, pipes, unrecognised headers and empty inputs. Each gets the behaviour the
//! issue asks for, checked here on files built by the test.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use cafm_dataset::{DatasetError, InputFormat, LandmarkReader, csv_scheme_from_header};
use common::{scheme9, scheme13, temp_dir, write};

const TEST_TIMEOUT: Duration = Duration::from_secs(20);

/// Runs `f` on another thread and fails if it has not finished in [`TEST_TIMEOUT`]: a
/// reader that blocks on a FIFO must fail the test, not hang it.
fn within_timeout<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(TEST_TIMEOUT)
        .unwrap_or_else(|_| panic!("{what} did not finish in {TEST_TIMEOUT:?}: it blocked"))
}

/// Makes a FIFO with the system's `mkfifo`, or says (visibly) why the test cannot.
fn mkfifo(path: &Path, test: &str) -> bool {
    match Command::new("mkfifo").arg(path).status() {
        Ok(s) if s.success() => true,
        other => {
            cafm_testdata::skip(test, &format!("cannot make a FIFO with mkfifo: {other:?}"));
            false
        }
    }
}

fn header9() -> String {
    let mut h = "image".to_string();
    for l in &scheme9().landmarks {
        h.push_str(&format!(",{0}_x,{0}_y", l.name));
    }
    h
}

fn row9(image: &str, k: usize) -> String {
    let mut r = image.to_string();
    for j in 0..9 {
        r.push_str(&format!(",{},{}", 10 + j + k, 20 + 2 * j));
    }
    r
}

fn cafm15_row(image: &str, k: usize) -> String {
    let mut r = image.to_string();
    for j in 0..15 {
        r.push_str(&format!(",{}.5,{}", k + j, 3 * j + 1));
    }
    r
}

fn input_message(e: DatasetError, path: &Path) -> String {
    match &e {
        DatasetError::Input { path: p, message } => {
            assert_eq!(p, path, "the error names the file");
            assert!(e.to_string().starts_with(&path.display().to_string()));
            message.clone()
        }
        other => panic!(
            "expected an Input error for {}, got {other:?}",
            path.display()
        ),
    }
}

#[test]
fn a_fifo_named_like_a_cat_file_is_refused_without_being_opened() {
    let test = "a_fifo_named_like_a_cat_file_is_refused_without_being_opened";
    let dir = temp_dir("fifo-cat");
    write(
        dir.path(),
        "a.jpg.cat",
        "9 10 20 30 20 20 30 5 5 8 3 12 6 28 6 32 3 35 5",
    );
    let fifo = dir.path().join("x.jpg.cat");
    if !mkfifo(&fifo, test) {
        return;
    }
    let root = dir.path().to_path_buf();
    let rows = within_timeout("reading a CAT folder with a FIFO", move || {
        let reader = LandmarkReader::open(&root, InputFormat::Cat9, &scheme9(), None).unwrap();
        reader.map(Result::unwrap).collect::<Vec<_>>()
    });
    assert_eq!(rows.len(), 2);
    assert!(rows[0].points.is_ok(), "the real file still reads");
    let failure = rows[1].points.as_ref().unwrap_err();
    assert_eq!(failure.file, fifo);
    assert!(
        failure.message.contains("a FIFO, not a regular file"),
        "{failure}"
    );
    // Named directly as the input, too.
    let fifo2 = fifo.clone();
    let rows = within_timeout("reading a FIFO .cat file", move || {
        LandmarkReader::open(
            &fifo2,
            InputFormat::detect(&fifo2).unwrap(),
            &scheme9(),
            None,
        )
        .unwrap()
        .map(Result::unwrap)
        .collect::<Vec<_>>()
    });
    assert!(rows[0].points.is_err());
}

#[test]
fn a_headerless_cafm15_file_keeps_its_first_row() {
    let dir = temp_dir("headerless");
    let text = format!(
        "{}\n{}\n{}\n",
        cafm15_row("a.jpg", 0),
        cafm15_row("b.jpg", 1),
        cafm15_row("c.jpg", 2)
    );
    let path = write(dir.path(), "CAT_00.csv", &text);
    assert_eq!(InputFormat::detect(&path).unwrap(), InputFormat::Cafm15);
    let reader = LandmarkReader::open(&path, InputFormat::Cafm15, &scheme13(), None).unwrap();
    assert!(!reader.has_header());
    assert!(
        reader.header_description().contains("no header"),
        "{}",
        reader.header_description()
    );
    let rows: Vec<_> = reader.map(Result::unwrap).collect();
    let names: Vec<_> = rows.iter().map(|r| (r.image.as_str(), r.line)).collect();
    assert_eq!(names, [("a.jpg", 1), ("b.jpg", 2), ("c.jpg", 3)]);
    // The first row's numbers, the last 13 of its 15 pairs.
    assert_eq!(rows[0].points.as_ref().unwrap()[0], Some([2.5, 7.0]));
    // With a header line the same rows come out, numbered one line later.
    let header = (1..=15).map(|i| format!(",x{i},y{i}")).collect::<String>();
    let path = write(
        dir.path(),
        "with_header.csv",
        &format!("image{header}\n{text}"),
    );
    let reader = LandmarkReader::open(&path, InputFormat::Cafm15, &scheme13(), None).unwrap();
    assert!(reader.has_header());
    assert_eq!(reader.header_description(), "first line: a header");
    let rows2: Vec<_> = reader.map(Result::unwrap).collect();
    assert_eq!(rows2.len(), 3);
    assert_eq!(rows2[0].points, rows[0].points);
    assert_eq!(rows2[0].line, 2);
}

#[test]
fn cafm15_forced_on_our_csv_says_the_header_does_not_fit() {
    let dir = temp_dir("forced");
    let path = write(
        dir.path(),
        "ours.csv",
        &format!("{}\n{}\n", header9(), row9("a.jpg", 0)),
    );
    let e = LandmarkReader::open(&path, InputFormat::Cafm15, &scheme13(), None).unwrap_err();
    let m = input_message(e, &path);
    assert!(
        m.contains("the header names the project's csv columns")
            && m.contains("do not fit the format cafm15")
            && m.contains("--format csv"),
        "{m}"
    );
}

#[test]
fn unrecognised_headers_say_so_name_the_file_and_show_what_is_expected() {
    let dir = temp_dir("unrecognised");
    let mut utf16 = vec![0xFF, 0xFE];
    for c in header9().encode_utf16() {
        utf16.extend_from_slice(&c.to_le_bytes());
    }
    let cases: Vec<(PathBuf, &str)> = vec![
        (write(dir.path(), "empty.csv", ""), "the file is empty"),
        (
            {
                let p = dir.path().join("utf16.csv");
                std::fs::write(&p, &utf16).unwrap();
                p
            },
            "UTF-16",
        ),
        (
            write(
                dir.path(),
                "tabs.csv",
                &format!("{}\n", header9().replace(',', "\t")),
            ),
            "separated by tabs",
        ),
        (
            write(
                dir.path(),
                "upper.csv",
                &format!("{}\n{}\n", header9().to_uppercase(), row9("a.jpg", 0)),
            ),
            "lower-case",
        ),
        (
            {
                let p = dir.path().join("long.csv");
                std::fs::write(&p, vec![b'x'; (1 << 20) + 10]).unwrap();
                p
            },
            "no line break",
        ),
    ];
    for (path, hint) in &cases {
        let m = input_message(InputFormat::detect(path).unwrap_err(), path);
        assert!(
            m.starts_with("the header was not recognised") && m.contains(hint),
            "{}: {m}",
            path.display()
        );
        assert!(
            m.contains("image,<landmark>_x,<landmark>_y") && m.contains("image,x1,y1,…,x15,y15"),
            "shows what was expected: {m}"
        );
        // And when the scheme is taken from the header.
        let e = csv_scheme_from_header(path, &[scheme9()]).unwrap_err();
        assert!(input_message(e, path).contains("not recognised"));
    }
    let null = Path::new("/dev/null");
    if null.exists() {
        let m = input_message(InputFormat::detect(null).unwrap_err(), null);
        assert!(
            m.contains("the header was not recognised (the file is empty)"),
            "{m}"
        );
    }
}

#[test]
fn empty_inputs_are_errors_at_open_time() {
    let dir = temp_dir("empty-inputs");
    let header_only = write(dir.path(), "h.csv", &format!("{}\n", header9()));
    let e = LandmarkReader::open(&header_only, InputFormat::Csv, &scheme9(), None).unwrap_err();
    assert!(input_message(e, &header_only).contains("has a header but no rows"));
    let header15 = (1..=15).map(|i| format!(",x{i},y{i}")).collect::<String>();
    let header_only15 = write(dir.path(), "h15.csv", &format!("image{header15}\n"));
    let e =
        LandmarkReader::open(&header_only15, InputFormat::Cafm15, &scheme13(), None).unwrap_err();
    assert!(input_message(e, &header_only15).contains("has a header but no rows"));
    let empty = write(dir.path(), "e.csv", "");
    for format in [InputFormat::Csv, InputFormat::Cafm15] {
        let scheme = if format == InputFormat::Csv {
            scheme9()
        } else {
            scheme13()
        };
        let e = LandmarkReader::open(&empty, format, &scheme, None).unwrap_err();
        assert!(input_message(e, &empty).contains("the file is empty"));
    }
    let folder = dir.path().join("no-cats");
    std::fs::create_dir(&folder).unwrap();
    write(&folder, "notes.txt", "not a cat file");
    let e = LandmarkReader::open(&folder, InputFormat::Cat9, &scheme9(), None).unwrap_err();
    assert!(input_message(e, &folder).contains("holds no .cat files"));
}

#[test]
fn detection_on_a_pipe_does_not_consume_the_header() {
    let test = "detection_on_a_pipe_does_not_consume_the_header";
    let dir = temp_dir("pipe");
    let text = format!(
        "{}\n{}\n{}\n",
        header9(),
        row9("a.jpg", 0),
        row9("b.jpg", 1)
    );
    let fifo = dir.path().join("landmarks.csv");
    if !mkfifo(&fifo, test) {
        return;
    }
    // What `--landmarks <(cat f.csv)` gives: a pipe with a writer on the other end.
    let writer_path = fifo.clone();
    let writer = std::thread::spawn(move || std::fs::write(&writer_path, text).unwrap());
    let path = fifo.clone();
    let rows = within_timeout("detect, scheme and read on a pipe", move || {
        // The same three steps, in the same order, as `Job::prepare`.
        let format = InputFormat::detect(&path).unwrap();
        assert_eq!(format, InputFormat::Csv);
        let scheme = csv_scheme_from_header(&path, &[scheme13(), scheme9()])
            .unwrap()
            .clone();
        assert_eq!(scheme.name, "cat9");
        LandmarkReader::open(&path, format, &scheme, None)
            .unwrap()
            .map(Result::unwrap)
            .collect::<Vec<_>>()
    });
    writer.join().unwrap();
    let names: Vec<_> = rows.iter().map(|r| (r.image.as_str(), r.line)).collect();
    assert_eq!(names, [("a.jpg", 2), ("b.jpg", 3)]);
    assert!(rows.iter().all(|r| r.points.is_ok()));
}
