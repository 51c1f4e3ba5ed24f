//! Algorithm 1's shape step (b) on lanes, `solver::shape`'s dual path: the 2n × 2n block
//! `I + M` built and factored per lane, and the ridge solve for the coefficients.

use crate::problem::{Problem, dim};

use super::bufs::LaneBufs;
use super::f8::{F8, Lanes, Mask};
use super::linalg::{backward, cholesky, forward1};
use super::problem::{LaneProblem, Poses};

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
pub(super) fn shape_step<const N: usize, S: Lanes>(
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
    // is eight scalar choices per entry).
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
