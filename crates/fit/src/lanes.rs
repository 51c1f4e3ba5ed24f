//! Eight fits side by side: the dual (2n ≤ K) path of both minimisers on eight problems
//! that share one landmark mask, one problem per SIMD lane (structure of arrays: element
//! (i, j) of the eight matrices is one [`F8`](f8::F8)).
//!
//! Every function below is the lane form of the scalar one of the same name in
//! [`crate::solver`], [`crate::problem`] or [`crate::linalg`]: the same IEEE operations in
//! the same order per lane (no fused multiply-add: Rust never contracts `a·b + c`), so each
//! lane's result is bit-identical to the scalar fit of its row, whatever the instruction
//! set. The affine camera of Algorithm 1 step (a) is laned on its common path (`affine`;
//! its rare branches run the scalar code for that lane); the steps that are not
//! data-parallel (`exp` of the pose update, the 6 × 6 Newton solve, the accept/reject and
//! stopping rules of `Exact`) run per lane with the scalar code itself. Damping,
//! acceptance and convergence are per lane; in `Exact` a lane whose row has finished takes
//! the group's next row ([`exact_group`]), in `Paper` (a fixed iteration count) the lanes
//! finish together.
//!
//! The submodules, leaves first: `f8` (the lane type and the vector operations the hot
//! loops are written in), `linalg` (the dense kernels), `bufs` (a batch's settings and
//! scratch), `problem` (its rows, cameras and evaluations), `affine` (step (a)), `shape`
//! (step (b)), `paper` (Algorithm 1), `hessian` (`Exact`'s Newton system) and `exact`
//! (the Newton stream). This module holds the two entry points, [`fit_lanes`] and
//! [`exact_group`], each compiled once per instruction set ([`crate::dispatch`]).
//!
//! Everything below them is `#[inline(always)]`, so that it is compiled inside the
//! dispatched copy with that instruction set's features (a function that is not would be
//! compiled once, for the baseline). The kernels that take a `const N` are compiled for
//! 13 landmarks (cafm13 with every point present, the usual dataset row; `Paper` also for
//! 9, cat9), where every loop bound is a constant, and for any count (`N = 0`); the
//! operations are the same, only the bookkeeping differs. The hot loops take the
//! dispatched set's token (`f8::Lanes`) and are written on its vectors, which LLVM's
//! vectorisers leave as they are (F8 loops left to them were re-vectorised across
//! iterations or lanes, differently from one build to the next).

mod affine;
mod bufs;
mod exact;
mod f8;
mod hessian;
mod linalg;
mod paper;
mod problem;
mod shape;

pub(crate) use bufs::{LaneBufs, Settings, Tolerances};
pub(crate) use f8::LANES;
pub(crate) use problem::LaneProblem;

use crate::dispatch::{self, InstructionSet};
use crate::error::FitError;
use crate::landmarks::Landmarks;
use crate::problem::Problem;
use crate::solver::Outcome;

/// One batch's arguments, for `pulp`'s dispatch.
struct Kernel<'a> {
    p: &'a Problem,
    basis: &'a [f64],
    lp: &'a LaneProblem,
    b: &'a mut LaneBufs,
    s: Settings,
}

impl pulp::WithSimd for Kernel<'_> {
    type Output = [Result<Outcome, FitError>; LANES];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        paper::fit_lanes(simd, self.p, self.basis, self.lp, self.b, self.s)
    }
}

/// [`paper::fit_lanes`] compiled for `isa` (the baseline copy if the CPU lacks it).
pub(crate) fn fit_lanes(
    isa: InstructionSet,
    p: &Problem,
    basis: &[f64],
    lp: &LaneProblem,
    b: &mut LaneBufs,
    s: Settings,
) -> [Result<Outcome, FitError>; LANES] {
    dispatch::vectorize(isa, Kernel { p, basis, lp, b, s }, baseline)
}

/// The baseline copy, kept out of line so that it is one function like the others.
#[inline(never)]
fn baseline(k: Kernel<'_>) -> [Result<Outcome, FitError>; LANES] {
    paper::fit_lanes(f8::Plain, k.p, k.basis, k.lp, k.b, k.s)
}

/// One mask group's `Exact` fits, for `pulp`'s dispatch.
struct ExactKernel<'a, E> {
    p: &'a Problem,
    basis: &'a [f64],
    rows: &'a [&'a Landmarks],
    lp: &'a mut LaneProblem,
    b: &'a mut LaneBufs,
    s: Settings,
    emit: &'a mut E,
}

impl<E: FnMut(usize, Result<Outcome, FitError>, &[f64])> pulp::WithSimd for ExactKernel<'_, E> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        exact::exact_group(
            simd, self.p, self.basis, self.rows, self.lp, self.b, self.s, self.emit,
        )
    }
}

/// [`exact::exact_group`] compiled for `isa` (the baseline copy if the CPU lacks it).
#[allow(
    clippy::too_many_arguments,
    reason = "the kernel's arguments, plus the set"
)]
pub(crate) fn exact_group<E: FnMut(usize, Result<Outcome, FitError>, &[f64])>(
    isa: InstructionSet,
    p: &Problem,
    basis: &[f64],
    rows: &[&Landmarks],
    lp: &mut LaneProblem,
    b: &mut LaneBufs,
    s: Settings,
    emit: &mut E,
) {
    let k = ExactKernel {
        p,
        basis,
        rows,
        lp,
        b,
        s,
        emit,
    };
    dispatch::vectorize(isa, k, exact_baseline)
}

/// The baseline copy of [`exact_group`].
#[inline(never)]
fn exact_baseline<E: FnMut(usize, Result<Outcome, FitError>, &[f64])>(k: ExactKernel<'_, E>) {
    exact::exact_group(f8::Plain, k.p, k.basis, k.rows, k.lp, k.b, k.s, k.emit)
}
