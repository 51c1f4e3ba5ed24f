//! `Exact` on a stream of rows (`solver::exact`'s loop on lanes): Algorithm 1's start
//! eight rows at a time, then Newton's iterations, a lane whose row has finished taking
//! the group's next row.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::error::FitError;
use crate::landmarks::Landmarks;
use crate::model_data::{NP, Pose};
use crate::problem::Problem;
use crate::solver::{Damping, NEWTON_MU0, Outcome, PIVOT_FLOOR};

use super::bufs::{LaneBufs, Settings, Start, Tolerances};
use super::f8::{F8, LANES, Lanes, Mask, finite};
use super::hessian::{linearize, newton_matrix, pose_gradient, scaled_gradient2};
use super::linalg::{backward, cholesky, forward1};
use super::paper::{cameras, paper};
use super::problem::{LaneProblem, Poses, alpha_one, objective};
use super::shape::shape_step;

/// Per-lane state of `solver::newton`.
#[derive(Debug, Clone, Copy)]
struct NewtonState {
    pose: Pose,
    l: f64,
    damping: Damping,
    fresh: bool,
    iterations: usize,
    converged: bool,
    active: bool,
    /// Just loaded: the next shape step (shared with the other lanes' trials) evaluates
    /// the start pose, after which the lane is active.
    loading: bool,
    /// The start's objective was not finite (Algorithm 1's first iterate failing).
    failed: bool,
}

/// `solver::newton` on a stream of rows: lane l fits one row at a time, and a lane whose
/// row has finished (converged, out of iterations or of damping) hands it to `done` and
/// takes the next row from `next`, which loads the row's observations into the lane of
/// `lp`. A loaded lane's start pose is evaluated (α*, shape, objective, factor: what
/// Algorithm 1's last step left in the scalar buffers) by the next shape step, which the
/// other lanes' trials share, so a refill costs no extra shape step. Each lane's
/// arithmetic is the scalar `newton`'s on its row alone, whatever its mates do: the
/// shared linearisation recomputes bit for bit what the other lanes already hold, and the
/// 6 × 6 Newton solve and the stopping rules run per lane with the scalar code.
#[inline(always)]
#[allow(clippy::too_many_arguments, reason = "the stream's state, in and out")]
fn newton_stream<const M: usize, S: Lanes, N, D>(
    simd: S,
    p: &Problem,
    basis: &[f64],
    lp: &mut LaneProblem,
    b: &mut LaneBufs,
    tol: Tolerances,
    alpha: &mut Vec<f64>,
    next: &mut N,
    done: &mut D,
) where
    N: FnMut(&mut LaneProblem, usize) -> Option<Start>,
    D: FnMut(Start, Result<Outcome, FitError>, &[f64]),
{
    let idle = NewtonState {
        pose: Pose::from_camera(&cafm_camera::WeakPerspective::default()),
        l: 0.0,
        damping: Damping::new(NEWTON_MU0),
        fresh: false,
        iterations: 0,
        converged: false,
        active: false,
        loading: false,
        failed: false,
    };
    let mut st = [idle; LANES];
    // Each lane's pose gradient, its scaling and its Newton matrix, as of the lane's
    // last fresh linearisation (the 6 × 6 steps run on the lanes).
    let (mut gl, mut dl) = ([F8::default(); NP], [F8::default(); NP]);
    let mut hl = [F8::default(); NP * NP];
    let mut slot: [Option<Start>; LANES] = [None; LANES];
    let mut drained = false;
    loop {
        for s in st.iter_mut() {
            if s.iterations >= tol.max_iter {
                s.active = false;
            }
        }
        if st.iter().any(|s| s.active && s.fresh) {
            let poses: [Pose; LANES] = std::array::from_fn(|l| st[l].pose);
            let pose = Poses::new(&poses);
            linearize::<M, S>(simd, lp, b, &pose);
            let (g, d) = pose_gradient::<M, S>(simd, b);
            let bound = F8(std::array::from_fn(|l| {
                tol.grad_tol * tol.grad_tol * st[l].l
            }));
            let need: Mask = std::array::from_fn(|l| st[l].active && st[l].fresh);
            let sg = scaled_gradient2::<M, S>(simd, p, lp, b, &pose, &g, &d, bound, need);
            let mut want = false;
            for (l, s) in st.iter_mut().enumerate() {
                if !(s.active && s.fresh) {
                    continue;
                }
                for a in 0..NP {
                    dl[a].0[l] = d[a].0[l];
                    gl[a].0[l] = g[a].0[l];
                }
                if s.l <= 0.0 || sg.0[l] <= bound.0[l] {
                    s.converged = true;
                    s.active = false;
                } else {
                    want = true;
                }
            }
            if want {
                // Lanes that are not fresh compute garbage here (their factor may be a
                // rejected trial's), which they never read.
                let h = newton_matrix::<M, S>(simd, p, lp, b, &pose, &g);
                for (l, s) in st.iter_mut().enumerate() {
                    if s.active && s.fresh {
                        for (x, y) in hl.iter_mut().zip(&h) {
                            x.0[l] = y.0[l];
                        }
                        s.fresh = false;
                    }
                }
            }
        }
        // The 6 × 6 steps, on the lanes (idle lanes compute garbage nobody reads).
        let mut trial_poses: [Pose; LANES] = std::array::from_fn(|l| st[l].pose);
        let mut pred = [0.0; LANES];
        let mut tried = [false; LANES];
        let mu = F8(std::array::from_fn(|l| st[l].damping.mu));
        let (dp, q, ok) = newton_steps(simd, &hl, &gl, &dl, mu);
        for (l, s) in st.iter_mut().enumerate() {
            if !s.active {
                continue;
            }
            s.iterations += 1;
            if !ok[l] {
                continue;
            }
            let q = q.0[l];
            if s.l - (s.l + q) <= tol.rel_tol * s.l {
                s.converged = true;
                s.active = false;
            } else {
                trial_poses[l] = s.pose.step(&std::array::from_fn(|a| dp[a].0[l]));
                pred[l] = s.l + q;
                tried[l] = true;
            }
        }
        // Retire finished rows and refill their lanes here, just before the shape step, so
        // that it evaluates the new rows' starts: a row that ends in this linearisation
        // (by the Newton decrement or the gradient test, as a large share do) then costs its
        // lane no idle pass, and one that ended in the last shape step (or ran out of
        // iterations) idles through this linearisation only, as it must.
        for l in 0..LANES {
            if let Some(start) = slot[l]
                && !st[l].active
                && !st[l].loading
            {
                let s = &st[l];
                if s.failed {
                    done(start, Err(FitError::NotFinite), &[]);
                } else {
                    // α here, not in `done`: a closure is compiled out of line, as baseline
                    // code.
                    alpha_one(p, basis, b, l, alpha);
                    let o = Outcome {
                        pose: s.pose,
                        objective: s.l,
                        iterations: s.iterations,
                        converged: s.converged,
                    };
                    done(start, Ok(o), alpha);
                }
                slot[l] = None;
            }
            if slot[l].is_none() && !drained {
                match next(lp, l) {
                    Some(start) => {
                        slot[l] = Some(start);
                        st[l] = NewtonState {
                            pose: start.best.pose,
                            loading: true,
                            ..idle
                        };
                    }
                    None => drained = true,
                }
            }
        }
        if !st.iter().any(|s| s.active || s.loading) {
            // Every row retired, and `next` has no more.
            break;
        }
        for l in 0..LANES {
            if st[l].loading {
                trial_poses[l] = st[l].pose;
            }
        }
        let loading: Mask = std::array::from_fn(|l| st[l].loading);
        let swapped = tried.contains(&true) || loading.contains(&true);
        let lt = if swapped {
            std::mem::swap(&mut b.coef, &mut b.coeft);
            let tp = Poses::new(&trial_poses);
            shape_step::<M, S>(simd, p, lp, b, &tp);
            objective::<M, S>(simd, p, lp, &tp, &b.coef, &mut b.xt)
        } else {
            F8::default()
        };
        for (l, s) in st.iter_mut().enumerate() {
            if s.loading {
                s.loading = false;
                if !lt.0[l].is_finite() {
                    s.failed = true;
                    continue;
                }
                // The start evaluated: its coefficients stay, its shape is taken.
                for (x, t) in b.x.iter_mut().zip(&b.xt) {
                    for a in 0..3 {
                        x[a].0[l] = t[a].0[l];
                    }
                }
                s.l = lt.0[l];
                s.fresh = true;
                // The scalar loop's first test, for a limit of 0.
                s.active = tol.max_iter > 0;
                continue;
            }
            let accepted = tried[l] && lt.0[l] < s.l;
            if swapped && !accepted {
                // Rejected, or no trial in this lane: the coefficients at its pose come back.
                for (c, t) in b.coef.iter_mut().zip(&b.coeft) {
                    c.0[l] = t.0[l];
                }
            }
            if !s.active {
                continue;
            }
            if accepted {
                for (x, t) in b.x.iter_mut().zip(&b.xt) {
                    for a in 0..3 {
                        x[a].0[l] = t[a].0[l];
                    }
                }
                s.pose = trial_poses[l];
                let done = s.damping.accept(s.l, lt.0[l], pred[l], tol.rel_tol);
                s.l = lt.0[l];
                s.fresh = true;
                if done {
                    s.converged = true;
                    s.active = false;
                }
            } else if !s.damping.reject() {
                s.active = false;
            }
        }
    }
}

/// `solver::exact::newton_step` on the lanes: the damped 6 × 6 system's Cholesky and solves and the
/// model decrease `q`, each with the scalar code's operations in its order; the mask says
/// which lanes the scalar code would have given a step (a positive definite system and a
/// finite step).
#[inline(always)]
fn newton_steps<S: Lanes>(
    simd: S,
    h: &[F8; NP * NP],
    g: &[F8; NP],
    diag: &[F8; NP],
    mu: F8,
) -> ([F8; NP], F8, Mask) {
    let mut s = *h;
    let mut dp = [F8::default(); NP];
    for a in 0..NP {
        s[a * NP + a] += mu * diag[a] + F8::splat(PIVOT_FLOOR);
        dp[a] = -g[a];
    }
    let mut ok = cholesky(simd, &mut s, NP);
    forward1(simd, &s, NP, &mut dp);
    backward(simd, &s, NP, &mut dp);
    let fin = finite(&dp);
    for l in 0..LANES {
        ok[l] &= fin[l];
    }
    // 2gᵀδ + δᵀHδ with the undamped H (upper triangle).
    let mut q = F8::default();
    for a in 0..NP {
        let mut hd = F8::default();
        for c in 0..NP {
            let (lo, hi) = if a <= c { (a, c) } else { (c, a) };
            hd += h[lo * NP + hi] * dp[c];
        }
        q += dp[a] * (F8::splat(2.0) * g[a] + hd);
    }
    (dp, q, ok)
}

/// `Method::Exact` on every row of one mask group (`rows`, the solver's weights): Algorithm
/// 1's start eight rows at a time, then the Newton iterations on a stream of the rows it
/// did not fail, a finished lane taking the next row (iteration counts vary from row to row).
/// `emit(i, outcome, α)` receives row `i`'s result (α empty for errors), in no particular
/// order; each is what the scalar `fit_mode` returns for the row.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the kernel's arguments, plus the instruction set"
)]
pub(super) fn exact_group<S: Lanes, E>(
    simd: S,
    p: &Problem,
    basis: &[f64],
    rows: &[&Landmarks],
    lp: &mut LaneProblem,
    b: &mut LaneBufs,
    s: Settings,
    emit: &mut E,
) where
    E: FnMut(usize, Result<Outcome, FitError>, &[f64]),
{
    b.resize(p.n);
    b.queue.clear();
    for (c, chunk) in rows.chunks(LANES).enumerate() {
        // Short chunks repeat their first row in the idle lanes.
        let lane_rows: [&Landmarks; LANES] =
            std::array::from_fn(|l| chunk[if l < chunk.len() { l } else { 0 }]);
        lp.setup(p, lane_rows);
        if s.iterations == 1 {
            // One Algorithm 1 step (the default start): only its camera here, from the
            // mean shape; its shape step is the stream's evaluation of the start, which
            // also fails the row as `solver::paper` does if its objective is not finite.
            for (x, m) in b.x.iter_mut().zip(&p.m) {
                *x = [F8::splat(m[0]), F8::splat(m[1]), F8::splat(m[2])];
            }
            let mut poses = [Pose::from_camera(&cafm_camera::WeakPerspective::default()); LANES];
            let errs = cameras::<0, S>(simd, lp, b, &[true; LANES], &mut poses);
            for (l, e) in errs.into_iter().enumerate().take(chunk.len()) {
                let row = c * LANES + l;
                match e {
                    None => {
                        let best = Outcome {
                            pose: poses[l],
                            objective: f64::NAN,
                            iterations: 1,
                            converged: false,
                        };
                        b.queue.push(Start { row, best });
                    }
                    Some(e) => emit(row, Err(e), &[]),
                }
            }
            continue;
        }
        let out = paper::<0, S>(simd, p, lp, b, s.iterations, s.tol.rel_tol);
        for (l, o) in out.into_iter().enumerate().take(chunk.len()) {
            let row = c * LANES + l;
            match o {
                Ok((_, best)) => b.queue.push(Start { row, best }),
                Err(e) => emit(row, Err(e), &[]),
            }
        }
    }
    let mut queue = std::mem::take(&mut b.queue);
    let mut alpha = std::mem::take(&mut b.alpha1);
    let mut q = 0;
    let mut next = |lp: &mut LaneProblem, l: usize| {
        let start = *queue.get(q)?;
        q += 1;
        lp.set_lane(p, l, rows[start.row]);
        Some(start)
    };
    let mut done = |start: Start, o: Result<Outcome, FitError>, alpha: &[f64]| match o {
        Ok(o) => {
            let o = Outcome {
                iterations: o.iterations + start.best.iterations,
                ..o
            };
            emit(start.row, Ok(o), alpha);
        }
        Err(e) => emit(start.row, Err(e), &[]),
    };
    // The common landmark count compiled as a constant (see `fit_lanes`; no copy for 9
    // landmarks here: with one, the compiler vectorises the 13-landmark copy's backward
    // solve far worse).
    match p.n {
        13 => newton_stream::<13, S, _, _>(
            simd, p, basis, lp, b, s.tol, &mut alpha, &mut next, &mut done,
        ),
        _ => newton_stream::<0, S, _, _>(
            simd, p, basis, lp, b, s.tol, &mut alpha, &mut next, &mut done,
        ),
    }
    queue.clear();
    b.queue = queue;
    b.alpha1 = alpha;
}
