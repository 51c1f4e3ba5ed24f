//! The three landmark readers against hand-written files with known content (no model needed).

mod common;

use cafm_dataset::{DatasetError, HeightSource, InputFormat, InputRow, LandmarkReader};
use common::{fake_jpeg, scheme9, scheme13, temp_dir, write};

fn read_all(reader: LandmarkReader) -> Vec<InputRow> {
    reader.map(|r| r.unwrap()).collect()
}

fn cafm15_line(image: &str, pairs: &[(f64, f64)]) -> String {
    let mut s = image.to_string();
    for (x, y) in pairs {
        s.push_str(&format!(",{x},{y}"));
    }
    s
}

#[test]
fn cafm15_fits_the_last_13_pairs_and_reads_0_0_as_missing() {
    let dir = temp_dir("cafm15");
    let pairs: Vec<(f64, f64)> = (0..15)
        .map(|i| (10.0 + i as f64, -5.0 + 2.0 * i as f64))
        .collect();
    let mut missing = pairs.clone();
    missing[4] = (0.0, 0.0);
    missing[5] = (0.0, 7.0); // only one coordinate 0: a real landmark
    let header = (1..=15).map(|i| format!(",x{i},y{i}")).collect::<String>();
    let text = format!(
        "image{header}\n{}\n{}\n",
        cafm15_line("a.jpg", &pairs),
        cafm15_line("b.jpg", &missing)
    );
    let path = write(dir.path(), "CAT_00.csv", &text);
    assert_eq!(InputFormat::detect(&path).unwrap(), InputFormat::Cafm15);
    let rows = read_all(
        LandmarkReader::open(&path, InputFormat::Cafm15, &scheme13(), Some(480.0)).unwrap(),
    );
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[0].image.as_str(), rows[0].line), ("a.jpg", 2));
    assert_eq!((rows[1].image.as_str(), rows[1].line), ("b.jpg", 3));
    assert_eq!(rows[0].height, Some(480.0));
    assert_eq!(rows[0].height_source, HeightSource::Option);
    let p0 = rows[0].points.as_ref().unwrap();
    let want: Vec<Option<[f64; 2]>> = pairs[2..].iter().map(|&(x, y)| Some([x, y])).collect();
    assert_eq!(p0, &want);
    let p1 = rows[1].points.as_ref().unwrap();
    assert_eq!(p1[2], None, "pair 5 (index 2 of the last 13) is 0,0");
    assert_eq!(p1[3], Some([0.0, 7.0]));
    assert_eq!(p1.iter().filter(|p| p.is_none()).count(), 1);
}

#[test]
fn cafm15_malformed_rows_name_file_line_and_field() {
    let dir = temp_dir("cafm15-bad");
    let good: Vec<(f64, f64)> = (0..15).map(|i| (1.0 + i as f64, 2.0)).collect();
    let g = cafm15_line("g.jpg", &good);
    let short = cafm15_line("short.jpg", &good[..14]);
    let nan_text = g.replacen("g.jpg,1,2,2,2,3,2", "n.jpg,1,2,2,2,abc,2", 1);
    let inf_text = g.replacen("g.jpg,1,2,2,2,3,2,4,2", "i.jpg,1,2,2,2,3,2,inf,2", 1);
    let text = format!("h\n{g}\n{short}\n{nan_text}\n{inf_text}\n{g}\n");
    let path = write(dir.path(), "bad.csv", &text);
    let rows =
        read_all(LandmarkReader::open(&path, InputFormat::Cafm15, &scheme13(), None).unwrap());
    let reasons: Vec<Option<String>> = rows
        .iter()
        .map(|r| r.points.as_ref().err().map(|f| f.to_string()))
        .collect();
    let p = path.display();
    assert_eq!(reasons[0], None);
    assert_eq!(
        reasons[1],
        Some(format!("{p}:3: expected 31 fields, found 29"))
    );
    assert_eq!(
        reasons[2],
        Some(format!("{p}:4: field 6 (x3): not a number: \"abc\""))
    );
    assert_eq!(
        reasons[3],
        Some(format!("{p}:5: field 8 (x4): not finite: \"inf\""))
    );
    assert_eq!(reasons[4], None);
    assert_eq!(rows[0].height_source, HeightSource::None);
}

#[test]
fn csv_maps_columns_by_name_in_any_order() {
    let dir = temp_dir("csv");
    let scheme = scheme9();
    let mut cols = cafm_dataset::csv_landmark_columns(&scheme);
    cols.reverse();
    let header = format!("image_height,{},image", cols.join(","));
    // Value of column "<name>_x" = 10·index + 1, "_y" = 10·index + 2, in scheme order.
    let cell = |c: &str| -> String {
        let (name, axis) = c.rsplit_once('_').unwrap();
        let j = scheme.position(name).unwrap();
        (10 * j + if axis == "x" { 1 } else { 2 }).to_string()
    };
    let full: Vec<String> = cols.iter().map(|c| cell(c)).collect();
    let mut gap = full.clone();
    // Scheme landmark 0 (left_eye) is the last pair in reversed order; leave it empty.
    let n = gap.len();
    gap[n - 1] = String::new();
    gap[n - 2] = " ".into();
    let text = format!(
        "{header}\n300,{},a.jpg\n,{},\"b,c.jpg\"\n",
        full.join(","),
        gap.join(",")
    );
    let path = write(dir.path(), "ours.csv", &text);
    assert_eq!(InputFormat::detect(&path).unwrap(), InputFormat::Csv);
    let rows =
        read_all(LandmarkReader::open(&path, InputFormat::Csv, &scheme, Some(99.0)).unwrap());
    assert_eq!(rows.len(), 2);
    let p = rows[0].points.as_ref().unwrap();
    for (j, q) in p.iter().enumerate() {
        assert_eq!(*q, Some([(10 * j + 1) as f64, (10 * j + 2) as f64]));
    }
    assert_eq!(
        (rows[0].height, rows[0].height_source),
        (Some(300.0), HeightSource::Column)
    );
    assert_eq!(rows[1].image, "b,c.jpg");
    assert_eq!(
        (rows[1].height, rows[1].height_source),
        (Some(99.0), HeightSource::Option)
    );
    let p = rows[1].points.as_ref().unwrap();
    assert_eq!(p[0], None);
    assert_eq!(p[1], Some([11.0, 12.0]));
}

#[test]
fn csv_header_problems_are_fatal_and_name_the_column() {
    let dir = temp_dir("csv-header");
    let scheme = scheme9();
    let cols = cafm_dataset::csv_landmark_columns(&scheme);
    let cases = [
        (
            format!("image,{},extra", cols.join(",")),
            "unknown column \"extra\" (column 20)",
        ),
        (
            format!("image,{}", cols[..17].join(",")),
            "missing column \"right_ear_3_y\"",
        ),
        (
            format!("image,{},mouth_x", cols.join(",")),
            "duplicate column \"mouth_x\"",
        ),
        (cols.join(","), "missing column \"image\""),
    ];
    for (i, (header, want)) in cases.iter().enumerate() {
        let path = write(dir.path(), &format!("h{i}.csv"), &format!("{header}\n"));
        match LandmarkReader::open(&path, InputFormat::Csv, &scheme, None) {
            Err(DatasetError::Column { path: p, problem }) => {
                assert_eq!(p, path);
                let message = problem.to_string();
                assert!(
                    message.contains(want),
                    "{message:?} should contain {want:?}"
                );
            }
            other => panic!("case {i}: expected an input error, got {other:?}"),
        }
    }
}

#[test]
fn csv_malformed_rows() {
    let dir = temp_dir("csv-rows");
    let scheme = scheme9();
    let cols = cafm_dataset::csv_landmark_columns(&scheme);
    let vals: Vec<String> = (0..18).map(|i| i.to_string()).collect();
    let mut half = vals.clone();
    half[5] = String::new(); // left... mouth_y (landmark 2's y) empty, x given
    let mut bad_h = vec!["-3".to_string()];
    bad_h.extend(vals.clone());
    let text = format!(
        "image,image_height,{}\nok.jpg,,{}\nhalf.jpg,,{}\nshort.jpg,,1,2\nh.jpg,{}\n",
        cols.join(","),
        vals.join(","),
        half.join(","),
        bad_h.join(",")
    );
    let path = write(dir.path(), "rows.csv", &text);
    let rows = read_all(LandmarkReader::open(&path, InputFormat::Csv, &scheme, None).unwrap());
    let p = path.display();
    let reason = |i: usize| rows[i].points.as_ref().err().map(|f| f.to_string());
    assert_eq!(reason(0), None);
    assert_eq!(
        reason(1),
        Some(format!(
            "{p}:3: field 8 (mouth_y): empty while mouth_x is given"
        ))
    );
    assert_eq!(
        reason(2),
        Some(format!("{p}:4: expected 20 fields, found 4"))
    );
    assert_eq!(
        reason(3),
        Some(format!(
            "{p}:5: field 2 (image_height): image height must be positive, got -3"
        ))
    );
}

#[test]
fn cat9_folder_is_searched_recursively_in_sorted_order_with_jpeg_heights() {
    let dir = temp_dir("cat9");
    let line = |k: i32| {
        let mut s = "9".to_string();
        for p in 0..9 {
            s.push_str(&format!(" {} {}", 100 * k + p, -p + k));
        }
        s + " \n"
    };
    write(dir.path(), "b/00000002_000.jpg.cat", &line(2));
    write(dir.path(), "a/00000009_000.jpg.cat", &line(9));
    write(dir.path(), "a/00000001_000.jpg.cat", &line(1));
    write(dir.path(), "a/bad.jpg.cat", "9 1 2 3\n");
    write(dir.path(), "notes.txt", "not an annotation");
    std::fs::write(dir.path().join("a/00000001_000.jpg"), fake_jpeg(640, 427)).unwrap();
    std::fs::write(dir.path().join("b/00000002_000.jpg"), b"not a jpeg").unwrap();
    assert_eq!(InputFormat::detect(dir.path()).unwrap(), InputFormat::Cat9);
    let reader =
        LandmarkReader::open(dir.path(), InputFormat::Cat9, &scheme9(), Some(500.0)).unwrap();
    assert_eq!(reader.total_rows(), Some(4));
    let rows = read_all(reader);
    let images: Vec<&str> = rows.iter().map(|r| r.image.as_str()).collect();
    assert_eq!(
        images,
        [
            "a/00000001_000.jpg",
            "a/00000009_000.jpg",
            "a/bad.jpg",
            "b/00000002_000.jpg"
        ]
    );
    assert_eq!(
        (rows[0].height, rows[0].height_source),
        (Some(427.0), HeightSource::Jpeg)
    );
    assert_eq!(
        (rows[1].height, rows[1].height_source),
        (Some(500.0), HeightSource::Option)
    );
    let p = rows[0].points.as_ref().unwrap();
    assert_eq!(p.len(), 9);
    assert_eq!(
        p[8],
        Some([108.0, -7.0]),
        "negative coordinates are real landmarks"
    );
    let bad = rows[2].points.as_ref().unwrap_err();
    assert_eq!(bad.line, 1);
    assert!(
        bad.to_string().contains("expected 19 fields, found 4"),
        "{bad}"
    );
    let jpeg = rows[3].points.as_ref().unwrap_err().to_string();
    assert!(jpeg.contains("00000002_000.jpg: not a JPEG"), "{jpeg}");
}

#[test]
fn scheme_sizes_that_the_format_cannot_give_are_fatal() {
    let dir = temp_dir("cat9-scheme");
    assert!(matches!(
        LandmarkReader::open(dir.path(), InputFormat::Cat9, &scheme13(), None),
        Err(DatasetError::SchemeDoesNotFit {
            format: InputFormat::Cat9,
            landmarks: 13,
            ..
        })
    ));
    assert!(matches!(
        LandmarkReader::open(
            &dir.path().join("none.csv"),
            InputFormat::Csv,
            &scheme9(),
            None
        ),
        Err(DatasetError::Io { .. })
    ));
}

#[test]
fn real_cat9_annotations_all_parse() {
    let Some(dir) =
        cafm_testdata::dir(cafm_testdata::Data::Cat9, "real_cat9_annotations_all_parse")
    else {
        return;
    };
    let reader = LandmarkReader::open(&dir, InputFormat::Cat9, &scheme9(), None).unwrap();
    assert_eq!(
        reader.total_rows(),
        Some(224),
        "the README says 224 annotations"
    );
    let rows = read_all(reader);
    let mut negative = 0;
    for r in &rows {
        let points = r.points.as_ref().unwrap_or_else(|f| panic!("{f}"));
        assert_eq!(points.len(), 9);
        assert!(points.iter().all(Option::is_some));
        negative += points.iter().flatten().any(|p| p[0] < 0.0 || p[1] < 0.0) as usize;
        assert_eq!(
            r.height_source,
            HeightSource::None,
            "the images are not included"
        );
    }
    // About 10 % of the full set has a coordinate below 0 (README); the subset has some too.
    assert!(negative > 0 && negative < rows.len() / 3, "{negative}");
}
