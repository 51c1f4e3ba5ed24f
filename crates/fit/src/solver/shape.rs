//! Algorithm 1's shape step (b): the ridge solve for α with the camera fixed, through the
//! dual 2n × 2n or the primal K × K factor, and the scratch buffers every minimiser
//! shares ([`Bufs`]).

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{backward_s, cholesky, forward1};
use crate::model_data::{NC, Pose};
use crate::problem::{Mode, Problem, dim, zeroed};

/// Row width of the scratch matrices (the 6 pose columns, padded to 8 for SIMD).
pub(super) const W: usize = 8;
/// The padding column of `Bufs::v` that holds Algorithm 1's right-hand side.
const QCOL: usize = 6;

/// Scratch buffers reused across fits.
#[derive(Debug, Clone, Default)]
pub(crate) struct Bufs {
    pub x: Vec<[f64; 3]>,
    pub xt: Vec<[f64; 3]>,
    pub coef: Vec<f64>,
    pub coeft: Vec<f64>,
    pub coefb: Vec<f64>,
    /// The factor of `I + M` (dual, 2n × 2n) or `JaᵀJa + Λ` (primal, K × K), upper triangle.
    pub(super) chol: Vec<f64>,
    /// Primal: Ja (2n × K).
    pub(super) ja: Vec<f64>,
    /// Dual: R₁₂·G₀ rows of one landmark (2 × 3n).
    pub(super) h: Vec<f64>,
    /// Residuals (2n).
    pub(super) r: Vec<f64>,
    /// Row-major 2n × W: the pose Jacobian in columns 0..6.
    pub(super) v: Vec<f64>,
    /// Row-major sys_len × W: U⁻ᵀ·v (dual) or U⁻ᵀ·Jaᵀ·v (primal).
    pub(super) y: Vec<f64>,
    /// sys_len scratch.
    pub(super) z: Vec<f64>,
    /// Newton: the curvature vectors cⱼ and G₀·cⱼ (NC × 3n each).
    pub(super) cn: Vec<f64>,
    pub(super) gcn: Vec<f64>,
    /// coef_len scratch.
    pub(super) e: Vec<f64>,
    /// The instruction set [`paper`](super::paper::paper) and [`newton`](super::exact::newton) run with; None: the widest.
    pub isa: Option<crate::dispatch::InstructionSet>,
}

impl Bufs {
    pub fn resize(&mut self, p: &Problem) {
        let (n, cl, sl) = (p.n, p.coef_len(), p.sys_len());
        for x in [&mut self.x, &mut self.xt] {
            x.clear();
            x.resize(n, [0.0; 3]);
        }
        for (v, len) in [
            (&mut self.coef, cl),
            (&mut self.coeft, cl),
            (&mut self.coefb, cl),
            (&mut self.chol, sl * sl),
            (&mut self.r, 2 * n),
            (&mut self.v, W * 2 * n),
            (&mut self.y, W * sl),
            (&mut self.z, sl),
            (&mut self.e, cl.max(3 * n)),
            (&mut self.cn, 3 * NC * n),
            (&mut self.gcn, 3 * NC * n),
        ] {
            zeroed(v, len);
        }
        match p.mode {
            Mode::Dual => zeroed(&mut self.h, 2 * 3 * n),
            Mode::Primal => zeroed(&mut self.ja, 2 * n * p.k),
        }
    }
}

/// Builds the pose-dependent part of the shape block (M, or Ja and JaᵀJa), upper triangle,
/// into `b.chol` (for [`factor`]).
#[inline(always)]
fn build_base<const N: usize>(p: &Problem, b: &mut Bufs, pose: &Pose) {
    // Taken out so that `b.h` and `b.ja` can be written beside it.
    let mut base = std::mem::take(&mut b.chol);
    let n = dim::<N>(p.n);
    let r = &pose.r;
    match p.mode {
        Mode::Dual => {
            let (n2, n3) = (2 * n, 3 * n);
            let scale = pose.f * pose.f / p.lambda;
            // Block row i of M from the rows 3i..3i+3 of G₀ right of the diagonal block
            // (G₀ is symmetric): Mᵢⱼ = sᵢⱼ·R₁₂·G₀ᵢⱼ·R₁₂ᵀ for j ≥ i.
            for i in 0..n {
                let lo = 3 * i;
                let g = &p.g0[3 * i * n3..(3 * i + 3) * n3];
                let (g0, rest) = g.split_at(n3);
                let (g1, g2) = rest.split_at(n3);
                for k in 0..2 {
                    let rk = r[k];
                    let hk = &mut b.h[k * n3 + lo..(k + 1) * n3];
                    for ((hc, a), (bb, c)) in hk
                        .iter_mut()
                        .zip(&g0[lo..])
                        .zip(g1[lo..].iter().zip(&g2[lo..]))
                    {
                        *hc = rk[0] * a + rk[1] * bb + rk[2] * c;
                    }
                }
                for j in i..n {
                    let sij = scale * p.sw[i] * p.sw[j];
                    for k in 0..2 {
                        let hk = &b.h[k * n3 + 3 * j..k * n3 + 3 * j + 3];
                        for l in 0..2 {
                            let rl = r[l];
                            base[(2 * i + k) * n2 + 2 * j + l] =
                                sij * (hk[0] * rl[0] + hk[1] * rl[1] + hk[2] * rl[2]);
                        }
                    }
                }
            }
        }
        Mode::Primal => {
            let k = p.k;
            for i in 0..n {
                let s = pose.f * p.sw[i];
                let bi = &p.bp[3 * i * k..(3 * i + 3) * k];
                for row in 0..2 {
                    let rr = r[row];
                    let ja = &mut b.ja[(2 * i + row) * k..(2 * i + row + 1) * k];
                    for (c, jc) in ja.iter_mut().enumerate() {
                        *jc = s * (rr[0] * bi[c] + rr[1] * bi[k + c] + rr[2] * bi[2 * k + c]);
                    }
                }
            }
            base.fill(0.0);
            for row in 0..2 * n {
                let ja = &b.ja[row * k..(row + 1) * k];
                for a in 0..k {
                    let ja_a = ja[a];
                    let dst = &mut base[a * k + a..(a + 1) * k];
                    for (d, jb) in dst.iter_mut().zip(&ja[a..]) {
                        *d += ja_a * jb;
                    }
                }
            }
        }
    }
    b.chol = base;
}

/// The Cholesky of `I + M` (dual) or `JaᵀJa + Λ` (primal) on the block [`build_base`]
/// left in `b.chol`; false if it is not positive definite.
#[inline(always)]
fn factor<const N: usize>(p: &Problem, b: &mut Bufs) -> bool {
    let sl = sys_len::<N>(p);
    match p.mode {
        Mode::Dual => {
            for i in 0..sl {
                b.chol[i * sl + i] += 1.0;
            }
        }
        Mode::Primal => {
            for i in 0..sl {
                b.chol[i * sl + i] += p.lambda / p.sigma2[i];
            }
        }
    }
    cholesky(&mut b.chol, sl)
}

/// `delta = Λ⁻¹·Jaᵀ·P·v` into `b.e` from `b.z = U⁻ᵀ·(…)·v`.
#[inline(always)]
fn coef_delta<const N: usize, S: pulp::Simd>(simd: S, p: &Problem, b: &mut Bufs, pose: &Pose) {
    let sl = sys_len::<N>(p);
    backward_s(simd, &b.chol, sl, &mut b.z);
    match p.mode {
        Mode::Dual => {
            let r = &pose.r;
            let d = pose.f / p.lambda;
            for i in 0..dim::<N>(p.n) {
                let s = d * p.sw[i];
                let (z0, z1) = (b.z[2 * i], b.z[2 * i + 1]);
                for a in 0..3 {
                    b.e[3 * i + a] = s * (r[0][a] * z0 + r[1][a] * z1);
                }
            }
        }
        Mode::Primal => b.e[..sl].copy_from_slice(&b.z),
    }
}

/// Algorithm 1 step (b): the ridge solve for the shape with the camera fixed; into `b.coef`.
#[inline(always)]
pub(super) fn shape_step<const N: usize, S: pulp::Simd>(
    simd: S,
    p: &Problem,
    b: &mut Bufs,
    pose: &Pose,
) {
    build_base::<N>(p, b, pose);
    // I + M and JaᵀJa + Λ are positive definite for λ > 0; a failure means non-finite input.
    if !factor::<N>(p, b) {
        b.coef.fill(f64::NAN);
        return;
    }
    let r = &pose.r;
    // q = −b̃ = √w·(f·R₁₂·m + t − u).
    for i in 0..dim::<N>(p.n) {
        let m = p.m[i];
        for k in 0..2 {
            let a = r[k][0] * m[0] + r[k][1] * m[1] + r[k][2] * m[2];
            b.v[(2 * i + k) * W + QCOL] = p.sw[i] * (pose.f * a + pose.t[k] - p.u[i][k]);
        }
    }
    // z = U⁻ᵀ·v (dual) or U⁻ᵀ·Jaᵀ·v (primal) for the single column q, contiguous.
    let sl = sys_len::<N>(p);
    match p.mode {
        Mode::Dual => {
            for (z, v) in b.z.iter_mut().zip(b.v.chunks_exact(W)) {
                *z = v[QCOL];
            }
        }
        Mode::Primal => {
            b.z.fill(0.0);
            for (ja, v) in b.ja.chunks_exact(sl).zip(b.v.chunks_exact(W)) {
                for (z, j) in b.z.iter_mut().zip(ja) {
                    *z += j * v[QCOL];
                }
            }
        }
    }
    forward1(&b.chol, sl, &mut b.z);
    coef_delta::<N, S>(simd, p, b, pose);
    let cl = coef_len::<N>(p);
    for (c, e) in b.coef.iter_mut().zip(&b.e[..cl]) {
        *c = -e;
    }
}

/// [`Problem::sys_len`] in a kernel compiled for `N` dual landmarks (see [`dim`]).
#[inline(always)]
fn sys_len<const N: usize>(p: &Problem) -> usize {
    if N == 0 { p.sys_len() } else { 2 * N }
}

/// [`Problem::coef_len`] in a kernel compiled for `N` dual landmarks.
#[inline(always)]
fn coef_len<const N: usize>(p: &Problem) -> usize {
    if N == 0 { p.coef_len() } else { 3 * N }
}
