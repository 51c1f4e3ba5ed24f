//! `overlay_format`: JPEG overlays for rows drawn on a photo, PNG for rows drawn on a canvas
//! and for the contact sheet, and the size estimate that follows the format.

use std::path::{Path, PathBuf};

use cafm_dataset::{CONTACT_SHEET_FILE, OVERLAYS_DIR, OverlayFormat, RunOptions, Summary, run};
use cafm_model::MorphableModel;
use cafm_render::{Image, Rgb};

fn demo_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/demo")
}

/// The demo's first `rows` rows, photos (plain 480 px squares) for the first `photos`.
fn inputs(dir: &Path, rows: usize, photos: usize) -> (PathBuf, PathBuf, Vec<String>) {
    let text = std::fs::read_to_string(demo_dir().join("landmarks.csv")).unwrap();
    let lines: Vec<&str> = text.lines().take(rows + 1).collect();
    let csv = dir.join("in.csv");
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let images = dir.join("photos");
    std::fs::create_dir_all(&images).unwrap();
    let names: Vec<String> = lines[1..]
        .iter()
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect();
    for (i, name) in names.iter().take(photos).enumerate() {
        let shade = 60 + 30 * i as u8;
        let photo = Image::new(480, 480, Rgb([shade, 100, 140])).unwrap();
        std::fs::write(images.join(name), photo.encode_png().unwrap()).unwrap();
    }
    (csv, images, names)
}

fn options(csv: &Path, images: &Path, out: &Path, format: OverlayFormat) -> RunOptions {
    let mut o = RunOptions::new(csv);
    o.out = out.to_path_buf();
    o.outputs = "params,overlays".parse().unwrap();
    o.images = Some(images.to_path_buf());
    o.threads = Some(2);
    o.overlay_format = format;
    o
}

fn overlays_estimate(s: &Summary) -> u64 {
    let dir = format!("{OVERLAYS_DIR}/");
    s.expected_output
        .files
        .iter()
        .find(|f| f.name == dir)
        .unwrap()
        .bytes
}

#[test]
fn jpeg_overlays_for_photo_rows_png_for_canvases_and_the_sheet() {
    let model = MorphableModel::load(&demo_dir().join("model.cafm")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (csv, images, names) = inputs(tmp.path(), 5, 3);
    let out = tmp.path().join("jpeg");
    let s = run(
        &model,
        options(&csv, &images, &out, OverlayFormat::Jpeg),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        (s.fitted, s.warnings.len()),
        (5, 2),
        "two rows have no photo"
    );
    let dir = out.join(OVERLAYS_DIR);
    for (i, name) in names.iter().enumerate() {
        let stem = name.rsplit_once('.').unwrap().0;
        let (jpg, png) = (
            dir.join(format!("{stem}.jpg")),
            dir.join(format!("{stem}.png")),
        );
        let on_photo = i < 3;
        assert_eq!(
            (jpg.exists(), png.exists()),
            (on_photo, !on_photo),
            "row {i}"
        );
        let file = if on_photo { &jpg } else { &png };
        let bytes = std::fs::read(file).unwrap();
        let magic: &[u8] = if on_photo {
            &[0xFF, 0xD8, 0xFF]
        } else {
            b"\x89PNG"
        };
        assert!(bytes.starts_with(magic), "{}", file.display());
        let img = Image::decode(&bytes).unwrap();
        if on_photo {
            assert_eq!((img.width(), img.height()), (480, 480));
            // A corner far from the head keeps the photo's colour within JPEG's error.
            let Rgb(c) = img.pixel(2, 477);
            let want = [60 + 30 * i as u8, 100, 140];
            assert!(
                c.iter().zip(want).all(|(a, b)| a.abs_diff(b) <= 6),
                "{c:?} vs {want:?}"
            );
        }
    }
    let sheet = std::fs::read(dir.join(CONTACT_SHEET_FILE)).unwrap();
    assert!(sheet.starts_with(b"\x89PNG"));
    // Deterministic: a second run writes the same bytes.
    let again = tmp.path().join("again");
    run(
        &model,
        options(&csv, &images, &again, OverlayFormat::Jpeg),
        &mut |_| {},
    )
    .unwrap();
    for name in &names[..3] {
        let f = format!("{}.jpg", name.rsplit_once('.').unwrap().0);
        let a = std::fs::read(dir.join(&f)).unwrap();
        assert_eq!(
            a,
            std::fs::read(again.join(OVERLAYS_DIR).join(&f)).unwrap(),
            "{f}"
        );
    }
    // The PNG run's overlays on photos are PNG; the estimate follows the format.
    let png_out = tmp.path().join("png");
    let p = run(
        &model,
        options(&csv, &images, &png_out, OverlayFormat::Png),
        &mut |_| {},
    )
    .unwrap();
    let first = names[0].rsplit_once('.').unwrap().0;
    assert!(
        png_out
            .join(OVERLAYS_DIR)
            .join(format!("{first}.png"))
            .exists()
    );
    assert!(
        !png_out
            .join(OVERLAYS_DIR)
            .join(format!("{first}.jpg"))
            .exists()
    );
    assert!(overlays_estimate(&s) < overlays_estimate(&p));
    assert!(s.expected_output.total < p.expected_output.total);
}

#[test]
fn overlay_format_names_parse() {
    assert_eq!("png".parse::<OverlayFormat>().unwrap(), OverlayFormat::Png);
    assert_eq!(
        "jpeg".parse::<OverlayFormat>().unwrap(),
        OverlayFormat::Jpeg
    );
    assert_eq!("jpg".parse::<OverlayFormat>().unwrap(), OverlayFormat::Jpeg);
    assert_eq!(OverlayFormat::default(), OverlayFormat::Png);
    assert!("gif".parse::<OverlayFormat>().is_err());
    assert_eq!(OverlayFormat::Jpeg.to_string(), "jpeg");
}
