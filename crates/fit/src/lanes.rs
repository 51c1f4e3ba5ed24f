//! Eight fits side by side: the dual (2n ≤ K) path of both minimisers on eight problems
//! that share one landmark mask, one problem per SIMD lane (structure of arrays: element
//! (i, j) of the eight matrices is one [`F8`]).
//!
//! Every function here is the lane form of the scalar one of the same name in
//! `solver.rs`/`problem.rs`/`linalg.rs`: the same IEEE operations in the same order per
//! lane (no fused multiply-add: Rust never contracts `a·b + c`), so each lane's result is
//! bit-identical to the scalar fit of its row, whatever the instruction set. The affine
//! camera of Algorithm 1 step (a) is laned on its common path (`lane_affine.rs`; its rare
//! branches run the scalar code for that lane); the steps that are not data-parallel
//! (`exp` of the pose update, the 6 × 6 Newton solve, the accept/reject and stopping
//! rules of `Exact`) run per lane with the scalar code itself. Damping, acceptance and
//! convergence are per lane; in `Exact` a lane whose row has finished takes the group's
//! next row ([`exact_group`]), in `Paper` (a fixed iteration count) the lanes finish
//! together.
//!
//! Everything is `#[inline(always)]` so that it is compiled inside the dispatched entry
//! point ([`crate::isa`]) with that instruction set's features. The kernels that take a
//! `const N` are compiled for 13 landmarks (cafm13 with every point present, the usual
//! dataset row; `Paper` also for 9, cat9), where every loop bound is a constant, and for
//! any count (`N = 0`);
//! the operations are the same, only the bookkeeping differs (Paper 148k → 133k
//! instructions per row). The hot loops take the dispatched set's token ([`Lanes`]) and
//! are written on its vectors: LLVM's vectorisers had re-vectorised some F8 loops across
//! iterations or lanes, from one build to the next (Paper 133k → 116k; 97.6k with the
//! kernels fused and zipped since).

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use pulp::Simd;

use crate::model_data::Pose;
use crate::problem::{Problem, dim};
use crate::solver::{Damping, NC, NEWTON_MU0, Outcome, PIVOT_FLOOR};
use crate::{FitError, Landmarks};

/// Problems per batch: one AVX-512 register, two AVX2 or four SSE2/NEON registers.
pub(crate) const LANES: usize = 8;
/// Pose parameters: ω (3), log f, t (2).
const NP: usize = 6;

/// One f64 per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct F8(pub [f64; LANES]);

macro_rules! lane_op {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                let mut r = [0.0; LANES];
                for l in 0..LANES {
                    r[l] = self.0[l] $op o.0[l];
                }
                F8(r)
            }
        }
        impl $atr for F8 {
            #[inline(always)]
            fn $af(&mut self, o: F8) {
                *self = *self $op o;
            }
        }
    };
}
lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);

impl Div for F8 {
    type Output = F8;
    #[inline(always)]
    fn div(self, o: F8) -> F8 {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = self.0[l] / o.0[l];
        }
        F8(r)
    }
}

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = -self.0[l];
        }
        F8(r)
    }
}

/// A lane mask.
pub(crate) type Mask = [bool; LANES];

impl F8 {
    /// The same value in every lane.
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        F8([v; LANES])
    }

    /// Per lane `√v`.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = self.0[l].sqrt();
        }
        F8(r)
    }

    /// Per lane `f64::min` (the scalar code's operation, also for signed zeros).
    #[inline(always)]
    pub fn min(self, o: F8) -> Self {
        let mut r = self;
        for l in 0..LANES {
            r.0[l] = r.0[l].min(o.0[l]);
        }
        r
    }

    /// Per lane `f64::max`.
    #[inline(always)]
    pub fn max(self, o: F8) -> Self {
        let mut r = self;
        for l in 0..LANES {
            r.0[l] = r.0[l].max(o.0[l]);
        }
        r
    }

    /// Per lane `|v|`.
    #[inline(always)]
    pub fn abs(self) -> Self {
        let mut r = self;
        for l in 0..LANES {
            r.0[l] = r.0[l].abs();
        }
        r
    }

    /// Per lane `v > o` (false for NaN).
    #[inline(always)]
    pub fn gt(self, o: F8) -> Mask {
        let mut m = [false; LANES];
        for l in 0..LANES {
            m[l] = self.0[l] > o.0[l];
        }
        m
    }

    /// Per lane: `if m { a } else { b }`.
    #[inline(always)]
    fn select(m: Mask, a: F8, b: F8) -> F8 {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = if m[l] { a.0[l] } else { b.0[l] };
        }
        F8(r)
    }
}

/// The vector operations the hot lane loops are written in: an F8 as the dispatched
/// instruction set's vectors (two AVX2 registers: [`pulp::Simd`]'s `f64s`), or as itself
/// with its operators in the baseline copy ([`Plain`], which the compiler vectorises for
/// the target's baseline as it always did). A loop of vector operations is left alone by
/// LLVM's vectorisers, which otherwise re-vectorised some F8 loops across iterations or
/// lanes (shuffles and spills), depending on what else was inlined beside them.
pub(crate) trait Lanes: Copy {
    /// One vector.
    type V: Copy;
    /// `x` as vectors.
    fn v(x: &F8) -> &[Self::V];
    /// `x` as vectors, mutable.
    fn v_mut(x: &mut F8) -> &mut [Self::V];
    /// `a + b`.
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a − b`.
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a · b`.
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    /// `x` in every lane.
    fn splat(self, x: f64) -> Self::V;
    /// `√a`.
    fn sqrt(self, a: Self::V) -> Self::V;
    /// Per lane `bad` where `0 < d < ∞`, else 1 (NaN included): [`cholesky`]'s pivot test.
    fn flag_bad_pivot(self, d: Self::V, bad: Self::V) -> Self::V;
    /// The smaller of `a` and `b`; where one is NaN, or both are zeros, either of them
    /// (the instruction's rule, not `f64::min`'s: callers discard such lanes).
    fn min(self, a: Self::V, b: Self::V) -> Self::V;
    /// The larger of `a` and `b`, with [`Lanes::min`]'s rule.
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
}

impl<S: Simd> Lanes for S {
    type V = S::f64s;
    #[inline(always)]
    fn v(x: &F8) -> &[S::f64s] {
        S::as_simd_f64s(&x.0).0
    }
    #[inline(always)]
    fn v_mut(x: &mut F8) -> &mut [S::f64s] {
        S::as_mut_simd_f64s(&mut x.0).0
    }
    #[inline(always)]
    fn add(self, a: S::f64s, b: S::f64s) -> S::f64s {
        self.add_f64s(a, b)
    }
    #[inline(always)]
    fn sub(self, a: S::f64s, b: S::f64s) -> S::f64s {
        self.sub_f64s(a, b)
    }
    #[inline(always)]
    fn mul(self, a: S::f64s, b: S::f64s) -> S::f64s {
        self.mul_f64s(a, b)
    }
    #[inline(always)]
    fn splat(self, x: f64) -> S::f64s {
        self.splat_f64s(x)
    }
    #[inline(always)]
    fn sqrt(self, a: S::f64s) -> S::f64s {
        self.sqrt_f64s(a)
    }
    #[inline(always)]
    fn flag_bad_pivot(self, d: S::f64s, bad: S::f64s) -> S::f64s {
        let ok = self.and_m64s(
            self.greater_than_f64s(d, self.splat_f64s(0.0)),
            self.less_than_f64s(d, self.splat_f64s(f64::INFINITY)),
        );
        self.select_f64s(ok, bad, self.splat_f64s(1.0))
    }
    #[inline(always)]
    fn min(self, a: S::f64s, b: S::f64s) -> S::f64s {
        self.min_f64s(a, b)
    }
    #[inline(always)]
    fn max(self, a: S::f64s, b: S::f64s) -> S::f64s {
        self.max_f64s(a, b)
    }
}

/// [`Lanes`] of the baseline copy: whole F8s.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plain;

impl Lanes for Plain {
    type V = F8;
    #[inline(always)]
    fn v(x: &F8) -> &[F8] {
        std::slice::from_ref(x)
    }
    #[inline(always)]
    fn v_mut(x: &mut F8) -> &mut [F8] {
        std::slice::from_mut(x)
    }
    #[inline(always)]
    fn add(self, a: F8, b: F8) -> F8 {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: F8, b: F8) -> F8 {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: F8, b: F8) -> F8 {
        a * b
    }
    #[inline(always)]
    fn splat(self, x: f64) -> F8 {
        F8::splat(x)
    }
    #[inline(always)]
    fn sqrt(self, a: F8) -> F8 {
        a.sqrt()
    }
    #[inline(always)]
    fn flag_bad_pivot(self, d: F8, bad: F8) -> F8 {
        F8(std::array::from_fn(|l| {
            let v = d.0[l];
            if v > 0.0 && v < f64::INFINITY {
                bad.0[l]
            } else {
                1.0
            }
        }))
    }
    #[inline(always)]
    fn min(self, a: F8, b: F8) -> F8 {
        a.min(b)
    }
    #[inline(always)]
    fn max(self, a: F8, b: F8) -> F8 {
        a.max(b)
    }
}

/// [`crate::linalg::sym_matvec`] per lane: every entry summed in the same column order
/// (from G's rows, equal to its columns; the same `CROSS` terms left out), `B` rows at a
/// time for independent chains.
#[inline(always)]
fn sym_matvec<const J: usize, const B: usize, const CROSS: bool, S: Lanes>(
    simd: S,
    g: &[f64],
    n: usize,
    v: &[F8],
    mut emit: impl FnMut(usize, usize, F8),
) {
    if n < B {
        return sym_matvec::<J, 1, CROSS, S>(simd, g, n, v, emit);
    }
    let mut r0 = 0;
    while r0 < n {
        // As in the scalar kernel, the last block ends at n.
        let start = r0.min(n - B);
        let mut acc = [[F8::default(); B]; J];
        let vs: [&[F8]; J] = std::array::from_fn(|j| &v[j * n..][..n]);
        // acc[q] += G[row q][col]·v[col], the B entries `g` of one column.
        #[inline(always)]
        fn axpy<const B: usize, S: Lanes>(simd: S, acc: &mut [F8; B], g: [f64; B], v: &F8) {
            let vv = S::v(v);
            for (x, g) in acc.iter_mut().zip(g) {
                let (xv, gs) = (S::v_mut(x), simd.splat(g));
                for h in 0..xv.len() {
                    xv[h] = simd.add(xv[h], simd.mul(gs, vv[h]));
                }
            }
        }
        // G's columns are read from its rows (one slice per column and block; indexing
        // the block's B rows per column paid a bounds check for each).
        if CROSS && J == 3 && n.is_multiple_of(3) {
            // As in the scalar kernel: column 3i + a feeds the two vectors j ≠ a.
            let (mut a0, mut a1, mut a2) =
                ([F8::default(); B], [F8::default(); B], [F8::default(); B]);
            let (v0, v1, v2) = (
                vs[0].as_chunks::<3>().0,
                vs[1 % J].as_chunks::<3>().0,
                vs[2 % J].as_chunks::<3>().0,
            );
            // Rows 3t.. of G, three at a time: their entries start.. are the block rows'
            // columns 3t + a (G is exactly symmetric).
            // (Zipped: no index checked per row triple.)
            let rows = g.chunks_exact(3 * n).zip(v0).zip(v1).zip(v2);
            for (((g3, x0), x1), x2) in rows {
                let col = |a: usize| -> [f64; B] {
                    g3[a * n + start..][..B].try_into().expect("B entries")
                };
                let (c0, c1, c2) = (col(0), col(1), col(2));
                axpy(simd, &mut a1, c0, &x1[0]);
                axpy(simd, &mut a2, c0, &x2[0]);
                axpy(simd, &mut a0, c1, &x0[1]);
                axpy(simd, &mut a2, c1, &x2[1]);
                axpy(simd, &mut a0, c2, &x0[2]);
                axpy(simd, &mut a1, c2, &x1[2]);
            }
            acc[0] = a0;
            acc[1 % J] = a1;
            acc[2 % J] = a2;
        } else if J == 1 && !CROSS {
            // The common case, its column loop zipped (no index to check per column).
            let a = &mut acc[0];
            for (grow, vc) in g.chunks_exact(n).zip(vs[0]) {
                let gc: [f64; B] = grow[start..][..B].try_into().expect("B entries");
                axpy(simd, a, gc, vc);
            }
        } else {
            // Column col of the block's rows is row col's entries start.., contiguous
            // (G is exactly symmetric): one slice per column instead of B indexings.
            for (col, grow) in g.chunks_exact(n).take(n).enumerate() {
                let gc: [f64; B] = grow[start..][..B].try_into().expect("B entries");
                for (j, (a, vj)) in acc.iter_mut().zip(&vs).enumerate() {
                    if !(CROSS && j == col % 3) {
                        axpy(simd, a, gc, &vj[col]);
                    }
                }
            }
        }
        for (j, a) in acc.iter().enumerate() {
            for (q, &x) in a.iter().enumerate().skip(r0 - start) {
                emit(j, start + q, x);
            }
        }
        r0 = start + B;
    }
}

/// [`crate::linalg::dot`] of two lane vectors.
#[inline(always)]
fn dot_l<S: Lanes>(simd: S, a: &[F8], b: &[F8]) -> F8 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [F8::default(); 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for j in 0..4 {
            let (sv, xv, yv) = (S::v_mut(&mut acc[j]), S::v(&x[j]), S::v(&y[j]));
            for h in 0..sv.len() {
                sv[h] = simd.add(sv[h], simd.mul(xv[h], yv[h]));
            }
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += *x * *y;
    }
    s
}

/// [`crate::linalg::cholesky`], blocked the same way (pivots in fours, each trailing
/// element updated by the block's four pivots in one pass: `(((x − a·u) − b·v) − …)`, the
/// same operations in the same order as four single updates), so that a trailing element
/// is loaded and stored once per four updates. The mask says which lanes were positive
/// definite (a failed lane goes on computing garbage that is then discarded).
#[inline(always)]
fn cholesky<S: Lanes>(simd: S, a: &mut [F8], n: usize) -> Mask {
    // 0 while every pivot of the lane was positive and finite (a select per pivot in
    // vector registers instead of eight boolean updates).
    let mut bad = F8::default();
    let mut k = 0;
    while k < n {
        let bs = (n - k).min(4);
        let (head, tail) = a.split_at_mut((k + bs) * n);
        let block = &mut head[k * n..];
        // The block's own rows, one pivot at a time.
        for p in 0..bs {
            let (done, rest) = block.split_at_mut((p + 1) * n);
            let row_p = &mut done[p * n..];
            let kp = k + p;
            let d = row_p[kp];
            let (bv, dv) = (S::v_mut(&mut bad), S::v(&d));
            for h in 0..bv.len() {
                bv[h] = simd.flag_bad_pivot(dv[h], bv[h]);
            }
            let inv = F8::splat(1.0) / d.sqrt();
            row_p[kp] = inv;
            // Only the diagonal block here; the columns right of it follow in one sweep.
            let end = k + bs;
            for v in &mut row_p[kp + 1..end] {
                *v *= inv;
            }
            for (q, row_q) in rest.chunks_exact_mut(n).enumerate() {
                let j = kp + 1 + q;
                let u = row_p[j];
                for (x, v) in row_q[j..end].iter_mut().zip(&row_p[j..end]) {
                    *x -= u * *v;
                }
            }
        }
        let rows = tail.chunks_exact_mut(n);
        // (A block of fewer than four is the last one: nothing lies right of it.)
        if bs == 4 {
            let (r0, r) = block.split_at_mut(n);
            let (r1, r) = r.split_at_mut(n);
            let (r2, r3) = r.split_at_mut(n);
            // The block's rows right of the diagonal block, a column at a time: each entry
            // gets the row-at-a-time loop's operations in its order (the updates by the
            // block's earlier pivot rows, then the scaling), with the four entries in
            // registers instead of ten passes that load and store them.
            let (i0, i1, i2, i3) = (r0[k], r1[k + 1], r2[k + 2], r3[k + 3]);
            let (m01, m02, m03) = (r0[k + 1], r0[k + 2], r0[k + 3]);
            let (m12, m13, m23) = (r1[k + 2], r1[k + 3], r2[k + 3]);
            let (i0, i1, i2, i3) = (S::v(&i0), S::v(&i1), S::v(&i2), S::v(&i3));
            let (m01, m02, m03) = (S::v(&m01), S::v(&m02), S::v(&m03));
            let (m12, m13, m23) = (S::v(&m12), S::v(&m13), S::v(&m23));
            let (sub, mul) = (|a, b| simd.sub(a, b), |a, b| simd.mul(a, b));
            let m = n - k - 4;
            let (x0, x1, x2, x3) = (
                &mut r0[k + 4..][..m],
                &mut r1[k + 4..][..m],
                &mut r2[k + 4..][..m],
                &mut r3[k + 4..][..m],
            );
            for c in 0..m {
                let (c0, c1, c2, c3) = (
                    S::v_mut(&mut x0[c]),
                    S::v_mut(&mut x1[c]),
                    S::v_mut(&mut x2[c]),
                    S::v_mut(&mut x3[c]),
                );
                for h in 0..c0.len() {
                    let y0 = mul(c0[h], i0[h]);
                    let y1 = mul(sub(c1[h], mul(m01[h], y0)), i1[h]);
                    let y2 = mul(sub(sub(c2[h], mul(m02[h], y0)), mul(m12[h], y1)), i2[h]);
                    let t3 = sub(sub(c3[h], mul(m03[h], y0)), mul(m13[h], y1));
                    c3[h] = mul(sub(t3, mul(m23[h], y2)), i3[h]);
                    (c0[h], c1[h], c2[h]) = (y0, y1, y2);
                }
            }
            let (r0, r1, r2, r3) = (&*r0, &*r1, &*r2, &*r3);
            // The trailing rows in pairs (i, i + 1), one vector of the lanes at a time with
            // both rows' four multipliers in registers: a column's four pivot-row entries
            // are loaded once for two rows (loads, not arithmetic, bounded this loop).
            // Each entry gets the same four updates in the same order as alone.
            let halves = S::v(&r0[k]).len();
            let trailing = &mut tail[..(n - k - 4) * n];
            let mut pairs = trailing.chunks_exact_mut(2 * n);
            let mut i = k + 4;
            for pair in &mut pairs {
                let (ri, rj) = pair.split_at_mut(n);
                let m = n - i - 1;
                let (di, xi) = ri[i..].split_at_mut(1);
                let (xi, xj) = (&mut xi[..m], &mut rj[i + 1..][..m]);
                let (u0, u1, u2, u3) = (
                    &r0[i + 1..][..m],
                    &r1[i + 1..][..m],
                    &r2[i + 1..][..m],
                    &r3[i + 1..][..m],
                );
                let (a0, a1, a2, a3) = (S::v(&r0[i]), S::v(&r1[i]), S::v(&r2[i]), S::v(&r3[i]));
                let (b0, b1, b2, b3) = (
                    S::v(&r0[i + 1]),
                    S::v(&r1[i + 1]),
                    S::v(&r2[i + 1]),
                    S::v(&r3[i + 1]),
                );
                for h in 0..halves {
                    let (a0, a1, a2, a3) = (a0[h], a1[h], a2[h], a3[h]);
                    let (b0, b1, b2, b3) = (b0[h], b1[h], b2[h], b3[h]);
                    // Row i's diagonal entry, whose column row i + 1 does not reach.
                    let d = &mut S::v_mut(&mut di[0])[h];
                    let t = sub(sub(*d, mul(a0, a0)), mul(a1, a1));
                    *d = sub(sub(t, mul(a2, a2)), mul(a3, a3));
                    let cols = xi.iter_mut().zip(xj.iter_mut());
                    let us = u0.iter().zip(u1).zip(u2).zip(u3);
                    for ((x, y), (((w0, w1), w2), w3)) in cols.zip(us) {
                        let (w0, w1, w2, w3) = (S::v(w0)[h], S::v(w1)[h], S::v(w2)[h], S::v(w3)[h]);
                        let xv = &mut S::v_mut(x)[h];
                        let t = sub(sub(*xv, mul(a0, w0)), mul(a1, w1));
                        *xv = sub(sub(t, mul(a2, w2)), mul(a3, w3));
                        let yv = &mut S::v_mut(y)[h];
                        let t = sub(sub(*yv, mul(b0, w0)), mul(b1, w1));
                        *yv = sub(sub(t, mul(b2, w2)), mul(b3, w3));
                    }
                }
                i += 2;
            }
            if let Some(row_i) = pairs.into_remainder().get_mut(..n) {
                let (a0, a1, a2, a3) = (r0[i], r1[i], r2[i], r3[i]);
                // Five slices of one length and one index: a single offset register
                // instead of five pointers to step (the loop control was a third of the
                // update's instructions).
                let m = n - i;
                let (x, u0, u1, u2, u3) = (
                    &mut row_i[i..][..m],
                    &r0[i..][..m],
                    &r1[i..][..m],
                    &r2[i..][..m],
                    &r3[i..][..m],
                );
                let (a0, a1, a2, a3) = (S::v(&a0), S::v(&a1), S::v(&a2), S::v(&a3));
                for j in 0..m {
                    let xv = S::v_mut(&mut x[j]);
                    let (w0, w1, w2, w3) = (S::v(&u0[j]), S::v(&u1[j]), S::v(&u2[j]), S::v(&u3[j]));
                    for h in 0..xv.len() {
                        let t = sub(sub(xv[h], mul(a0[h], w0[h])), mul(a1[h], w1[h]));
                        xv[h] = sub(sub(t, mul(a2[h], w2[h])), mul(a3[h], w3[h]));
                    }
                }
            }
        } else {
            for (off, row_i) in rows.enumerate() {
                let i = k + bs + off;
                for row_p in block.chunks_exact(n).take(bs) {
                    let u = row_p[i];
                    for (x, v) in row_i[i..].iter_mut().zip(&row_p[i..]) {
                        *x -= u * *v;
                    }
                }
            }
        }
        k += bs;
    }
    std::array::from_fn(|l| bad.0[l] == 0.0)
}

/// [`crate::linalg::forward1`].
#[inline(always)]
fn forward1<S: Lanes>(simd: S, u: &[F8], n: usize, y: &mut [F8]) {
    // Dot form (as forward6): entry j's running sum stays in registers while the solved
    // entries above it are subtracted in order, the axpy form's operations on it. Two
    // entries at a time, sharing the loads of the solved ones: entry j + 1 then takes its
    // term of entry j last, as it would alone.
    let mut j = 0;
    while j + 1 < n {
        let (done, rest) = y[..n].split_at_mut(j);
        let (mut a0, mut a1) = (rest[0], rest[1]);
        let (v0, v1) = (S::v_mut(&mut a0), S::v_mut(&mut a1));
        for (urow, yi) in u.chunks_exact(n).zip(done.iter()) {
            let (u0, u1, yv) = (S::v(&urow[j]), S::v(&urow[j + 1]), S::v(yi));
            for h in 0..v0.len() {
                v0[h] = simd.sub(v0[h], simd.mul(yv[h], u0[h]));
                v1[h] = simd.sub(v1[h], simd.mul(yv[h], u1[h]));
            }
        }
        let y0 = a0 * u[j * n + j];
        let (yv, uj) = (S::v(&y0), S::v(&u[j * n + j + 1]));
        let v1 = S::v_mut(&mut a1);
        for h in 0..v1.len() {
            v1[h] = simd.sub(v1[h], simd.mul(yv[h], uj[h]));
        }
        rest[0] = y0;
        rest[1] = a1 * u[(j + 1) * n + j + 1];
        j += 2;
    }
    if j < n {
        let (done, rest) = y[..n].split_at_mut(j);
        let mut acc = rest[0];
        let av = S::v_mut(&mut acc);
        for (urow, yi) in u.chunks_exact(n).zip(done.iter()) {
            let (uv, yv) = (S::v(&urow[j]), S::v(yi));
            for h in 0..av.len() {
                av[h] = simd.sub(av[h], simd.mul(yv[h], uv[h]));
            }
        }
        rest[0] = acc * u[j * n + j];
    }
}

/// [`crate::linalg::forward8`] on the six pose columns.
#[inline(always)]
fn forward6<S: Lanes>(simd: S, u: &[F8], n: usize, y: &mut [[F8; NP]]) {
    // Dot form, as the scalar kernel: row j's six running sums stay in registers while
    // the solved rows above it are subtracted in order (the axpy form stored all six
    // after every pivot row).
    for j in 0..n {
        let (done, rest) = y[..n].split_at_mut(j);
        let mut acc = rest[0];
        for (urow, yi) in u.chunks_exact(n).zip(done.iter()) {
            let uv = S::v(&urow[j]);
            for (a, b) in acc.iter_mut().zip(yi) {
                let (av, bv) = (S::v_mut(a), S::v(b));
                for h in 0..av.len() {
                    av[h] = simd.sub(av[h], simd.mul(uv[h], bv[h]));
                }
            }
        }
        let inv = u[j * n + j];
        for a in acc.iter_mut() {
            *a *= inv;
        }
        rest[0] = acc;
    }
}

/// [`crate::linalg::backward`]: each dot [`dot_l`]'s operations in its order, its four
/// running sums kept as vectors in registers for all of the lanes' vectors at once (through
/// `dot_l`'s `F8` sums the compiler kept them in memory: 5.4k instructions per row on the
/// 26 × 26 factor, against 2.9k now).
#[inline(always)]
fn backward<S: Lanes>(simd: S, u: &[F8], n: usize, y: &mut [F8]) {
    let (u, y) = (&u[..n * n], &mut y[..n]);
    let hn = S::v(&F8::default()).len();
    for i in (0..n).rev() {
        let row = &u[i * n..(i + 1) * n];
        let (head, tail) = y.split_at_mut(i + 1);
        let yi = &mut head[i];
        if let Some((y1, rest)) = tail.split_first() {
            let (a, b) = (&row[i + 2..], rest);
            let zero = simd.splat(0.0);
            let mut acc = [[zero; 4]; LANES];
            let (ca, cb) = (a.as_chunks::<4>(), b.as_chunks::<4>());
            for (x, w) in ca.0.iter().zip(cb.0) {
                for j in 0..4 {
                    let (xv, wv) = (S::v(&x[j]), S::v(&w[j]));
                    for h in 0..hn {
                        acc[h][j] = simd.add(acc[h][j], simd.mul(xv[h], wv[h]));
                    }
                }
            }
            let (u1, y1v) = (S::v(&row[i + 1]), S::v(y1));
            let ui = S::v(&row[i]);
            let yv = S::v_mut(yi);
            for h in 0..hn {
                let a = acc[h];
                let mut s = simd.add(simd.add(a[0], a[1]), simd.add(a[2], a[3]));
                for (x, w) in ca.1.iter().zip(cb.1) {
                    s = simd.add(s, simd.mul(S::v(x)[h], S::v(w)[h]));
                }
                let v = simd.sub(simd.sub(yv[h], s), simd.mul(u1[h], y1v[h]));
                yv[h] = simd.mul(v, ui[h]);
            }
        } else {
            *yi *= row[i];
        }
    }
}

/// Eight cameras, one per lane.
#[derive(Debug, Clone, Copy, Default)]
struct Poses {
    f: F8,
    r: [[F8; 3]; 3],
    t: [F8; 2],
}

impl Poses {
    #[inline(always)]
    fn new(p: &[Pose; LANES]) -> Self {
        let mut o = Poses::default();
        for l in 0..LANES {
            o.f.0[l] = p[l].f;
            for a in 0..3 {
                for c in 0..3 {
                    o.r[a][c].0[l] = p[l].r[a][c];
                }
            }
            o.t[0].0[l] = p[l].t[0];
            o.t[1].0[l] = p[l].t[1];
        }
        o
    }
}

/// The eight rows of one batch: the shared part of the problem (mask, G₀, mean, λ) and
/// each lane's observations.
#[derive(Debug, Clone, Default)]
pub(crate) struct LaneProblem {
    n: usize,
    /// uᵢ per lane.
    u: Vec<[F8; 2]>,
    w: Vec<F8>,
    sw: Vec<F8>,
    /// The same per lane, for the scalar affine step.
    ul: [Vec<[f64; 2]>; LANES],
    wl: [Vec<f64>; LANES],
}

impl LaneProblem {
    /// Gathers each lane's present landmarks with the mask of `p` (every lane's row has
    /// exactly `p.idx` present); `rows[l]` is lane l's row.
    pub fn setup(&mut self, p: &Problem, rows: [&Landmarks; LANES]) {
        let n = p.n;
        self.n = n;
        self.u.clear();
        self.u.resize(n, [F8::default(); 2]);
        self.w.clear();
        self.w.resize(n, F8::default());
        self.sw.clear();
        self.sw.resize(n, F8::default());
        for (l, row) in rows.iter().enumerate() {
            self.set_lane(p, l, row);
        }
    }

    /// Loads `row` into lane `l` alone (the other lanes keep theirs).
    pub fn set_lane(&mut self, p: &Problem, l: usize, row: &Landmarks) {
        let (pts, ws) = (&row.points, &row.weights);
        self.ul[l].clear();
        self.wl[l].clear();
        for (i, &ia) in p.idx.iter().enumerate() {
            // The caller grouped the rows by mask, so the point is present.
            let u = pts[ia].unwrap_or([f64::NAN; 2]);
            let w = ws[ia];
            self.ul[l].push(u);
            self.wl[l].push(w);
            self.u[i][0].0[l] = u[0];
            self.u[i][1].0[l] = u[1];
            self.w[i].0[l] = w;
            self.sw[i].0[l] = w.sqrt();
        }
    }
}

/// Scratch of one batch, reused across batches (the lane form of `solver::Bufs`).
#[derive(Debug, Clone, Default)]
pub(crate) struct LaneBufs {
    x: Vec<[F8; 3]>,
    xt: Vec<[F8; 3]>,
    /// Dual coefficient state c (3n) per lane; the result of a fit.
    pub coef: Vec<F8>,
    coeft: Vec<F8>,
    chol: Vec<F8>,
    r: Vec<F8>,
    v: Vec<[F8; NP]>,
    z: Vec<F8>,
    e: Vec<F8>,
    /// One lane's landmark positions, for the scalar affine step.
    xs: Vec<[f64; 3]>,
    /// α (K) per lane, from the final coefficients.
    alpha: Vec<F8>,
    /// B·α (3N, all the scheme's landmarks) per lane, from `alpha`.
    bx: Vec<F8>,
    /// One lane's α.
    alpha1: Vec<f64>,
    /// Newton: the curvature vectors cⱼ and G₀·cⱼ ([`NC`] × 3n each).
    cn: Vec<F8>,
    gcn: Vec<F8>,
    /// The rows waiting for a lane.
    queue: Vec<Start>,
    sized: bool,
}

fn zeroed<T: Clone + Default>(v: &mut Vec<T>, len: usize) {
    v.clear();
    v.resize(len, T::default());
}

impl LaneBufs {
    /// Sizes the buffers for n landmarks. Every kernel writes what it later reads, so a
    /// batch of the same size as the last one needs no clearing (100 KB per batch).
    fn resize(&mut self, n: usize) {
        if self.x.len() == n && self.sized {
            return;
        }
        self.sized = true;
        let (n2, n3) = (2 * n, 3 * n);
        zeroed(&mut self.x, n);
        zeroed(&mut self.xt, n);
        for (v, len) in [
            (&mut self.coef, n3),
            (&mut self.coeft, n3),
            (&mut self.chol, n2 * n2),
            (&mut self.r, n2),
            (&mut self.z, n2),
            (&mut self.e, n3),
            (&mut self.cn, NC * n3),
            (&mut self.gcn, NC * n3),
        ] {
            zeroed(v, len);
        }
        zeroed(&mut self.v, n2);
        zeroed(&mut self.xs, n);
    }

    /// Lane `l` of α (computed by [`fit_lanes`]), into `out`.
    pub fn alpha_lane(&self, l: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.alpha.iter().map(|c| c.0[l]));
    }

    /// Lane `l`'s B·α (see [`basis_alpha`]).
    pub fn basis_alpha_lane(&self, l: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.bx.iter().map(|c| c.0[l]));
    }
}

/// `Problem::alpha`, dual: `α = diag(σ²)·Bᵀ·c` per lane into `b.alpha` (the same
/// accumulation order as the scalar loop).
#[inline(always)]
fn alpha<S: Lanes>(simd: S, p: &Problem, basis: &[f64], b: &mut LaneBufs) {
    let k = p.k;
    b.alpha.clear();
    b.alpha.resize(k, F8::default());
    // W entries of α at a time in registers, each summed over the landmark rows in the
    // scalar order (α was loaded and stored once per row); the last k mod W as before.
    const W: usize = 4;
    let full = k - k % W;
    let coef = b.coef[..3 * p.idx.len()].as_chunks::<3>().0;
    for k0 in (0..full).step_by(W) {
        let mut acc = [F8::default(); W];
        for (&ia, c3) in p.idx.iter().zip(coef) {
            let rows = &basis[3 * ia * k..][..3 * k];
            for (a, c) in c3.iter().enumerate() {
                let row: &[f64; W] = rows[a * k + k0..][..W].try_into().expect("W entries");
                let cv = S::v(c);
                for (x, &g) in acc.iter_mut().zip(row) {
                    let (xv, gs) = (S::v_mut(x), simd.splat(g));
                    for h in 0..xv.len() {
                        xv[h] = simd.add(xv[h], simd.mul(gs, cv[h]));
                    }
                }
            }
        }
        for q in 0..W {
            b.alpha[k0 + q] = acc[q] * F8::splat(p.sigma2[k0 + q]);
        }
    }
    for (i, &ia) in p.idx.iter().enumerate() {
        for a in 0..3 {
            let c = b.coef[3 * i + a];
            let row = &basis[(3 * ia + a) * k + full..(3 * ia + a + 1) * k];
            for (al, &bv) in b.alpha[full..].iter_mut().zip(row) {
                *al += F8::splat(bv) * c;
            }
        }
    }
    for (al, &s2) in b.alpha[full..].iter_mut().zip(&p.sigma2[full..]) {
        *al *= F8::splat(s2);
    }
}

/// `solver::build_base`, dual: the upper triangle of M, into `b.chol` (see [`factor`]).
///
/// Each 3 × 3 block `G₀ᵢⱼ` (j ≥ i) is turned into its two rows of `h = R₁₂·G₀ᵢⱼ` and at once
/// into the four entries `sᵢⱼ·hₖ·R₁₂ₗᵀ`, one vector of the lanes at a time, so that R₁₂'s
/// six vectors and h stay in registers: `solver::build_base` stores h and reads it back,
/// which in lanes cost two stores and six loads per entry. Every value is the scalar code's
/// operations in its order.
#[inline(always)]
fn build_base<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
) {
    let n = dim::<N>(p.n);
    let (n2, n3) = (2 * n, 3 * n);
    let r = &pose.r;
    let scale = pose.f * pose.f / F8::splat(p.lambda);
    let halves = S::v(&scale).len();
    for i in 0..n {
        let g = &p.g0[3 * i * n3..(3 * i + 3) * n3];
        let (g0, rest) = g.split_at(n3);
        let (g1, g2) = rest.split_at(n3);
        let (g0, g1, g2) = (
            g0.as_chunks::<3>().0,
            g1.as_chunks::<3>().0,
            g2.as_chunks::<3>().0,
        );
        let t = scale * lp.sw[i];
        // Block row i of M: rows 2i and 2i + 1 of the system, pairs of columns 2j, 2j + 1
        // for j ≥ i; all slices zipped, so that no entry is bounds-checked.
        let (c0, c1) = b.chol[2 * i * n2..][..2 * n2].split_at_mut(n2);
        let (c0, c1) = (c0.as_chunks_mut::<2>().0, c1.as_chunks_mut::<2>().0);
        for q in 0..halves {
            let r0 = [S::v(&r[0][0])[q], S::v(&r[0][1])[q], S::v(&r[0][2])[q]];
            let r1 = [S::v(&r[1][0])[q], S::v(&r[1][1])[q], S::v(&r[1][2])[q]];
            let tq = S::v(&t)[q];
            let entries = c0[i..].iter_mut().zip(&mut c1[i..]);
            let blocks = g0[i..].iter().zip(&g1[i..]).zip(&g2[i..]);
            for (((e0, e1), ((ga, gb), gc)), sw) in entries.zip(blocks).zip(&lp.sw[i..n]) {
                let sij = simd.mul(tq, S::v(sw)[q]);
                let mut h0 = [tq; 3];
                let mut h1 = [tq; 3];
                for a in 0..3 {
                    let (x, y, z) = (simd.splat(ga[a]), simd.splat(gb[a]), simd.splat(gc[a]));
                    h0[a] = simd.add(
                        simd.add(simd.mul(r0[0], x), simd.mul(r0[1], y)),
                        simd.mul(r0[2], z),
                    );
                    h1[a] = simd.add(
                        simd.add(simd.mul(r1[0], x), simd.mul(r1[1], y)),
                        simd.mul(r1[2], z),
                    );
                }
                for (e, hk) in [(e0, &h0), (e1, &h1)] {
                    for (el, rl) in e.iter_mut().zip([&r0, &r1]) {
                        let d = simd.add(
                            simd.add(simd.mul(hk[0], rl[0]), simd.mul(hk[1], rl[1])),
                            simd.mul(hk[2], rl[2]),
                        );
                        S::v_mut(el)[q] = simd.mul(sij, d);
                    }
                }
            }
        }
    }
}

/// `solver::factor`, dual: the Cholesky of `I + M`, M as [`build_base`] left it in `b.chol`
/// (so M is never stored twice).
#[inline(always)]
fn factor<const N: usize, S: Lanes>(simd: S, p: &Problem, b: &mut LaneBufs) -> Mask {
    let sl = 2 * dim::<N>(p.n);
    for i in 0..sl {
        b.chol[i * sl + i] += F8::splat(1.0);
    }
    cholesky(simd, &mut b.chol, sl)
}

/// `solver::coef_delta`, dual: `b.e` from `b.z`.
#[inline(always)]
fn coef_delta<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
    mu: F8,
) {
    backward(simd, &b.chol, 2 * dim::<N>(p.n), &mut b.z);
    let r = &pose.r;
    let d = pose.f / ((F8::splat(1.0) + mu) * F8::splat(p.lambda));
    let n = dim::<N>(p.n);
    // One vector of the lanes at a time, R₁₂ in registers.
    for h in 0..S::v(&d).len() {
        let r0 = [S::v(&r[0][0])[h], S::v(&r[0][1])[h], S::v(&r[0][2])[h]];
        let r1 = [S::v(&r[1][0])[h], S::v(&r[1][1])[h], S::v(&r[1][2])[h]];
        let dh = S::v(&d)[h];
        let rows = lp.sw[..n].iter().zip(b.z[..2 * n].as_chunks::<2>().0);
        for ((sw, z), e) in rows.zip(b.e[..3 * n].as_chunks_mut::<3>().0) {
            let s = simd.mul(dh, S::v(sw)[h]);
            let (z0, z1) = (S::v(&z[0])[h], S::v(&z[1])[h]);
            for a in 0..3 {
                let v = simd.add(simd.mul(r0[a], z0), simd.mul(r1[a], z1));
                S::v_mut(&mut e[a])[h] = simd.mul(s, v);
            }
        }
    }
}

/// `solver::shape_step`, dual; a lane whose system is not positive definite gets NaN.
#[inline(always)]
fn shape_step<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
) {
    build_base::<N, S>(simd, p, lp, b, pose);
    let ok = factor::<N, S>(simd, p, b);
    let r = &pose.r;
    let n = dim::<N>(p.n);
    // One vector of the lanes at a time, the pose in registers.
    for h in 0..S::v(&pose.f).len() {
        let r0 = (S::v(&r[0][0])[h], S::v(&r[0][1])[h], S::v(&r[0][2])[h]);
        let r1 = (S::v(&r[1][0])[h], S::v(&r[1][1])[h], S::v(&r[1][2])[h]);
        let (f, t0, t1) = (S::v(&pose.f)[h], S::v(&pose.t[0])[h], S::v(&pose.t[1])[h]);
        let rows = p.m[..n].iter().zip(&lp.sw[..n]).zip(&lp.u[..n]);
        for (((m, sw), u), z) in rows.zip(b.z[..2 * n].as_chunks_mut::<2>().0) {
            let (m0, m1, m2) = (simd.splat(m[0]), simd.splat(m[1]), simd.splat(m[2]));
            let sw = S::v(sw)[h];
            for (k, (rk, tk)) in [(r0, t0), (r1, t1)].into_iter().enumerate() {
                let a = simd.add(
                    simd.add(simd.mul(rk.0, m0), simd.mul(rk.1, m1)),
                    simd.mul(rk.2, m2),
                );
                let d = simd.sub(simd.add(simd.mul(f, a), tk), S::v(&u[k])[h]);
                S::v_mut(&mut z[k])[h] = simd.mul(sw, d);
            }
        }
    }
    forward1(simd, &b.chol, 2 * n, &mut b.z);
    coef_delta::<N, S>(simd, p, lp, b, pose, F8::default());
    // Nearly always every lane is positive definite: then a plain negation (the select
    // was eight scalar choices per entry).
    if ok.iter().all(|&o| o) {
        for (c, e) in b.coef.iter_mut().zip(&b.e) {
            *c = -*e;
        }
    } else {
        let nan = F8::splat(f64::NAN);
        for (c, e) in b.coef.iter_mut().zip(&b.e) {
            *c = F8::select(ok, -*e, nan);
        }
    }
}

/// `Problem::shape`, dual.
#[inline(always)]
fn shape<const N: usize, S: Lanes>(simd: S, p: &Problem, coef: &[F8], x: &mut [[F8; 3]]) {
    let n3 = 3 * dim::<N>(p.n);
    let (x, m) = (&mut x.as_flattened_mut()[..n3], &p.m.as_flattened()[..n3]);
    sym_matvec::<1, 5, false, S>(simd, &p.g0, n3, &coef[..n3], |_, row, v| {
        x[row] = F8::splat(m[row]) + v;
    });
}

/// `Problem::prior`, dual.
#[inline(always)]
fn prior<const N: usize>(p: &Problem, coef: &[F8], x: &[[F8; 3]]) -> F8 {
    let mut s = F8::default();
    for i in 0..dim::<N>(p.n) {
        for a in 0..3 {
            s += coef[3 * i + a] * (x[i][a] - F8::splat(p.m[i][a]));
        }
    }
    F8::splat(p.lambda) * s
}

/// `Problem::data`.
#[inline(always)]
fn data<const N: usize>(lp: &LaneProblem, pose: &Poses, x: &[[F8; 3]]) -> F8 {
    let r = &pose.r;
    let mut s = F8::default();
    for i in 0..dim::<N>(lp.n) {
        let xi = x[i];
        let dx =
            pose.f * (r[0][0] * xi[0] + r[0][1] * xi[1] + r[0][2] * xi[2]) + pose.t[0] - lp.u[i][0];
        let dy =
            pose.f * (r[1][0] * xi[0] + r[1][1] * xi[1] + r[1][2] * xi[2]) + pose.t[1] - lp.u[i][1];
        s += lp.w[i] * (dx * dx + dy * dy);
    }
    s
}

/// `Problem::objective`, dual; writes the shape into `x`.
#[inline(always)]
fn objective<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    pose: &Poses,
    coef: &[F8],
    x: &mut [[F8; 3]],
) -> F8 {
    shape::<N, S>(simd, p, coef, x);
    data::<N>(lp, pose, x) + prior::<N>(p, coef, x)
}

/// Step (a) of `solver::paper` on the lanes `active`: the affine camera of the shapes in
/// `b.x` into `poses`, laned (the lanes it leaves to the scalar code run it); a lane
/// whose camera fails gets its error instead.
#[inline(always)]
fn cameras<const N: usize, S: Lanes>(
    simd: S,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    active: &[bool; LANES],
    poses: &mut [Pose; LANES],
) -> [Option<FitError>; LANES] {
    let n = dim::<N>(lp.n);
    let cams = crate::lane_affine::weak_perspective(simd, &b.x[..n], &lp.u[..n], &lp.w[..n]);
    let mut err: [Option<FitError>; LANES] = Default::default();
    for l in (0..LANES).filter(|&l| active[l]) {
        let cam = match cams[l] {
            Some(cam) => Ok(cam),
            None => {
                for (xs, x) in b.xs.iter_mut().zip(&b.x) {
                    *xs = [x[0].0[l], x[1].0[l], x[2].0[l]];
                }
                crate::lane_affine::scalar(&b.xs, &lp.ul[l], &lp.wl[l])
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
fn paper<const N: usize, S: Lanes>(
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

/// `solver::linearize`.
#[inline(always)]
fn linearize<const N: usize, S: Lanes>(simd: S, lp: &LaneProblem, b: &mut LaneBufs, pose: &Poses) {
    let n = dim::<N>(lp.n);
    let zero = simd.splat(0.0);
    // One vector of the lanes at a time, the pose in registers; each value's operations
    // in the scalar order.
    for h in 0..S::v(&pose.f).len() {
        let f = S::v(&pose.f)[h];
        let rh = [
            [
                S::v(&pose.r[0][0])[h],
                S::v(&pose.r[0][1])[h],
                S::v(&pose.r[0][2])[h],
            ],
            [
                S::v(&pose.r[1][0])[h],
                S::v(&pose.r[1][1])[h],
                S::v(&pose.r[1][2])[h],
            ],
        ];
        let th = [S::v(&pose.t[0])[h], S::v(&pose.t[1])[h]];
        let rows = b.x[..n].iter().zip(&lp.sw[..n]).zip(&lp.u[..n]);
        let outs = b.r[..2 * n].as_chunks_mut::<2>().0.iter_mut();
        let outs = outs.zip(b.v[..2 * n].as_chunks_mut::<2>().0);
        for (((x, s), u), (res, vs)) in rows.zip(outs) {
            let x = [S::v(&x[0])[h], S::v(&x[1])[h], S::v(&x[2])[h]];
            let s = S::v(s)[h];
            let sf = simd.mul(s, f);
            for k in 0..2 {
                let rk = rh[k];
                let a = simd.add(
                    simd.add(simd.mul(rk[0], x[0]), simd.mul(rk[1], x[1])),
                    simd.mul(rk[2], x[2]),
                );
                let d = simd.sub(simd.add(simd.mul(f, a), th[k]), S::v(&u[k])[h]);
                S::v_mut(&mut res[k])[h] = simd.mul(s, d);
                let v = &mut vs[k];
                let c0 = simd.sub(simd.mul(x[1], rk[2]), simd.mul(x[2], rk[1]));
                let c1 = simd.sub(simd.mul(x[2], rk[0]), simd.mul(x[0], rk[2]));
                let c2 = simd.sub(simd.mul(x[0], rk[1]), simd.mul(x[1], rk[0]));
                S::v_mut(&mut v[0])[h] = simd.mul(sf, c0);
                S::v_mut(&mut v[1])[h] = simd.mul(sf, c1);
                S::v_mut(&mut v[2])[h] = simd.mul(sf, c2);
                S::v_mut(&mut v[3])[h] = simd.mul(sf, a);
                S::v_mut(&mut v[4])[h] = if k == 0 { s } else { zero };
                S::v_mut(&mut v[5])[h] = if k == 1 { s } else { zero };
            }
        }
    }
}

/// `solver::pose_gradient`.
#[inline(always)]
fn pose_gradient<const N: usize, S: Lanes>(simd: S, b: &LaneBufs) -> ([F8; NP], [F8; NP]) {
    let mut g = [F8::default(); NP];
    let mut d = [F8::default(); NP];
    // One vector of the lanes at a time: the twelve sums in registers.
    for q in 0..S::v(&g[0]).len() {
        let z = simd.splat(0.0);
        let (mut gq, mut dq) = ([z; NP], [z; NP]);
        for (v, r) in b.v.iter().zip(&b.r) {
            let r = S::v(r)[q];
            for a in 0..NP {
                let va = S::v(&v[a])[q];
                gq[a] = simd.add(gq[a], simd.mul(va, r));
                dq[a] = simd.add(dq[a], simd.mul(va, va));
            }
        }
        for a in 0..NP {
            S::v_mut(&mut g[a])[q] = gq[a];
            S::v_mut(&mut d[a])[q] = dq[a];
        }
    }
    (g, d)
}

/// `solver::scaled_gradient2`, dual: the pose part alone where it already exceeds
/// `bound` (the scalar early return); the α part, for all lanes, only when a lane in
/// `need` can pass the test.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the scalar function's arguments, plus the lane mask"
)]
fn scaled_gradient2<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
    g: &[F8; NP],
    diag: &[F8; NP],
    bound: F8,
    need: Mask,
) -> F8 {
    let mut s = F8::default();
    for (&g, &d) in g.iter().zip(diag) {
        s = F8::select(d.positive_or_nan_false(), s + g * g / d, s);
    }
    if (0..LANES).all(|l| !need[l] || s.0[l] > bound.0[l]) {
        return s;
    }
    let n3 = 3 * dim::<N>(p.n);
    let r = &pose.r;
    let lambda = F8::splat(p.lambda);
    for i in 0..dim::<N>(p.n) {
        let sf = pose.f * lp.sw[i];
        for a in 0..3 {
            b.e[3 * i + a] =
                lambda * b.coef[3 * i + a] + sf * (r[0][a] * b.r[2 * i] + r[1][a] * b.r[2 * i + 1]);
        }
    }
    let gv = &mut b.gcn;
    sym_matvec::<1, 5, false, S>(simd, &p.g0, n3, &b.e[..n3], |_, row, v| gv[row] = v);
    let mut q = F8::default();
    for row in 0..n3 {
        q += b.e[row] * b.gcn[row];
    }
    let above: Mask = std::array::from_fn(|l| s.0[l] > bound.0[l]);
    F8::select(above, s, s + q / lambda)
}

impl F8 {
    /// Per lane: `v > 0` (false for NaN), the scalar `if d > 0.0`.
    #[inline(always)]
    fn positive_or_nan_false(self) -> Mask {
        std::array::from_fn(|l| self.0[l] > 0.0)
    }
}

/// `solver::curvature`: the vectors cⱼ (into `b.cn`, [`NC`] rows of 3n), `G₀·cⱼ` (into
/// `b.gcn`) and the pose block E, per lane.
#[inline(always)]
fn curvature<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
    g: &[F8; NP],
) -> [F8; NP * NP] {
    let n = dim::<N>(p.n);
    let n3 = 3 * n;
    let (f, r) = (pose.f, &pose.r);
    let mut e = [F8::default(); NP * NP];
    // One vector of the lanes at a time: R's two rows and the six sums of e in registers,
    // each cⱼ entry computed whole (its two terms, zeros included, in the scalar order)
    // and stored once. Negation as a product with −1, exact like the scalar `-x`.
    let (add, sub, mul) = (
        |a, b| simd.add(a, b),
        |a, b| simd.sub(a, b),
        |a, b| simd.mul(a, b),
    );
    for q in 0..S::v(&f).len() {
        let at = |v: &F8| S::v(v)[q];
        let (z, half, m1) = (simd.splat(0.0), simd.splat(0.5), simd.splat(-1.0));
        let fq = at(&f);
        let rk: [[S::V; 3]; 2] = [
            [at(&r[0][0]), at(&r[0][1]), at(&r[0][2])],
            [at(&r[1][0]), at(&r[1][1]), at(&r[1][2])],
        ];
        let cols: [[[S::V; 3]; NC]; 2] = [0, 1].map(|k| {
            let r = rk[k];
            [
                [z, r[2], mul(m1, r[1])],
                [mul(m1, r[2]), z, r[0]],
                [r[1], mul(m1, r[0]), z],
                r,
            ]
        });
        let mut eq = [z; 6];
        for i in 0..n {
            let sf = mul(fq, at(&lp.sw[i]));
            let x = [at(&b.x[i][0]), at(&b.x[i][1]), at(&b.x[i][2])];
            let rr = [mul(sf, at(&b.r[2 * i])), mul(sf, at(&b.r[2 * i + 1]))];
            for j in 0..NC {
                for a in 0..3 {
                    let c = add(add(z, mul(rr[0], cols[0][j][a])), mul(rr[1], cols[1][j][a]));
                    S::v_mut(&mut b.cn[j * n3 + 3 * i + a])[q] = c;
                }
            }
            for k in 0..2 {
                let rk = rk[k];
                let rx = add(add(mul(rk[0], x[0]), mul(rk[1], x[1])), mul(rk[2], x[2]));
                let mut t = 0;
                for j in 0..3 {
                    for l in j..3 {
                        let mut v = mul(half, add(mul(rk[l], x[j]), mul(rk[j], x[l])));
                        if j == l {
                            v = sub(v, rx);
                        }
                        eq[t] = add(eq[t], mul(rr[k], v));
                        t += 1;
                    }
                }
            }
        }
        let mut t = 0;
        for j in 0..3 {
            for l in j..3 {
                S::v_mut(&mut e[j * NP + l])[q] = eq[t];
                t += 1;
            }
        }
    }
    for j in 0..NC {
        e[j * NP + 3] += g[j];
    }
    let gcn = &mut b.gcn;
    sym_matvec::<3, 2, true, S>(simd, &p.g0, n3, &b.cn[..3 * n3], |j, row, v| {
        gcn[j * n3 + row] = v
    });
    let nl = F8::splat(-p.lambda);
    for i in 0..n {
        for a in 0..3 {
            b.gcn[3 * n3 + 3 * i + a] = nl * (b.x[i][a] - F8::splat(p.m[i][a]));
        }
    }
    e
}

/// `solver::newton_matrix`, dual, per lane (upper triangle).
#[inline(always)]
fn newton_matrix<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
    g: &[F8; NP],
) -> [F8; NP * NP] {
    let mut s = curvature::<N, S>(simd, p, lp, b, pose, g);
    let n = dim::<N>(p.n);
    let n3 = 3 * n;
    let lambda = F8::splat(p.lambda);
    for j in 0..NC {
        for l in j..NC {
            let cg = dot_l(
                simd,
                &b.cn[j * n3..(j + 1) * n3],
                &b.gcn[l * n3..(l + 1) * n3],
            );
            s[j * NP + l] -= cg / lambda;
        }
    }
    let r = &pose.r;
    for i in 0..n {
        let d = pose.f * lp.sw[i] / lambda;
        for k in 0..2 {
            let rk = r[k];
            let row = 2 * i + k;
            for j in 0..NC {
                let gj = &b.gcn[j * n3 + 3 * i..j * n3 + 3 * i + 3];
                b.v[row][j] -= d * (rk[0] * gj[0] + rk[1] * gj[1] + rk[2] * gj[2]);
            }
        }
    }
    // In place: v is dead until the next `linearize` (a 10 KB copy per call saved).
    forward6(simd, &b.chol, 2 * n, &mut b.v);
    // gm = Σ yᵀy over the rows, each entry summed in row order; one vector of the lanes
    // and a few rows of gm at a time, so that its entries stay in registers.
    let mut gm = [[F8::default(); NP]; NP];
    #[inline(always)]
    fn gram<const LO: usize, const HI: usize, S: Lanes>(
        simd: S,
        v: &[[F8; NP]],
        q: usize,
        gm: &mut [[F8; NP]; NP],
    ) {
        let z = simd.splat(0.0);
        let mut acc = [[z; NP]; NP];
        for y in v {
            for a in LO..HI {
                let ya = S::v(&y[a])[q];
                for c in 0..=a {
                    acc[a][c] = simd.add(acc[a][c], simd.mul(ya, S::v(&y[c])[q]));
                }
            }
        }
        for a in LO..HI {
            for c in 0..=a {
                S::v_mut(&mut gm[a][c])[q] = acc[a][c];
            }
        }
    }
    for q in 0..S::v(&gm[0][0]).len() {
        gram::<0, 4, S>(simd, &b.v, q, &mut gm);
        gram::<4, 5, S>(simd, &b.v, q, &mut gm);
        gram::<5, 6, S>(simd, &b.v, q, &mut gm);
    }
    for a in 0..NP {
        for c in 0..=a {
            s[c * NP + a] += gm[a][c];
        }
    }
    s
}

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

/// Stopping rules of `solver::newton`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tolerances {
    pub max_iter: usize,
    pub rel_tol: f64,
    pub grad_tol: f64,
}

/// One row's start for `solver::newton`: what Algorithm 1 left (the best iterate).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start {
    /// The row's index in the group.
    pub row: usize,
    pub best: Outcome,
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
        // (the Newton decrement, the gradient test; 43 % on the bench's rows) then costs its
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
                    // code (6.4k instructions per row there against 5.0k here).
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

/// [`newton_step`] on the lanes: the damped 6 × 6 system's Cholesky and solves and the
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
    let fin = crate::lane_affine::finite(&dp);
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

/// What a batch fits: the method's settings.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    pub exact: bool,
    pub iterations: usize,
    pub tol: Tolerances,
}

/// Fits the eight lanes of `lp` with Algorithm 1 (mask and shared data in `p`, dual
/// mode; `basis` the model's 3N × K basis): per lane the outcome the scalar `fit_mode`
/// reaches for `Method::Paper`, α in `b.alpha`.
#[inline(always)]
pub(crate) fn fit_lanes<S: Lanes>(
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

/// `B·α` per lane into `b.bx`, for every row of the 3N × K basis (missing landmarks too):
/// each entry is [`crate::linalg::dot`] of the basis row and α, its four running sums in
/// its order, the sums `Fitter::finish` makes row by row for the model's landmarks (which
/// then takes them from here: eight rows' products in one instruction stream).
#[inline(always)]
fn basis_alpha<S: Lanes>(simd: S, basis: &[f64], k: usize, b: &mut LaneBufs) {
    b.bx.clear();
    b.bx.resize(basis.len() / k.max(1), F8::default());
    let full = k - k % 4;
    let (head, tail) = b.alpha[..k].split_at(full);
    let head = head.as_chunks::<4>().0;
    for (row, out) in basis.chunks_exact(k.max(1)).zip(&mut b.bx) {
        let (rh, rt) = row.split_at(full);
        let mut acc = [F8::default(); 4];
        for (g, a) in rh.as_chunks::<4>().0.iter().zip(head) {
            for m in 0..4 {
                let gs = simd.splat(g[m]);
                let (sv, av) = (S::v_mut(&mut acc[m]), S::v(&a[m]));
                for h in 0..sv.len() {
                    sv[h] = simd.add(sv[h], simd.mul(gs, av[h]));
                }
            }
        }
        let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        for (g, a) in rt.iter().zip(tail) {
            s += F8::splat(*g) * *a;
        }
        *out = s;
    }
}

/// `Problem::alpha`, dual, for lane `l` of `b.coef` alone (the scalar loop itself).
#[inline(always)]
fn alpha_one(p: &Problem, basis: &[f64], b: &LaneBufs, l: usize, out: &mut Vec<f64>) {
    p.alpha_dual(basis, |j| b.coef[j].0[l], out);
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
pub(crate) fn exact_group<S: Lanes, E>(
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
    // The common landmark count compiled as a constant (see `fit_lanes`; a copy for 9
    // landmarks here made the compiler vectorise the 13-landmark copy's backward solve
    // worse: 3.7k → 14.6k instructions per row).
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The pivot test of every [`Lanes`] is the scalar `0 < d < ∞` (NaN fails), lane by
    /// lane, and keeps an earlier failure.
    #[test]
    fn flag_bad_pivot_is_the_scalar_test() {
        let d = F8([
            1.0,
            0.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-300,
            f64::MAX,
        ]);
        for bad in [F8::splat(0.0), F8([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0])] {
            let want: [f64; LANES] = std::array::from_fn(|l| {
                let v = d.0[l];
                if v > 0.0 && v < f64::INFINITY {
                    bad.0[l]
                } else {
                    1.0
                }
            });
            fn run<S: Lanes>(s: S, d: F8, bad: F8) -> F8 {
                let mut out = bad;
                let (o, dv) = (S::v_mut(&mut out), S::v(&d));
                for h in 0..o.len() {
                    o[h] = s.flag_bad_pivot(dv[h], o[h]);
                }
                out
            }
            assert_eq!(
                run(Plain, d, bad).0.map(f64::to_bits),
                want.map(f64::to_bits)
            );
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            match pulp::x86::V3::try_new() {
                Some(v3) => {
                    assert_eq!(run(v3, d, bad).0.map(f64::to_bits), want.map(f64::to_bits))
                }
                None => cafm_testdata::skip(
                    "flag_bad_pivot_is_the_scalar_test",
                    "no AVX2 on this CPU, the vector form is not checked",
                ),
            }
        }
    }
}
