//! The lane type: [`F8`], one f64 per lane, its per-lane arithmetic and masks, and
//! [`Lanes`], the vector operations the hot lane loops are written in (the dispatched
//! instruction set's own vectors, or whole F8s in the baseline copy).

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use pulp::Simd;

/// Problems per batch: one AVX-512 register, two AVX2 or four SSE2/NEON registers.
pub(crate) const LANES: usize = 8;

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
    pub(super) fn select(m: Mask, a: F8, b: F8) -> F8 {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = if m[l] { a.0[l] } else { b.0[l] };
        }
        F8(r)
    }
}

impl F8 {
    /// Per lane: `v > 0` (false for NaN), the scalar `if d > 0.0`.
    #[inline(always)]
    pub(super) fn positive_or_nan_false(self) -> Mask {
        std::array::from_fn(|l| self.0[l] > 0.0)
    }
}

#[inline(always)]
pub(super) fn and(a: Mask, b: Mask) -> Mask {
    let mut m = a;
    for l in 0..LANES {
        m[l] &= b[l];
    }
    m
}

/// Lanes where every value is finite: `Σ v·0` is 0 there and NaN elsewhere (one test per
/// lane instead of one per value and lane).
#[inline(always)]
pub(super) fn finite(v: &[F8]) -> Mask {
    let mut zero = F8::default();
    for &x in v {
        zero += x * F8::splat(0.0);
    }
    let mut m = [false; LANES];
    for l in 0..LANES {
        m[l] = zero.0[l] == 0.0;
    }
    m
}

/// The vector operations the hot lane loops are written in: an F8 as the dispatched
/// instruction set's vectors (two AVX2 registers: [`pulp::Simd`]'s `f64s`), or as itself
/// with its operators in the baseline copy ([`Plain`], which the compiler vectorises for
/// the target's baseline). A loop of vector operations is left alone by LLVM's
/// vectorisers, which otherwise re-vectorise some F8 loops across iterations or lanes
/// (shuffles and spills), depending on what else is inlined beside them.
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
    /// Per lane `bad` where `0 < d < ∞`, else 1 (NaN included): [`cholesky`](super::linalg::cholesky)'s pivot test.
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
