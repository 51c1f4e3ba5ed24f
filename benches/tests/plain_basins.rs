//! Issue 28: cafm's plain `Exact` fits of the CAT annotations are the lowest minimum of
//! eq. 8 an independent multi-start minimiser finds (`cafm_benches::basins`), and
//! stationary. A lean subset (a debug build of the minimiser): the first rows of
//! the annotations with their 9 landmarks, from 15 grid starts
//! (yaw −60…60° by 30° × roll −90, 0, 90°), `Paper`'s solution and `Exact`'s own. The
//! whole set (224 rows × 45 grid starts, 9-point and leave-one-out fits) is
//! `cargo run --release -p cafm-benches --example plain_basins`.
//!
//! And the leave-one-out fits `evaluate` and `calibrate-scheme` run
//! (`Fitter::leave_one_out`) on the eight-point problems where a fresh fit alone stops in
//! a higher basin.

use cafm::camera::ImageFrame;
use cafm::dataset::{InputFormat, LandmarkReader};
use cafm::fit::{FitOptions, FitWorkspace, Fitter, Landmarks, Method};
use cafm::model::{LandmarkScheme, MorphableModel};
use cafm_benches::basins::{Problem, State, check};

/// Rows of the annotations checked (of 224).
const ROWS: usize = 12;

/// The lean grid: yaw −60…60° by 30° × roll −90, 0, 90°.
fn lean_grid() -> Vec<[f64; 3]> {
    let mut angles = Vec::new();
    for yaw in [-60.0, -30.0, 0.0, 30.0, 60.0] {
        for roll in [-90.0, 0.0, 90.0] {
            angles.push([yaw, 0.0, roll]);
        }
    }
    angles
}

/// The CAT annotations' landmarks of `image` in the y-up frame, all weights 1.
fn row(samples: &[cafm::eval::Sample], image: &str) -> Landmarks {
    let s = samples.iter().find(|s| s.image == image).unwrap();
    let points = s.points.as_ref().unwrap();
    let frame = ImageFrame { height: s.height };
    Landmarks {
        points: points
            .iter()
            .map(|p| p.map(|p| frame.from_pixel(p)))
            .collect(),
        weights: vec![1.0; points.len()],
    }
}

/// Eight-point problems (row, scheme, left-out landmark) where the fresh `Exact` fit
/// stops in a higher basin (the full check's list: up to 42 % above the lowest minimum;
/// `00000927_004` needs the turned starts, `00000929_013` the other fits' cameras).
const HIGHER_BASINS: [(&str, &str, usize); 6] = [
    ("CAT_00/00000001_020.jpg", "cat9", 3),
    ("CAT_00/00000001_027.jpg", "cat9", 8),
    ("CAT_04/00000911_015.jpg", "cat9", 3),
    ("CAT_04/00000927_004.jpg", "cat9", 8),
    ("CAT_04/00000929_013.jpg", "cat9-vertex", 7),
    ("CAT_04/00000901_027.jpg", "cat9", 8),
];

#[test]
fn leave_one_out_fits_reach_the_lowest_minimum_where_fresh_fits_do_not() {
    let Some([model_dir, cat9]) = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9],
        "leave_one_out_fits_reach_the_lowest_minimum_where_fresh_fits_do_not",
    ) else {
        return;
    };
    let model = MorphableModel::load(&model_dir).unwrap();
    let options = FitOptions::for_model(&model);
    let angles = lean_grid();
    for (image, scheme_name, j) in HIGHER_BASINS {
        let scheme = LandmarkScheme::builtin(scheme_name).unwrap();
        let reader = LandmarkReader::open(&cat9, InputFormat::Cat9, &scheme, None).unwrap();
        let samples = cafm::eval::read_samples(reader).unwrap();
        let fitter = Fitter::new(&model, &scheme, options).unwrap();
        let basis = model.landmark_basis(&scheme).unwrap();
        let full = row(&samples, image);
        let guarded = fitter
            .leave_one_out(&full, &options, &mut FitWorkspace::new())
            .swap_remove(j)
            .unwrap()
            .unwrap();
        let mut lm = full.clone();
        lm.points[j] = None;
        let fresh = fitter.fit(&lm).unwrap();
        let p = Problem::new(&basis, &lm, fitter.lambda(&options));
        let starts = vec![State::of_fit(&fresh), State::of_fit(&guarded)];
        let c = check(&p, &guarded, starts, &angles);
        let fresh_gap = (p.objective(&State::of_fit(&fresh)) - c.lowest) / c.lowest;
        assert!(
            c.gap <= 1e-9 && c.decrement <= 1e-10,
            "{image} without {j} ({scheme_name}): guarded fit {} vs lowest {} (decrement {:e})",
            c.exact,
            c.lowest,
            c.decrement
        );
        // The case is still one the guard is needed for.
        assert!(
            fresh_gap > 1e-2,
            "{image} without {j} ({scheme_name}): the fresh fit is only {fresh_gap:e} above"
        );
    }
}

#[test]
fn exact_fits_of_cat_annotations_are_the_lowest_stationary_minimum() {
    let Some([model_dir, cat9]) = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9],
        "exact_fits_of_cat_annotations_are_the_lowest_stationary_minimum",
    ) else {
        return;
    };
    let model = MorphableModel::load(&model_dir).unwrap();
    let scheme = LandmarkScheme::cat9();
    let reader = LandmarkReader::open(&cat9, InputFormat::Cat9, &scheme, None).unwrap();
    let samples = cafm::eval::read_samples(reader).unwrap();
    let options = FitOptions::for_model(&model);
    let paper = FitOptions {
        method: Method::Paper,
        ..options
    };
    let fitter = Fitter::new(&model, &scheme, options).unwrap();
    let basis = model.landmark_basis(&scheme).unwrap();
    let lambda = fitter.lambda(&options);
    let angles = lean_grid();
    let mut checked = 0;
    for s in samples.iter().take(ROWS) {
        let points = s.points.as_ref().unwrap();
        let frame = ImageFrame { height: s.height };
        let full = Landmarks {
            points: points
                .iter()
                .map(|p| p.map(|p| frame.from_pixel(p)))
                .collect(),
            weights: vec![1.0; points.len()],
        };
        // The 9-point fits (the leave-one-out ones: the test below).
        let rows = vec![(None::<usize>, full)];
        for (j, lm) in rows {
            let exact = fitter.fit(&lm).unwrap();
            let p = Problem::new(&basis, &lm, lambda);
            let starts = vec![
                State::of_fit(&exact),
                State::of_fit(&fitter.fit_with(&lm, &paper).unwrap()),
            ];
            let c = check(&p, &exact, starts, &angles);
            // The objective is eq. 8 as cafm computes it, no start reaches a lower
            // minimum, and Exact's result is stationary.
            let match_ = (c.exact - c.reported).abs() / c.reported;
            for (what, value, bound) in [
                ("recomputed objective's relative difference", match_, 1e-9),
                ("gap to the lowest minimum", c.gap, 1e-9),
                ("decrement", c.decrement, 1e-10),
            ] {
                assert!(
                    value <= bound,
                    "{} (left out {j:?}): {what} {value:e} > {bound:e} (Exact {}, lowest {})",
                    s.image,
                    c.exact,
                    c.lowest
                );
            }
            checked += 1;
        }
    }
    assert_eq!(checked, ROWS);
}
