//! One batch's problems on lanes: the eight rows' observations ([`LaneProblem`]), their
//! cameras ([`Poses`]), and the lane forms of [`Problem`]'s evaluations (shape, prior,
//! data term, objective, α, B·α), each lane's sums in the scalar order.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::landmarks::Landmarks;
use crate::model_data::Pose;
use crate::problem::{Problem, dim};

use super::bufs::LaneBufs;
use super::f8::{F8, LANES, Lanes};
use super::linalg::sym_matvec;

/// Eight cameras, one per lane.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Poses {
    pub f: F8,
    pub r: [[F8; 3]; 3],
    pub t: [F8; 2],
}

impl Poses {
    #[inline(always)]
    pub(super) fn new(p: &[Pose; LANES]) -> Self {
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
    pub n: usize,
    /// uᵢ per lane.
    pub u: Vec<[F8; 2]>,
    pub w: Vec<F8>,
    pub sw: Vec<F8>,
    /// The same per lane, for the scalar affine step.
    pub ul: [Vec<[f64; 2]>; LANES],
    pub wl: [Vec<f64>; LANES],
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

/// `Problem::shape`, dual.
#[inline(always)]
pub(super) fn shape<const N: usize, S: Lanes>(
    simd: S,
    p: &Problem,
    coef: &[F8],
    x: &mut [[F8; 3]],
) {
    let n3 = 3 * dim::<N>(p.n);
    let (x, m) = (&mut x.as_flattened_mut()[..n3], &p.m.as_flattened()[..n3]);
    sym_matvec::<1, 5, false, S>(simd, &p.g0, n3, &coef[..n3], |_, row, v| {
        x[row] = F8::splat(m[row]) + v;
    });
}

/// `Problem::prior`, dual.
#[inline(always)]
pub(super) fn prior<const N: usize>(p: &Problem, coef: &[F8], x: &[[F8; 3]]) -> F8 {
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
pub(super) fn data<const N: usize>(lp: &LaneProblem, pose: &Poses, x: &[[F8; 3]]) -> F8 {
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
pub(super) fn objective<const N: usize, S: Lanes>(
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

/// `Problem::alpha`, dual: `α = diag(σ²)·Bᵀ·c` per lane into `b.alpha` (the same
/// accumulation order as the scalar loop).
#[inline(always)]
pub(super) fn alpha<S: Lanes>(simd: S, p: &Problem, basis: &[f64], b: &mut LaneBufs) {
    let k = p.k;
    b.alpha.clear();
    b.alpha.resize(k, F8::default());
    // W entries of α at a time in registers, each summed over the landmark rows in the
    // scalar order (not loaded and stored once per row); the last k mod W one by one.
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

/// `B·α` per lane into `b.bx`, for every row of the 3N × K basis (missing landmarks too):
/// each entry is [`crate::linalg::dot`] of the basis row and α, its four running sums in
/// its order, the sums `Fitter::finish` makes row by row for the model's landmarks (which
/// then takes them from here: eight rows' products in one instruction stream).
#[inline(always)]
pub(super) fn basis_alpha<S: Lanes>(simd: S, basis: &[f64], k: usize, b: &mut LaneBufs) {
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
pub(super) fn alpha_one(p: &Problem, basis: &[f64], b: &LaneBufs, l: usize, out: &mut Vec<f64>) {
    p.alpha_dual(basis, |j| b.coef[j].0[l], out);
}
