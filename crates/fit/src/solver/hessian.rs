//! The Newton system of `Exact` at one pose: residuals and pose Jacobian, the gradient
//! and its scaled norm (the stopping test), the residual curvature, and the exact
//! Hessian of the reduced objective `L(p, α*(p))`.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{dot, forward8, sym_matvec};
use crate::model_data::{NC, NP, Pose, rotation_second_derivatives};
use crate::problem::{Mode, Problem, dim};

use super::shape::{Bufs, W};

/// Residuals and pose Jacobian at (pose, b.x) into `b.r` and columns 0..6 of `b.v`.
#[inline(always)]
pub(super) fn linearize<const N: usize>(p: &Problem, b: &mut Bufs, pose: &Pose) {
    let (f, r, t) = (pose.f, &pose.r, pose.t);
    for i in 0..dim::<N>(p.n) {
        let x = b.x[i];
        let s = p.sw[i];
        for k in 0..2 {
            let rk = r[k];
            let a = rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2];
            let row = 2 * i + k;
            b.r[row] = s * (f * a + t[k] - p.u[i][k]);
            let sf = s * f;
            let v = &mut b.v[row * W..row * W + NP];
            // ∂/∂ω of R_k·exp([ω]×)·X at 0 is X × R_k.
            v[0] = sf * (x[1] * rk[2] - x[2] * rk[1]);
            v[1] = sf * (x[2] * rk[0] - x[0] * rk[2]);
            v[2] = sf * (x[0] * rk[1] - x[1] * rk[0]);
            v[3] = sf * a;
            v[4] = if k == 0 { s } else { 0.0 };
            v[5] = if k == 1 { s } else { 0.0 };
        }
    }
}

/// Pose gradient `Jpᵀr` and `diag(JpᵀJp)`.
#[inline(always)]
pub(super) fn pose_gradient(b: &Bufs) -> ([f64; NP], [f64; NP]) {
    let mut g = [0.0; NP];
    let mut d = [0.0; NP];
    for (v, r) in b.v.chunks_exact(W).zip(&b.r) {
        for a in 0..NP {
            g[a] += v[a] * r;
            d[a] += v[a] * v[a];
        }
    }
    (g, d)
}

/// Squared scaled gradient `Σ g_p²/diag(JpᵀJp) + g_αᵀΛ⁻¹g_α` at the linearisation point,
/// or just a value above `bound` once the pose part alone exceeds it (the α part costs a
/// 3n × 3n product and is only needed when the test can pass).
#[inline(always)]
pub(super) fn scaled_gradient2<const N: usize>(
    p: &Problem,
    b: &mut Bufs,
    pose: &Pose,
    g: &[f64; NP],
    diag: &[f64; NP],
    bound: f64,
) -> f64 {
    let n2 = 2 * dim::<N>(p.n);
    let mut s = 0.0;
    for (g, &d) in g.iter().zip(diag) {
        if d > 0.0 {
            s += g * g / d;
        }
    }
    if s > bound {
        return s;
    }
    match p.mode {
        Mode::Dual => {
            // g_α = Bᵀ·(λc + e_r), e_r,i = f·√wᵢ·R₁₂ᵀ·rᵢ, so g_αᵀΛ⁻¹g_α = vᵀG₀v/λ.
            let n3 = 3 * dim::<N>(p.n);
            let r = &pose.r;
            for i in 0..dim::<N>(p.n) {
                let sf = pose.f * p.sw[i];
                for a in 0..3 {
                    b.e[3 * i + a] = p.lambda * b.coef[3 * i + a]
                        + sf * (r[0][a] * b.r[2 * i] + r[1][a] * b.r[2 * i + 1]);
                }
            }
            // G₀·v into b.gcn (free here: `curvature` refills it).
            let gv = &mut b.gcn;
            sym_matvec::<1, 8, false>(&p.g0, n3, &b.e[..n3], |_, row, v| gv[row] = v);
            let mut q = 0.0;
            for row in 0..n3 {
                q += b.e[row] * b.gcn[row];
            }
            s + q / p.lambda
        }
        Mode::Primal => {
            let k = p.k;
            let mut q = 0.0;
            for a in 0..k {
                let mut g = p.lambda * b.coef[a] / p.sigma2[a];
                for row in 0..n2 {
                    g += b.ja[row * k + a] * b.r[row];
                }
                q += g * g * p.sigma2[a] / p.lambda;
            }
            s + q
        }
    }
}

/// Landmark-space vectors of the residual curvature, at (pose, `b.x`, `b.r`): into `b.cn`
/// ([`NC`] rows of 3n) the vectors cⱼ of `C = ∂²(½‖r‖²)/∂p∂α = cᵀ·B` for the three
/// rotation parameters and log f, and (dual) into `b.gcn` their products `G₀·cⱼ`; returns the
/// pose block E of `∂²(½‖r‖²)/∂p²` beyond JpᵀJp (upper triangle, 6 × 6; `g = Jpᵀr`).
#[inline(always)]
fn curvature<const N: usize>(
    p: &Problem,
    b: &mut Bufs,
    pose: &Pose,
    g: &[f64; NP],
) -> [f64; NP * NP] {
    let n = dim::<N>(p.n);
    let n3 = 3 * n;
    let (f, r) = (pose.f, &pose.r);
    let mut e = [0.0; NP * NP];
    for i in 0..n {
        let sf = f * p.sw[i];
        let x = b.x[i];
        let mut c = [[0.0; 3]; NC];
        for k in 0..2 {
            let rk = r[k];
            let rr = sf * b.r[2 * i + k];
            // ∂rₖ/∂ωⱼ = √w·f·(Rₖ × eⱼ)·X and ∂rₖ/∂log f = √w·f·Rₖ·X, both linear in X = m + Bα.
            let cols = [
                [0.0, rk[2], -rk[1]],
                [-rk[2], 0.0, rk[0]],
                [rk[1], -rk[0], 0.0],
                rk,
            ];
            for (cj, col) in c.iter_mut().zip(&cols) {
                for a in 0..3 {
                    cj[a] += rr * col[a];
                }
            }
            let d2 = rotation_second_derivatives(&rk, &x);
            for j in 0..3 {
                for l in j..3 {
                    e[j * NP + l] += rr * d2[j][l];
                }
            }
        }
        for j in 0..NC {
            b.cn[j * n3 + 3 * i..j * n3 + 3 * i + 3].copy_from_slice(&c[j]);
        }
    }
    // f multiplies the projection: ∂²r/∂ωⱼ∂log f = ∂r/∂ωⱼ and ∂²r/∂(log f)² = ∂r/∂log f.
    for j in 0..NC {
        e[j * NP + 3] += g[j];
    }
    if p.mode == Mode::Dual {
        // G₀·cⱼ for the rotations, together.
        let gcn = &mut b.gcn;
        sym_matvec::<3, 4, true>(&p.g0, n3, &b.cn[..3 * n3], |j, row, v| {
            gcn[j * n3 + row] = v
        });
        // log f: c₃ = Dᵀr, and at α = α*(p) (zero α-gradient, Bᵀ(Dᵀr) = −λΛ⁻¹α)
        // G₀·Dᵀr = −λ(X − m).
        for i in 0..n {
            for a in 0..3 {
                b.gcn[3 * n3 + 3 * i + a] = -p.lambda * (b.x[i][a] - p.m[i][a]);
            }
        }
    }
    e
}

/// `G[a][c] = v_aᵀ·P·v_c` for the 6 pose columns (lower triangle filled).
#[inline(always)]
fn gram_all(p: &Problem, b: &Bufs) -> [[f64; W]; W] {
    let mut g = [[0.0; W]; W];
    // Whole rows of the outer products (the entries above the diagonal are computed and
    // not used): W-wide vector operations, each entry summed over the rows in order.
    for y in b.y.chunks_exact(W) {
        let y: &[f64; W] = y.try_into().expect("W columns");
        for a in 0..NP {
            for c in 0..W {
                g[a][c] += y[a] * y[c];
            }
        }
    }
    if p.mode == Mode::Primal {
        for a in 0..NP {
            for c in 0..=a {
                g[a][c] = -g[a][c];
            }
        }
        for v in b.v.chunks_exact(W) {
            for a in 0..NP {
                for c in 0..=a {
                    g[a][c] += v[a] * v[c];
                }
            }
        }
    }
    g
}

/// The Newton matrix of the reduced objective `½L(p, α*(p))` for [`newton`](super::exact::newton), upper
/// triangle, from the linearisation in `b` (gradient `g = Jpᵀr`); the projection `b.y` is
/// left for nothing else.
///
/// With α eliminated its Hessian is `L_pp − L_pα·L_αα⁻¹·L_αp` with `L_pp = JpᵀJp + E`,
/// `L_pα = JpᵀJa + C` and `L_αα = JaᵀJa + λΛ⁻¹` (r is linear in α, so `L_αα` has no
/// curvature term). By Woodbury, with `P = (I + Ja·Λ·Jaᵀ/λ)⁻¹` (the shape block's factor)
/// and `h = D·G₀·c/λ` (D the 2n × 3n blocks `√wᵢ·f·R₁₂`, so `Ja = D·B`), this is
/// `(Jp − h)ᵀ·P·(Jp − h) + E − cᵀ·G₀·c/λ`: the Gauss–Newton Schur complement `JpᵀPJp`
/// with the Jacobian columns of rotation and log f shifted by h, plus two small blocks. The primal path (K × K factor of `L_αα` at hand) forms the first form directly,
/// which has no 1/λ terms to cancel when λ is small.
#[inline(always)]
pub(super) fn newton_matrix<const N: usize>(
    p: &Problem,
    b: &mut Bufs,
    pose: &Pose,
    g: &[f64; NP],
) -> [f64; NP * NP] {
    let mut s = curvature::<N>(p, b, pose, g);
    let n = dim::<N>(p.n);
    let n3 = 3 * n;
    match p.mode {
        Mode::Dual => {
            for j in 0..NC {
                for l in j..NC {
                    let cg = dot(&b.cn[j * n3..(j + 1) * n3], &b.gcn[l * n3..(l + 1) * n3]);
                    s[j * NP + l] -= cg / p.lambda;
                }
            }
            let r = &pose.r;
            for i in 0..n {
                let d = pose.f * p.sw[i] / p.lambda;
                for k in 0..2 {
                    let rk = r[k];
                    let row = 2 * i + k;
                    for j in 0..NC {
                        let gj = &b.gcn[j * n3 + 3 * i..j * n3 + 3 * i + 3];
                        b.v[row * W + j] -= d * (rk[0] * gj[0] + rk[1] * gj[1] + rk[2] * gj[2]);
                    }
                }
            }
            // y = U⁻ᵀ·(Jp − h).
            for (y, v) in b.y.chunks_exact_mut(W).zip(b.v.chunks_exact(W)) {
                y[..NP].copy_from_slice(&v[..NP]);
            }
            forward8::<NP>(&b.chol, 2 * n, &mut b.y);
        }
        Mode::Primal => {
            // Directly: `y = U⁻ᵀ·(Jaᵀ·Jp + Cᵀ)` with Cᵀ's columns Bᵀcⱼ, so that the Gram
            // below is `JpᵀJp − (JpᵀJa + C)·L_αα⁻¹·(JaᵀJp + Cᵀ)` (no 1/λ terms to cancel).
            let k = p.k;
            for y in b.y.chunks_exact_mut(W) {
                y[..NP].fill(0.0);
            }
            for (ja, v) in b.ja.chunks_exact(k).zip(b.v.chunks_exact(W)) {
                for (y, &jv) in b.y.chunks_exact_mut(W).zip(ja) {
                    for (yc, vc) in y[..NP].iter_mut().zip(&v[..NP]) {
                        *yc += jv * vc;
                    }
                }
            }
            for row in 0..n3 {
                let br = &p.bp[row * k..(row + 1) * k];
                for j in 0..NC {
                    let cv = b.cn[j * n3 + row];
                    for (y, bv) in b.y.chunks_exact_mut(W).zip(br) {
                        y[j] += bv * cv;
                    }
                }
            }
            forward8::<NP>(&b.chol, k, &mut b.y);
        }
    }
    let gm = gram_all(p, b);
    for a in 0..NP {
        for c in 0..=a {
            s[c * NP + a] += gm[a][c];
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model_data::ModelData;
    use crate::solver::paper::paper;
    use crate::solver::shape::shape_step;
    use cafm_model::{Landmark, LandmarkScheme, MorphableModel, Provenance};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random model (200 vertices, K = 20) and a scheme of `count` random vertices.
    fn setup(count: usize, seed: u64) -> (ModelData, Vec<Option<[f64; 2]>>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (v, k) = (200, 20);
        let mean: Vec<[f64; 3]> = (0..v)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        let basis: Vec<f64> = (0..3 * v * k)
            .map(|_| rng.random_range(-0.3..0.3))
            .collect();
        let sigma: Vec<f64> = (0..k).map(|_| rng.random_range(0.5..0.8)).collect();
        let provenance = Provenance {
            description: "solver test".into(),
            path: None,
            sha256: None,
        };
        let model = MorphableModel::new(mean, basis, sigma, vec![[0, 1, 2]], provenance).unwrap();
        let scheme = LandmarkScheme {
            name: "test".into(),
            landmarks: (0..count)
                .map(|i| Landmark {
                    name: format!("v{i}"),
                    weights: vec![((i * 7 % v) as u32, 1.0)],
                })
                .collect(),
        };
        let md = ModelData::new(model.landmark_basis(&scheme).unwrap());
        // A face about 100 px wide seen obliquely, then moved by up to 8 px: the residuals
        // at the minimum are pixels, so the curvature terms matter.
        let (c, s) = (0.8f64.cos(), 0.8f64.sin());
        let pts = md
            .mean
            .iter()
            .map(|m| {
                let x = 50.0 * (c * m[0] + s * m[2]) + 200.0 + rng.random_range(-8.0..8.0);
                let y = 50.0 * m[1] + 150.0 + rng.random_range(-8.0..8.0);
                Some([x, y])
            })
            .collect();
        (md, pts)
    }

    /// The reduced objective L(p, α*(p)) at `pose.step(d)`.
    fn reduced(p: &Problem, b: &mut Bufs, pose: &Pose, d: &[f64; NP]) -> f64 {
        let ps = pose.step(d);
        shape_step::<0, _>(pulp::Scalar::new(), p, b, &ps);
        let mut xt = std::mem::take(&mut b.xt);
        let v = p.objective_n::<0>(&ps, &b.coef, &mut xt);
        b.xt = xt;
        v
    }

    /// `newton_matrix` is the Hessian of ½·L(p, α*(p)) and `Jpᵀr` its gradient, against
    /// central finite differences of the reduced objective itself, in both modes.
    #[test]
    fn newton_matrix_is_the_reduced_hessian() {
        for (count, mode, lambda) in [
            (13, Mode::Dual, 3000.0),
            (13, Mode::Dual, 1.0),
            (40, Mode::Primal, 3000.0),
            (40, Mode::Primal, 1e-3),
        ] {
            let (md, pts) = setup(count, count as u64);
            let mut p = Problem::default();
            p.setup(&md, &pts, &vec![1.0; count], lambda, Some(mode));
            assert_eq!(p.mode, mode);
            let mut b = Bufs::default();
            b.resize(&p);
            let (last, _) = paper(&p, &mut b, 1, 0.0).unwrap();
            // Off the minimum: Algorithm 1's first iterate.
            let pose = last.pose;
            let mut fd_b = b.clone();
            linearize::<0>(&p, &mut b, &pose);
            let (g, _) = pose_gradient(&b);
            let h = newton_matrix::<0>(&p, &mut b, &pose, &g);
            let step = 1e-4;
            let mut worst: f64 = 0.0;
            let scale = (0..NP).map(|a| h[a * NP + a].abs()).fold(0.0, f64::max);
            for j in 0..NP {
                let mut d = [0.0; NP];
                d[j] = step;
                let up = reduced(&p, &mut fd_b, &pose, &d);
                d[j] = -step;
                let down = reduced(&p, &mut fd_b, &pose, &d);
                let gfd = (up - down) / (4.0 * step);
                assert!(
                    (gfd - g[j]).abs() <= 1e-6 * g.iter().fold(1.0f64, |m, v| m.max(v.abs())),
                    "{mode:?} λ = {lambda}: gradient {j}: {gfd} vs {}",
                    g[j]
                );
                for l in j..NP {
                    let mut v = 0.0;
                    for (sj, sl, w) in [
                        (1.0, 1.0, 1.0),
                        (1.0, -1.0, -1.0),
                        (-1.0, 1.0, -1.0),
                        (-1.0, -1.0, 1.0),
                    ] {
                        let mut d = [0.0; NP];
                        d[j] += sj * step;
                        d[l] += sl * step;
                        v += w * reduced(&p, &mut fd_b, &pose, &d);
                    }
                    let fd = v / (8.0 * step * step);
                    worst = worst.max((fd - h[j * NP + l]).abs() / scale);
                }
            }
            assert!(
                worst < 1e-5,
                "{mode:?} λ = {lambda}: worst relative error {worst:e}"
            );
        }
    }
}
