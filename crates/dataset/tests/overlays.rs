//! `--outputs overlays`: on the real CAT photos with the real model (every fitted row gets an
//! overlay of its photo's size, the fitted-landmark colour at every fitted landmark, the
//! changed pixels cover the projected mesh), determinism for 1 and N threads, and bad photos
//! (corrupt, missing, wrong --images folder) giving warnings and every other output.

mod common;

use std::path::{Path, PathBuf};

use cafm_dataset::{
    CANVAS_COLOR, CONTACT_SHEET_FILE, InputFormat, OVERLAYS_DIR, RunOptions, Summary, jpeg_size,
    run,
};
use cafm_fit::FitOptions;
use cafm_model::MorphableModel;
use cafm_render::{Image, LandmarkStyle};
use common::read_csv;

fn options(landmarks: &Path, out: &Path, outputs: &str, threads: usize) -> RunOptions {
    let mut o = RunOptions::new(landmarks);
    o.out = out.to_path_buf();
    o.outputs = outputs.parse().unwrap();
    o.threads = Some(threads);
    o
}

fn read_npy(path: &Path) -> (Vec<u64>, Vec<f64>) {
    let bytes = std::fs::read(path).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = npy.shape().to_vec();
    (shape, npy.into_vec::<f64>().unwrap())
}

/// The overlay name of an image, as the run names meshes and overlays.
fn overlay_name(image: &str) -> String {
    let stem = image.rsplit_once('.').map_or(image, |(s, _)| s);
    stem.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn decode(path: &Path) -> Image {
    Image::decode(&std::fs::read(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn overlay_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.join(OVERLAYS_DIR))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

/// The bounding box of the mesh's triangles clipped to the image `[0, w] × [0, h]`
/// (Sutherland–Hodgman on each triangle): what of the mesh can be seen.
fn clipped_mesh_box(xy: &[f64], triangles: &[[u32; 3]], w: f64, h: f64) -> ([f64; 2], [f64; 2]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for t in triangles {
        let mut poly: Vec<[f64; 2]> = t
            .iter()
            .map(|&i| [xy[2 * i as usize], xy[2 * i as usize + 1]])
            .collect();
        for (axis, bound, keep_below) in
            [(0, 0.0, false), (0, w, true), (1, 0.0, false), (1, h, true)]
        {
            let inside = |p: &[f64; 2]| {
                if keep_below {
                    p[axis] <= bound
                } else {
                    p[axis] >= bound
                }
            };
            let mut next = Vec::new();
            for k in 0..poly.len() {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                if inside(&a) {
                    next.push(a);
                }
                if inside(&a) != inside(&b) {
                    let s = (bound - a[axis]) / (b[axis] - a[axis]);
                    next.push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
                }
            }
            poly = next;
            if poly.is_empty() {
                break;
            }
        }
        for p in poly {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    (lo, hi)
}

fn demo_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/demo")
}

fn demo_model() -> MorphableModel {
    MorphableModel::load(&demo_dir().join("model.cafm")).unwrap()
}

#[test]
fn real_photos_get_overlays_that_match_the_fit() {
    let Some(photos) = cafm_testdata::dir(cafm_testdata::Data::Cat9Photos, "real_photos_overlays")
    else {
        return;
    };
    let Some(model_dir) = cafm_testdata::dir(cafm_testdata::Data::Model, "real_photos_overlays")
    else {
        return;
    };
    let model = MorphableModel::load(&model_dir).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("n");
    let outputs = "params,projected,landmarks,overlays";
    let summary = run(&model, options(&photos, &out, outputs, 2), &mut |_| {}).unwrap();
    assert!(summary.fitted >= 150, "{} fitted", summary.fitted);
    assert!(summary.warnings.is_empty(), "{:?}", summary.warnings);
    assert!(summary.files.contains(&"overlays/".to_string()));

    let params = read_csv(&out.join("params.csv"));
    let fitted = read_csv(&out.join("fitted_landmarks.csv"));
    let (shape, projected) = read_npy(&out.join("projected.npy"));
    let n = shape[1] as usize;
    let fitted_colour = LandmarkStyle::default().fitted;
    let mut checked_landmarks = 0;
    for (r, (p, l)) in params.iter().zip(&fitted).enumerate() {
        let name = overlay_name(&p["image"]);
        let file = out.join(OVERLAYS_DIR).join(format!("{name}.png"));
        if p["status"] != "ok" {
            assert!(!file.exists(), "{name}: failed rows get no overlay");
            continue;
        }
        let photo_path = photos.join(&p["image"]);
        let overlay = decode(&file);
        let (w, h) = jpeg_size(&photo_path).unwrap();
        assert_eq!((overlay.width(), overlay.height()), (w, h), "{name}");
        // The fitted-landmark colour at every fitted landmark inside the picture.
        for k in 0..9 {
            let key = |axis: &str| {
                l.keys()
                    .filter(|c| c.ends_with(axis) && c != &"image" && c != &"image_height")
                    .count()
            };
            assert_eq!(key("_x"), 9);
            let cols: Vec<&String> = {
                let mut c: Vec<&String> = l.keys().filter(|c| c.ends_with("_x")).collect();
                c.sort();
                c
            };
            let cx = cols[k];
            let cy = cx.replace("_x", "_y");
            let (x, y): (f64, f64) = (l[cx].parse().unwrap(), l[&cy].parse().unwrap());
            if x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64 {
                assert_eq!(
                    overlay.pixel(x as u32, y as u32),
                    fitted_colour,
                    "{name}: landmark {cx} at ({x}, {y})"
                );
                checked_landmarks += 1;
            }
        }
        // The pixels that differ from the photo cover the projected mesh (clipped).
        let photo = decode(&photo_path);
        let mut changed = [u32::MAX, u32::MAX, 0, 0];
        for y in 0..h {
            for x in 0..w {
                if overlay.pixel(x, y) != photo.pixel(x, y) {
                    changed = [
                        changed[0].min(x),
                        changed[1].min(y),
                        changed[2].max(x),
                        changed[3].max(y),
                    ];
                }
            }
        }
        let verts = &projected[r * n * 2..(r + 1) * n * 2];
        let (lo, hi) = clipped_mesh_box(verts, model.triangles(), w as f64, h as f64);
        // A silhouette vertex or clip corner may lie on a pixel boundary: the pixel whose
        // centre is inside may be its neighbour.
        let mesh_box = [
            lo[0].floor(),
            lo[1].floor(),
            hi[0].ceil() - 1.0,
            hi[1].ceil() - 1.0,
        ]
        .map(|v| v.max(0.0) as u32);
        assert!(
            changed[0] <= mesh_box[0] + 1
                && changed[1] <= mesh_box[1] + 1
                && changed[2] + 1 >= mesh_box[2]
                && changed[3] + 1 >= mesh_box[3],
            "{name}: changed pixels {changed:?} do not cover the mesh {mesh_box:?}"
        );
    }
    assert!(checked_landmarks > 1000, "{checked_landmarks}");
    let sheet = decode(&out.join(OVERLAYS_DIR).join(CONTACT_SHEET_FILE));
    assert_eq!(sheet.width(), 8 * 244, "8 thumbnails a row");
    assert_eq!(sheet.height(), 8 * (180 + 34 + 4), "64 thumbnails: 8 rows");

    // Determinism: one thread gives the same bytes in every overlay and the sheet.
    let out1 = tmp.path().join("1");
    run(&model, options(&photos, &out1, outputs, 1), &mut |_| {}).unwrap();
    let (a, b) = (overlay_files(&out), overlay_files(&out1));
    assert_eq!(a.len() as u64, summary.fitted + 1);
    assert!(a == b, "overlays differ between 1 and 2 threads");
}

/// Copies a few real CAT photos with their annotations, then breaks two photos.
#[test]
fn corrupt_and_missing_photos_give_warnings_and_canvases() {
    let Some(photos) = cafm_testdata::dir(cafm_testdata::Data::Cat9Photos, "bad_photo_overlays")
    else {
        return;
    };
    let Some(model_dir) = cafm_testdata::dir(cafm_testdata::Data::Model, "bad_photo_overlays")
    else {
        return;
    };
    let model = MorphableModel::load(&model_dir).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("cats");
    std::fs::create_dir_all(&input).unwrap();
    let mut cats: Vec<PathBuf> = std::fs::read_dir(photos.join("CAT_04"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".jpg.cat"))
        .collect();
    cats.sort();
    for cat in &cats[..4] {
        let jpg = PathBuf::from(cat.to_string_lossy().strip_suffix(".cat").unwrap());
        let name = cat.file_name().unwrap();
        std::fs::copy(cat, input.join(name)).unwrap();
        std::fs::copy(&jpg, input.join(jpg.file_name().unwrap())).unwrap();
    }
    let names: Vec<String> = cats[..4]
        .iter()
        .map(|c| {
            c.file_name()
                .unwrap()
                .to_string_lossy()
                .strip_suffix(".cat")
                .unwrap()
                .to_string()
        })
        .collect();
    // Row 1: truncated after its header (the size is still read; the pixels are not).
    let truncated = input.join(&names[1]);
    let bytes = std::fs::read(&truncated).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    // Row 2: no photo at all.
    std::fs::remove_file(input.join(&names[2])).unwrap();

    let out = tmp.path().join("out");
    let summary: Summary = run(
        &model,
        options(&input, &out, "params,projected,cafm,overlays", 2),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(summary.failed, 0, "a bad photo never fails its row");
    assert_eq!(summary.exit_code(), 0);
    assert_eq!(summary.warnings.len(), 2, "{:?}", summary.warnings);
    let w1 = &summary.warnings[0];
    assert_eq!((w1.row, w1.file.clone()), (1, truncated.clone()));
    assert!(w1.reason.contains("not decoded"), "{}", w1.reason);
    let w2 = &summary.warnings[1];
    assert_eq!((w2.row, w2.file.clone()), (2, input.join(&names[2])));
    assert!(w2.reason.contains("not read"), "{}", w2.reason);
    // summary.json says the same.
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["warnings"].as_array().unwrap().len(), 2);
    assert_eq!(json["warnings"][0]["row"], 1);
    // Every other output is there; the broken rows have canvas overlays.
    for f in [
        "params.csv",
        "projected.npy",
        "Scaler.npy",
        "generated_Shape.npy",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let overlays = overlay_files(&out);
    assert_eq!(overlays.len(), 5, "4 overlays and the sheet");
    for (i, n) in names.iter().enumerate() {
        let img = decode(
            &out.join(OVERLAYS_DIR)
                .join(format!("{}.png", overlay_name(n))),
        );
        let corner = img.pixel(img.width() - 1, img.height() - 1);
        assert_eq!(corner == CANVAS_COLOR, i == 1 || i == 2, "row {i} {n}");
    }
}

#[test]
fn csv_rows_without_photos_get_canvases_and_a_wrong_images_folder_warns_per_row() {
    let model = demo_model();
    let tmp = tempfile::tempdir().unwrap();
    let head: String = std::fs::read_to_string(demo_dir().join("landmarks.csv"))
        .unwrap()
        .lines()
        .take(6)
        .map(|l| format!("{l}\n"))
        .collect();
    let landmarks = tmp.path().join("landmarks.csv");
    std::fs::write(&landmarks, head).unwrap();
    let mut o = options(
        &landmarks,
        &tmp.path().join("a"),
        "params,landmarks,overlays",
        2,
    );
    o.fit = FitOptions::for_model(&model);
    o.format = Some(InputFormat::Csv);
    let plain = run(&model, o.clone(), &mut |_| {}).unwrap();
    assert!(
        plain.warnings.is_empty(),
        "no --images: canvases, no warning"
    );
    let rows = read_csv(&tmp.path().join("a/params.csv"));
    let fitted = read_csv(&tmp.path().join("a/fitted_landmarks.csv"));
    for (p, l) in rows.iter().zip(&fitted) {
        let img = decode(
            &tmp.path()
                .join("a")
                .join(OVERLAYS_DIR)
                .join(format!("{}.png", overlay_name(&p["image"]))),
        );
        // Canvas height from the row's image_height, width from the landmarks with a margin.
        let h: f64 = p["image_height"].parse().unwrap();
        assert_eq!(img.height() as f64, h);
        let max_x = l
            .iter()
            .filter(|(k, _)| k.ends_with("_x"))
            .map(|(_, v)| v.parse::<f64>().unwrap())
            .fold(0.0, f64::max);
        assert!(
            img.width() as f64 > max_x + 19.0,
            "{} vs {max_x}",
            img.width()
        );
        assert_eq!(img.pixel(img.width() - 1, img.height() - 1), CANVAS_COLOR);
    }

    o.images = Some(tmp.path().join("no such folder"));
    o.out = tmp.path().join("b");
    let warned = run(&model, o, &mut |_| {}).unwrap();
    assert_eq!(warned.fitted, 5);
    assert_eq!(warned.warnings.len(), 5, "one warning per row");
    for (i, w) in warned.warnings.iter().enumerate() {
        assert_eq!(w.row, i as u64);
        assert!(w.file.starts_with(tmp.path().join("no such folder")));
    }
    // The pictures are the same canvases as without --images.
    assert!(overlay_files(&tmp.path().join("a")) == overlay_files(&tmp.path().join("b")));
}

#[test]
fn without_the_overlays_output_nothing_changes() {
    let model = demo_model();
    let tmp = tempfile::tempdir().unwrap();
    let mut o = options(
        &demo_dir().join("landmarks.csv"),
        &tmp.path().join("a"),
        "params",
        1,
    );
    o.fit = FitOptions::for_model(&model);
    let s = run(&model, o, &mut |_| {}).unwrap();
    assert!(!tmp.path().join("a").join(OVERLAYS_DIR).exists());
    let json = std::fs::read_to_string(tmp.path().join("a/summary.json")).unwrap();
    assert!(
        !json.contains("warnings"),
        "no warnings key when there are none"
    );
    assert!(s.warnings.is_empty());
}
