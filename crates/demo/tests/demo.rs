//! The committed demo fixture is exactly what the generator produces (so it is
//! reproducible from code alone), and it is what the docs say it is.

use std::path::PathBuf;

use cafm_dataset::{InputFormat, LandmarkReader};
use cafm_demo::{
    DEMO_COMPONENTS, DEMO_IMAGE_HEIGHT, DEMO_LANDMARK_ROWS, demo_model, write_demo_landmarks,
};
use cafm_model::MorphableModel;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/demo")
        .join(name)
}

#[test]
fn committed_demo_fixture_is_reproduced_bit_for_bit() {
    let model = demo_model().expect("demo model");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("model.cafm");
    model.write_model_file(&path).expect("write");
    let fresh = std::fs::read(&path).expect("read fresh");
    let committed = std::fs::read(fixture("model.cafm")).expect("read fixtures/demo/model.cafm");
    assert!(
        fresh == committed,
        "fixtures/demo/model.cafm differs from demo_model(): regenerate with `cargo xtask build-demo`"
    );
    let csv_path = dir.path().join("landmarks.csv");
    let rows = write_demo_landmarks(&model, &csv_path).expect("write landmarks");
    assert_eq!(rows, DEMO_LANDMARK_ROWS as u64);
    let csv = std::fs::read_to_string(&csv_path).expect("read fresh landmarks");
    let committed_csv = std::fs::read_to_string(fixture("landmarks.csv"))
        .expect("read fixtures/demo/landmarks.csv");
    assert!(
        csv == committed_csv,
        "fixtures/demo/landmarks.csv differs from write_demo_landmarks(): regenerate with `cargo xtask build-demo`"
    );
    // Small enough to commit.
    assert!(committed.len() + committed_csv.len() < 500_000);
}

#[test]
fn demo_model_follows_the_build_convention_and_carries_cat9() {
    let model = MorphableModel::read_model_file(&fixture("model.cafm")).expect("read fixture");
    assert_eq!(model.vertex_count(), 642);
    assert_eq!(model.component_count(), DEMO_COMPONENTS);
    // Unit, orthogonal rows up to the f32 rounding of the stored values
    // (relative 2⁻²⁴ per entry, accumulated over 3n = 1926 terms: ≲ 1e-6).
    for i in 0..DEMO_COMPONENTS {
        for j in 0..DEMO_COMPONENTS {
            let d: f64 = model
                .component(i)
                .iter()
                .zip(model.component(j))
                .map(|(a, b)| a * b)
                .sum();
            assert!(
                (d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-6,
                "rows {i},{j}: {d}"
            );
        }
    }
    assert!(model.sigma().windows(2).all(|w| w[0] >= w[1]));
    let scheme = model.scheme("cat9").expect("cat9 scheme");
    let names: Vec<&str> = scheme.landmarks.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, cafm_synth::CAT9_NAMES);
    // Ears left to right in x on the mean; eyes above the mouth; face towards +z.
    let lm = model.landmarks(scheme, &[]).expect("landmarks");
    for w in lm[3..9].windows(2) {
        assert!(w[0][0] < w[1][0]);
    }
    assert!(lm[0][1] > lm[2][1] && lm[1][1] > lm[2][1] && lm[2][2] > 0.0);
}

#[test]
fn demo_landmarks_have_the_documented_shape() {
    let model = MorphableModel::read_model_file(&fixture("model.cafm")).expect("read fixture");
    let scheme = model.scheme("cat9").expect("cat9 scheme");
    let path = fixture("landmarks.csv");
    assert_eq!(
        InputFormat::detect(&path).expect("detect"),
        InputFormat::Csv
    );
    let rows: Vec<_> = LandmarkReader::open(&path, InputFormat::Csv, scheme, None)
        .expect("open with the dataset reader")
        .map(|r| r.expect("row"))
        .collect();
    assert_eq!(rows.len(), DEMO_LANDMARK_ROWS);
    let mut missing = 0;
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.image, format!("demo_{i:03}.png"));
        assert_eq!(row.height, Some(DEMO_IMAGE_HEIGHT));
        let points = row.points.as_ref().expect("well-formed row");
        assert_eq!(points.len(), 9);
        // At least 5 points stay present (the generator's promise); every given point
        // lies in the square image, at 0.01 px resolution.
        assert!(points.iter().flatten().count() >= 5, "{row:?}");
        missing += points.iter().filter(|p| p.is_none()).count();
        for p in points.iter().flatten() {
            for v in p {
                assert!(*v > 0.0 && *v < DEMO_IMAGE_HEIGHT, "{row:?}");
                assert_eq!((v * 100.0).round() / 100.0, *v);
            }
        }
        // Ears above the eyes (y down) for these moderate poses.
        assert!(
            points[4]
                .zip(points[0])
                .is_none_or(|(ear, eye)| ear[1] < eye[1])
        );
    }
    // 1 % of 900 points, give or take: some rows exercise missing landmarks.
    assert!((1..=30).contains(&missing), "{missing} missing points");
}
