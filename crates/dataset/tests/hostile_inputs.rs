//! Landmark inputs from issue 8's sweep: FIFOs, headerless cafm15, formats forced on the
//! wrong file, pipes, unrecognised headers and empty inputs; and issue 25's: every field
//! quoted, CR-only line ends, a byte-order mark in a `.cat` file. Each gets the behaviour
//! the issues ask for, checked here on files built by the test.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use cafm_dataset::{
    DatasetError, FieldHint, HeaderProblem, InputFormat, LandmarkInput, LandmarkReader, RunOption,
    csv_scheme_from_header,
};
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

/// The message of an error about the input `path`, after the `path: ` it starts with.
fn input_message(e: &DatasetError, path: &Path) -> String {
    let text = e.to_string();
    let prefix = format!("{}: ", path.display());
    match text.strip_prefix(&prefix) {
        Some(m) => m.to_string(),
        None => panic!("the error names the file {}: {e:?}", path.display()),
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
    assert!(matches!(e, DatasetError::CsvHeaderAsCafm15 { .. }), "{e:?}");
    assert_eq!(e.options(), [RunOption::Format]);
    let m = input_message(&e, &path);
    assert!(
        m.contains("the header names the project's csv columns")
            && m.contains("do not fit the format cafm15")
            && m.contains("read it as format csv"),
        "{m}"
    );
    assert!(
        !m.contains("--"),
        "no command-line flags in the library: {m}"
    );
}

#[test]
fn unrecognised_headers_say_so_name_the_file_and_show_what_is_expected() {
    let dir = temp_dir("unrecognised");
    let mut utf16 = vec![0xFF, 0xFE];
    for c in header9().encode_utf16() {
        utf16.extend_from_slice(&c.to_le_bytes());
    }
    type Is = fn(&HeaderProblem) -> bool;
    let cases: Vec<(PathBuf, &str, Is)> = vec![
        (
            write(dir.path(), "empty.csv", ""),
            "the file is empty",
            |p| *p == HeaderProblem::Empty,
        ),
        (
            {
                let p = dir.path().join("utf16.csv");
                std::fs::write(&p, &utf16).unwrap();
                p
            },
            "UTF-16",
            |p| *p == HeaderProblem::Utf16,
        ),
        (
            write(
                dir.path(),
                "tabs.csv",
                &format!("{}\n", header9().replace(',', "\t")),
            ),
            "separated by tabs",
            |p| matches!(p, HeaderProblem::Fields(f) if f.hint == Some(FieldHint::Tabs)),
        ),
        (
            write(
                dir.path(),
                "upper.csv",
                &format!("{}\n{}\n", header9().to_uppercase(), row9("a.jpg", 0)),
            ),
            "lower-case",
            |p| matches!(p, HeaderProblem::Fields(f) if f.hint == Some(FieldHint::UpperCase)),
        ),
        (
            {
                let p = dir.path().join("long.csv");
                std::fs::write(&p, vec![b'x'; (1 << 20) + 10]).unwrap();
                p
            },
            "no line break",
            |p| matches!(p, HeaderProblem::NoLineBreak { .. }),
        ),
    ];
    for (path, hint, is) in &cases {
        let e = InputFormat::detect(path).unwrap_err();
        match &e {
            DatasetError::HeaderNotRecognised { problem, .. } => assert!(is(problem), "{e:?}"),
            other => panic!("{}: {other:?}", path.display()),
        }
        let m = input_message(&e, path);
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
        assert!(
            matches!(e, DatasetError::HeaderNotRecognised { .. }),
            "{e:?}"
        );
        assert!(input_message(&e, path).contains("not recognised"));
    }
    let null = Path::new("/dev/null");
    if null.exists() {
        let m = input_message(&InputFormat::detect(null).unwrap_err(), null);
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
    assert!(matches!(e, DatasetError::NoRows { .. }), "{e:?}");
    assert!(input_message(&e, &header_only).contains("has a header but no rows"));
    let header15 = (1..=15).map(|i| format!(",x{i},y{i}")).collect::<String>();
    let header_only15 = write(dir.path(), "h15.csv", &format!("image{header15}\n"));
    let e =
        LandmarkReader::open(&header_only15, InputFormat::Cafm15, &scheme13(), None).unwrap_err();
    assert!(matches!(e, DatasetError::NoRows { .. }), "{e:?}");
    assert!(input_message(&e, &header_only15).contains("has a header but no rows"));
    let empty = write(dir.path(), "e.csv", "");
    for format in [InputFormat::Csv, InputFormat::Cafm15] {
        let scheme = if format == InputFormat::Csv {
            scheme9()
        } else {
            scheme13()
        };
        let e = LandmarkReader::open(&empty, format, &scheme, None).unwrap_err();
        assert!(
            matches!(
                &e,
                DatasetError::HeaderNotRecognised {
                    problem: HeaderProblem::Empty,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(input_message(&e, &empty).contains("the file is empty"));
    }
    let folder = dir.path().join("no-cats");
    std::fs::create_dir(&folder).unwrap();
    write(&folder, "notes.txt", "not a cat file");
    let e = LandmarkReader::open(&folder, InputFormat::Cat9, &scheme9(), None).unwrap_err();
    assert!(matches!(e, DatasetError::NoCatFiles { .. }), "{e:?}");
    assert!(input_message(&e, &folder).contains("holds no .cat files"));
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
        // The same three steps, in the same order, as `Job::prepare`, on one opened input.
        let mut input = LandmarkInput::open(&path).unwrap();
        let format = input.detect().unwrap();
        assert_eq!(format, InputFormat::Csv);
        let schemes = [scheme13(), scheme9()];
        let scheme = input.scheme_from_header(&schemes).unwrap().clone();
        assert_eq!(scheme.name, "cat9");
        input
            .reader(format, &scheme, None)
            .unwrap()
            .map(Result::unwrap)
            .collect::<Vec<_>>()
    });
    writer.join().unwrap();
    let names: Vec<_> = rows.iter().map(|r| (r.image.as_str(), r.line)).collect();
    assert_eq!(names, [("a.jpg", 2), ("b.jpg", 3)]);
    assert!(rows.iter().all(|r| r.points.is_ok()));
}

/// Every field quoted, the header's too (as spreadsheet programs and Python's
/// `csv.QUOTE_ALL` write), reads as the plain file does: detected as `csv`, its scheme taken
/// from the header, every row parsed; with CR-only line ends as well.
#[test]
fn quoted_fields_and_cr_only_line_ends_read_as_the_plain_file() {
    let dir = temp_dir("quoted");
    let quote = |line: &str| {
        line.split(',')
            .map(|f| format!("\"{f}\""))
            .collect::<Vec<_>>()
            .join(",")
    };
    let lines = [
        header9(),
        row9("a.jpg", 0),
        row9("b.jpg", 1),
        row9("c.jpg", 2),
    ];
    let plain = lines.join("\n") + "\n";
    let quoted: String = lines.iter().map(|l| quote(l) + "\r\n").collect();
    let files = [
        ("plain.csv", plain.clone()),
        ("quoted.csv", quoted.clone()),
        ("cr.csv", plain.replace('\n', "\r")),
        ("quoted-cr.csv", quoted.replace("\r\n", "\r")),
        ("bom.csv", format!("\u{feff}{}", plain.replace('\n', "\r"))),
    ];
    let mut read = Vec::new();
    for (name, text) in &files {
        let path = write(dir.path(), name, text);
        let mut input = LandmarkInput::open(&path).unwrap();
        assert_eq!(input.detect().unwrap(), InputFormat::Csv, "{name}");
        let schemes = [scheme13(), scheme9()];
        let scheme = input.scheme_from_header(&schemes).unwrap().clone();
        assert_eq!(scheme.name, "cat9", "{name}");
        let rows: Vec<_> = input
            .reader(InputFormat::Csv, &scheme, None)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        let seen: Vec<_> = rows.iter().map(|r| (r.image.clone(), r.line)).collect();
        assert_eq!(
            seen,
            [
                ("a.jpg".into(), 2),
                ("b.jpg".into(), 3),
                ("c.jpg".into(), 4)
            ],
            "{name}: images and line numbers"
        );
        read.push(
            rows.into_iter()
                .map(|r| r.points.unwrap())
                .collect::<Vec<_>>(),
        );
    }
    assert!(
        read.windows(2).all(|w| w[0] == w[1]),
        "every file gives the same points"
    );
    // A failing row of a CR-only file names its own line.
    let bad = plain.replace("b.jpg,", "b.jpg,x").replace('\n', "\r");
    let path = write(dir.path(), "bad-cr.csv", &bad);
    let rows: Vec<_> = LandmarkReader::open(&path, InputFormat::Csv, &scheme9(), None)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let reason = rows[1].points.as_ref().unwrap_err().to_string();
    let want = "bad-cr.csv:3: field 2 (left_eye_x): not a number";
    assert!(reason.contains(want), "{reason}");
}

/// A `.cat` file that starts with a UTF-8 byte-order mark (as Windows editors write) reads as
/// the file without it; a mark inside the line is a character of its token, shown by name.
#[test]
fn a_byte_order_mark_in_a_cat_file_is_read() {
    let dir = temp_dir("bom-cat");
    let line = "9 10 20 30 20 20 30 5 5 8 3 12 6 28 6 32 3 35 5";
    write(dir.path(), "a.jpg.cat", line);
    write(dir.path(), "b.jpg.cat", &format!("\u{feff}{line}\r\n"));
    write(
        dir.path(),
        "c.jpg.cat",
        &line.replacen("9 ", "9 \u{feff}", 1),
    );
    let rows: Vec<_> = LandmarkReader::open(dir.path(), InputFormat::Cat9, &scheme9(), None)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(rows.len(), 3);
    assert!(rows[0].points.is_ok());
    assert_eq!(rows[1].points, rows[0].points);
    let reason = rows[2].points.as_ref().unwrap_err().to_string();
    assert!(
        reason.ends_with("field 2 (x1): not a number: \"<U+FEFF>10\""),
        "{reason}"
    );
    assert!(!reason.contains("\\u{"), "no Rust escapes: {reason}");
}
