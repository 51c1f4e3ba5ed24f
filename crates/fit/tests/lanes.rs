//! The lane-batched path (`Fitter::fit_many`) against the single-row path, bit for bit:
//! every result (α, camera, residuals, objective, iterations, convergence, or the error)
//! of every row must be what `Fitter::fit_with` returns for that row alone, for both
//! methods and for every instruction set this CPU has (forced through the dispatcher).
//! The scalar path, itself the same with every set, is the oracle; `{:?}` of an f64 is its
//! shortest round-trip form, so equal strings mean equal bits (NaN aside, which no
//! successful fit contains). On a CPU with the baseline set alone there is nothing to
//! compare across sets: the tests say `skipping:` for that part and check the rest.

mod common;

use cafm_fit::{
    BatchWorkspace, FitError, FitOptions, FitResult, FitWorkspace, Fitter, InstructionSet,
    Landmarks, Loss, Method, OptionProblem,
};
use cafm_model::{LandmarkScheme, MorphableModel};
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn opts(method: Method) -> FitOptions {
    FitOptions {
        method,
        ..FitOptions::default()
    }
}

fn thirteen(k: usize) -> (MorphableModel, LandmarkScheme) {
    (
        synthetic_model(11 + k as u64, 400, k),
        random_scheme(5, 400, 13),
    )
}

/// `count` noisy observations of random shapes and cameras.
fn rows(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    count: usize,
    seed: u64,
) -> Vec<Landmarks> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let alpha = random_alpha(&mut rng, model.component_count(), CAFM_SPREAD);
            let cam = random_camera(&mut rng);
            observe(model, scheme, &alpha, &cam, 1.0, &mut rng)
        })
        .collect()
}

/// Every instruction set this CPU has, narrowest first; with the baseline alone, `test`
/// says on stderr that the comparison across sets is skipped.
fn instruction_sets(test: &str) -> Vec<InstructionSet> {
    let sets = InstructionSet::available();
    assert_eq!(sets[0], InstructionSet::Baseline);
    assert_eq!(*sets.last().unwrap(), InstructionSet::detect());
    if sets.len() == 1 {
        cafm_testdata::skip(
            test,
            "only the baseline instruction set on this CPU: no comparison across sets",
        );
    }
    sets
}

fn show(r: &Result<FitResult, FitError>) -> String {
    format!("{r:?}")
}

/// The single fits of `rows`, the same with every set of `sets` (the oracle).
fn single_fits(
    sets: &[InstructionSet],
    fitter: &Fitter,
    rows: &[Landmarks],
    o: &FitOptions,
) -> Vec<String> {
    let mut oracle: Option<Vec<String>> = None;
    for &isa in sets {
        let mut ws = FitWorkspace::with_instruction_set(isa).unwrap();
        assert_eq!(ws.instruction_set(), isa);
        let fits: Vec<String> = rows
            .iter()
            .map(|lm| {
                let mut out = FitResult::empty();
                show(&fitter.fit_into(lm, o, &mut ws, &mut out).map(|()| out))
            })
            .collect();
        if let Some(first) = &oracle {
            for (i, (a, b)) in first.iter().zip(&fits).enumerate() {
                assert_eq!(
                    a, b,
                    "single row {i}, {:?}, {isa} against the baseline",
                    o.method
                );
            }
        } else {
            oracle = Some(fits);
        }
    }
    let fits = oracle.expect("the baseline is always available");
    // And the default workspace (the widest set) agrees.
    for (lm, s) in rows.iter().zip(&fits) {
        assert_eq!(s, &show(&fitter.fit_with(lm, o)));
    }
    fits
}

/// Asserts that the batch results equal the single fits, row by row, for every set of
/// `sets`.
fn check(sets: &[InstructionSet], fitter: &Fitter, rows: &[Landmarks], o: &FitOptions) {
    let single = single_fits(sets, fitter, rows, o);
    for &isa in sets {
        let mut ws = BatchWorkspace::with_instruction_set(isa).expect("available");
        let mut out = Vec::new();
        // Twice through the same workspace and output: reuse must not leak state.
        for pass in 0..2 {
            fitter.fit_many_into(rows, o, &mut ws, &mut out);
            assert_eq!(out.len(), rows.len());
            for (i, (s, b)) in single.iter().zip(&out).enumerate() {
                assert_eq!(
                    s,
                    &show(b),
                    "row {i} of {}, {:?}, {}, pass {pass}",
                    rows.len(),
                    o.method,
                    ws.instruction_set()
                );
            }
        }
    }
}

#[test]
fn random_missing_landmarks_both_methods() {
    let sets = instruction_sets("random_missing_landmarks_both_methods");
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut lms = rows(&model, &scheme, 400, 3);
    // A few masks shared by many rows (so lanes fill up), and some rows with masks of
    // their own; random weights (0 included: a weight-0 point counts as missing).
    let shared: Vec<Vec<bool>> = (0..4)
        .map(|_| (0..13).map(|_| rng.random_bool(0.2)).collect())
        .collect();
    for lm in &mut lms {
        let missing: Vec<bool> = if rng.random_bool(0.8) {
            shared[rng.random_range(0..shared.len())].clone()
        } else {
            (0..13).map(|_| rng.random_bool(0.15)).collect()
        };
        for (j, m) in missing.into_iter().enumerate() {
            if m {
                lm.points[j] = None;
            }
        }
        if rng.random_bool(0.3) {
            for w in &mut lm.weights {
                *w = rng.random_range(0.5..2.0);
            }
        }
        if rng.random_bool(0.1) {
            lm.weights[rng.random_range(0..13)] = 0.0;
        }
    }
    for method in [Method::Paper, Method::Exact] {
        check(&sets, &fitter, &lms, &opts(method));
    }
}

#[test]
fn batch_sizes_around_the_lane_count() {
    let sets = instruction_sets("batch_sizes_around_the_lane_count");
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let all = rows(&model, &scheme, 1000, 8);
    for count in [0, 1, 7, 8, 9, 1000] {
        for method in [Method::Paper, Method::Exact] {
            check(&sets, &fitter, &all[..count], &opts(method));
        }
    }
}

/// `Exact` refills a lane with the group's next row when its row finishes: rows that stop
/// at the iteration limit (0, 1, 3 steps), converge or run out of damping at different
/// times still get the single path's bits, and so does every row after them in the lane.
#[test]
fn refilled_lanes_at_the_refinement_limits() {
    let sets = instruction_sets("refilled_lanes_at_the_refinement_limits");
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let lms = rows(&model, &scheme, 37, 5);
    for max in [0, 1, 3, 100] {
        let o = FitOptions {
            max_refinement_iterations: max,
            ..opts(Method::Exact)
        };
        check(&sets, &fitter, &lms, &o);
    }
}

/// `Exact` from one Algorithm 1 step (the default: the lanes compute only its camera and
/// leave its shape step to the Newton stream) and from several (the whole lane Algorithm 1
/// first).
#[test]
fn exact_from_one_or_several_algorithm_1_steps() {
    let sets = instruction_sets("exact_from_one_or_several_algorithm_1_steps");
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let lms = rows(&model, &scheme, 29, 6);
    for start in [1, 2, 5] {
        let o = FitOptions {
            start_iterations: start,
            ..opts(Method::Exact)
        };
        check(&sets, &fitter, &lms, &o);
    }
}

#[test]
fn a_failing_row_does_not_disturb_its_lane_mates() {
    let sets = instruction_sets("a_failing_row_does_not_disturb_its_lane_mates");
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut lms = rows(&model, &scheme, 16, 21);
    // All points equal: the affine camera of the first iteration is degenerate.
    lms[2] = Landmarks::new(vec![Some([100.0, 100.0]); 13]);
    // Collinear points: degenerate as well.
    lms[5] = Landmarks::new((0..13).map(|i| Some([i as f64, 2.0 * i as f64])).collect());
    // Invalid rows: the single-row path's typed errors.
    lms[9].points[0] = Some([f64::NAN, 1.0]);
    lms[11] = Landmarks::new(vec![None; 13]);
    // Coordinates near f64's limit: the objectives overflow (NotFinite, as row by row).
    for p in lms[13].points.iter_mut().flatten() {
        p[0] *= 1e160;
        p[1] *= 1e160;
    }
    for method in [Method::Paper, Method::Exact] {
        let o = opts(method);
        let out = fitter.fit_many(&lms, &o);
        assert!(
            matches!(out[13], Err(FitError::NotFinite)),
            "row 13: {:?}",
            out[13]
        );
        for i in [2, 5, 9, 11] {
            assert!(out[i].is_err(), "row {i}: {:?}", out[i]);
        }
        assert!(out[0].is_ok() && out[15].is_ok());
        check(&sets, &fitter, &lms, &o);
    }
}

/// The single path's other solvers (robust reweighting, the primal K × K system) give
/// the same bits with every instruction set too.
#[test]
fn robust_and_primal_single_fits_with_every_instruction_set() {
    let sets = instruction_sets("robust_and_primal_single_fits_with_every_instruction_set");
    let (model, scheme) = thirteen(49);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let lms = rows(&model, &scheme, 12, 8);
    for loss in [
        Loss::Huber { scale: 3.0 },
        Loss::Cauchy { scale: 3.0 },
        Loss::GemanMcClure { scale: 5.0 },
    ] {
        let o = FitOptions {
            loss,
            ..opts(Method::Exact)
        };
        single_fits(&sets, &fitter, &lms, &o);
    }
    let (model, scheme) = thirteen(10);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let lms = rows(&model, &scheme, 12, 9);
    for method in [Method::Paper, Method::Exact] {
        single_fits(&sets, &fitter, &lms, &opts(method));
    }
}

#[test]
fn primal_rows_and_bad_options_take_the_single_path() {
    let sets = instruction_sets("primal_rows_and_bad_options_take_the_single_path");
    // K = 10 < 2·13: the primal solve, fitted row by row inside the batch.
    let (model, scheme) = thirteen(10);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let lms = rows(&model, &scheme, 20, 4);
    check(&sets, &fitter, &lms, &opts(Method::Exact));
    let bad = FitOptions {
        iterations: 0,
        ..FitOptions::default()
    };
    let out = fitter.fit_many(&lms, &bad);
    assert!(out.iter().all(|r| matches!(
        r,
        Err(FitError::Options {
            problem: OptionProblem::Iterations
        })
    )));
}

#[test]
fn released_model_rows() {
    let Some(model) = real_model("released_model_rows") else {
        return;
    };
    let sets = instruction_sets("released_model_rows");
    // Both schemes' full rows take the kernels compiled for their landmark count (13, 9);
    // the rows missing a point take the ones for any count.
    for name in ["cafm13", "cat9"] {
        let scheme = model.scheme(name).unwrap().clone();
        let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
        let mut lms = rows(&model, &scheme, 200, 17);
        for lm in lms.iter_mut().skip(3).step_by(5) {
            lm.points[7] = None;
        }
        for method in [Method::Paper, Method::Exact] {
            check(&sets, &fitter, &lms, &opts(method));
        }
    }
}

/// A Cauchy (or Geman–McClure) batch runs every row's leave-one-out fits through the
/// lanes (issue 28) and
/// gives the single path's bits: rows with moved points, missing landmarks, zero and
/// unequal weights, a row too short for leave-one-out starts, an invalid row, and
/// (K = 10) rows whose leave-one-out fits are primal, which compute them one by one.
#[test]
fn cauchy_batches_its_leave_one_out_fits() {
    let sets = instruction_sets("cauchy_batches_its_leave_one_out_fits");
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for (k, loss) in [
        (49, Loss::Cauchy { scale: 3.0 }),
        (10, Loss::Cauchy { scale: 3.0 }),
        (49, Loss::GemanMcClure { scale: 5.0 }),
    ] {
        let o = FitOptions {
            loss,
            ..opts(Method::Exact)
        };
        let (model, scheme) = thirteen(k);
        let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
        let mut lms = rows(&model, &scheme, 24, 42);
        for (r, lm) in lms.iter_mut().enumerate() {
            if r % 3 == 0 {
                let j = rng.random_range(0..13);
                if let Some(p) = lm.points[j].as_mut() {
                    p[0] += 60.0;
                }
            }
            if r % 4 == 1 {
                lm.points[r % 13] = None;
            }
            if r % 5 == 2 {
                lm.weights[(r + 3) % 13] = 0.0;
                lm.weights[(r + 5) % 13] = 1.7;
            }
        }
        // Four points: the leave-one-out fits would have three, too few for Algorithm 1.
        for j in 4..13 {
            lms[7].points[j] = None;
        }
        lms[9].points[2] = Some([f64::NAN, 1.0]);
        check(&sets, &fitter, &lms, &o);
    }
}
