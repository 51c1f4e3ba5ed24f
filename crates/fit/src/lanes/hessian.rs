//! The Newton system of `Exact` on lanes (`solver::hessian`'s dual path): residuals and
//! pose Jacobian, gradient and its scaled norm, the residual curvature, and the exact
//! Hessian of the reduced objective, per lane.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::model_data::{NC, NP};
use crate::problem::{Problem, dim};

use super::bufs::LaneBufs;
use super::f8::{F8, LANES, Lanes, Mask};
use super::linalg::{dot_l, forward6, sym_matvec};
use super::problem::{LaneProblem, Poses};

/// `solver::linearize`.
#[inline(always)]
pub(super) fn linearize<const N: usize, S: Lanes>(
    simd: S,
    lp: &LaneProblem,
    b: &mut LaneBufs,
    pose: &Poses,
) {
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
pub(super) fn pose_gradient<const N: usize, S: Lanes>(
    simd: S,
    b: &LaneBufs,
) -> ([F8; NP], [F8; NP]) {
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
pub(super) fn scaled_gradient2<const N: usize, S: Lanes>(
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
pub(super) fn newton_matrix<const N: usize, S: Lanes>(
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
