//! Algorithm 1 on eight lanes (`solver::paper`'s loop): step (a)'s cameras, step (b)'s
//! shape, the best and last iterate per lane, and the batch's `Method::Paper` fit.

use crate::error::FitError;
use crate::model_data::Pose;
use crate::problem::{Problem, dim};
use crate::solver::Outcome;

use super::bufs::{LaneBufs, Settings};
use super::f8::{F8, LANES, Lanes};
use super::problem::{LaneProblem, Poses, alpha, basis_alpha, objective};
use super::shape::shape_step;

/// Step (a) of `solver::paper` on the lanes `active`: the affine camera of the shapes in
/// `b.x` into `poses`, laned (the lanes it leaves to the scalar code run it); a lane
/// whose camera fails gets its error instead.
#[inline(always)]
pub(super) fn cameras<const N: usize, S: Lanes>(
    simd: S,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    active: &[bool; LANES],
    poses: &mut [Pose; LANES],
) -> [Option<FitError>; LANES] {
    let n = dim::<N>(lp.n);
    let cams = super::affine::weak_perspective(simd, &b.x[..n], &lp.u[..n], &lp.w[..n]);
    let mut err: [Option<FitError>; LANES] = Default::default();
    for l in (0..LANES).filter(|&l| active[l]) {
        let cam = match cams[l] {
            Some(cam) => Ok(cam),
            None => {
                for (xs, x) in b.xs.iter_mut().zip(&b.x) {
                    *xs = [x[0].0[l], x[1].0[l], x[2].0[l]];
                }
                super::affine::scalar(&b.xs, &lp.ul[l], &lp.wl[l])
            }
        };
        match cam {
            Ok(cam) => poses[l] = Pose::from_camera(&cam),
            Err(e) => err[l] = Some(e.into()),
        }
    }
    err
}

/// One lane's outcome of Algorithm 1: (last, best) as `solver::paper` returns them.
type PaperOutcome = Result<(Outcome, Outcome), FitError>;

/// `solver::paper` on eight lanes: (last, best) per lane, the last iterate's coefficients
/// in `b.coef` (Exact starts from the best pose alone, so the best coefficients are not
/// kept).
#[inline(always)]
pub(super) fn paper<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    iterations: usize,
    rel_tol: f64,
) -> [PaperOutcome; LANES] {
    b.coef.fill(F8::default());
    for (x, m) in b.x.iter_mut().zip(&p.m) {
        *x = [F8::splat(m[0]), F8::splat(m[1]), F8::splat(m[2])];
    }
    let mut best: [Option<Outcome>; LANES] = [None; LANES];
    let mut last: [Option<Outcome>; LANES] = [None; LANES];
    let mut err: [Option<FitError>; LANES] = Default::default();
    let mut active = [true; LANES];
    let mut prev = [f64::INFINITY; LANES];
    let mut poses = [Pose::from_camera(&cafm_camera::WeakPerspective::default()); LANES];
    for it in 1..=iterations {
        // (a) the affine camera.
        for (l, e) in cameras::<N, S>(simd, lp, b, &active, &mut poses)
            .into_iter()
            .enumerate()
        {
            if let Some(e) = e {
                if last[l].is_none() {
                    err[l] = Some(e);
                }
                active[l] = false;
            }
        }
        if !active.contains(&true) {
            break;
        }
        // (b) all lanes; an inactive lane keeps its coefficients.
        let pose = Poses::new(&poses);
        b.coeft.copy_from_slice(&b.coef);
        shape_step::<N, S>(simd, p, lp, b, &pose);
        let l8 = objective::<N, S>(simd, p, lp, &pose, &b.coef, &mut b.x);
        for l in 0..LANES {
            if !active[l] {
                for (c, t) in b.coef.iter_mut().zip(&b.coeft) {
                    c.0[l] = t.0[l];
                }
                continue;
            }
            let lv = l8.0[l];
            if !lv.is_finite() {
                for (c, t) in b.coef.iter_mut().zip(&b.coeft) {
                    c.0[l] = t.0[l];
                }
                if last[l].is_none() {
                    err[l] = Some(FitError::NotFinite);
                }
                active[l] = false;
                continue;
            }
            let out = Outcome {
                pose: poses[l],
                objective: lv,
                iterations: it,
                converged: (prev[l] - lv).abs() <= rel_tol * lv,
            };
            prev[l] = lv;
            if best[l].is_none_or(|bo| lv < bo.objective) {
                best[l] = Some(out);
            }
            last[l] = Some(out);
        }
    }
    std::array::from_fn(|l| match (err[l].take(), last[l], best[l]) {
        (Some(e), _, _) => Err(e),
        (None, Some(la), Some(bo)) => Ok((la, bo)),
        _ => Err(FitError::NotFinite),
    })
}

/// Fits the eight lanes of `lp` with Algorithm 1 (mask and shared data in `p`, dual
/// mode; `basis` the model's 3N × K basis): per lane the outcome the scalar `fit_mode`
/// reaches for `Method::Paper`, α in `b.alpha`.
#[inline(always)]
pub(super) fn fit_lanes<S: Lanes>(
    simd: S,
    p: &Problem,
    basis: &[f64],
    lp: &LaneProblem,
    b: &mut LaneBufs,
    s: Settings,
) -> [Result<Outcome, FitError>; LANES] {
    b.resize(p.n);
    // The common landmark counts compiled as constants.
    let paper_out = match p.n {
        13 => paper::<13, S>(simd, p, lp, b, s.iterations, s.tol.rel_tol),
        9 => paper::<9, S>(simd, p, lp, b, s.iterations, s.tol.rel_tol),
        _ => paper::<0, S>(simd, p, lp, b, s.iterations, s.tol.rel_tol),
    };
    alpha(simd, p, basis, b);
    basis_alpha(simd, basis, p.k, b);
    paper_out.map(|r| r.map(|(last, _)| last))
}
