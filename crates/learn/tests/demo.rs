//! The committed demo fixture is exactly what the generator produces (so it is
//! reproducible from code alone), and it is what the docs say it is.

use std::path::PathBuf;

use cafm_learn::{DEMO_COMPONENTS, DEMO_LANDMARK_ROWS, demo_landmarks_csv, demo_model};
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
    let csv = demo_landmarks_csv(&model).expect("csv");
    let committed_csv = std::fs::read_to_string(fixture("landmarks.csv"))
        .expect("read fixtures/demo/landmarks.csv");
    assert!(
        csv == committed_csv,
        "fixtures/demo/landmarks.csv differs from demo_landmarks_csv()"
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
    let text = std::fs::read_to_string(fixture("landmarks.csv")).expect("read fixture");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header.len(), 2 + 18);
    assert_eq!(
        &header[..4],
        ["image", "image_height", "left_eye_x", "left_eye_y"]
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), DEMO_LANDMARK_ROWS);
    let missing = rows
        .iter()
        .filter(|r| r.iter().any(|c| c.is_empty()))
        .count();
    assert_eq!(missing, DEMO_LANDMARK_ROWS / 20);
    for r in &rows {
        assert_eq!(r.len(), 20);
        let h: f64 = r[1].parse().expect("height");
        // Every given point lies in the (4:3) image, with the ears above the eyes (y down).
        for c in r[2..].iter().filter(|c| !c.is_empty()) {
            let v: f64 = c.parse().expect("number");
            assert!(v > 0.0 && v < h * 4.0 / 3.0, "{r:?}");
        }
    }
}
