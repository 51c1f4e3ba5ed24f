//! The minimisers of eq. 8 on a gathered [`Problem`]: Algorithm 1 ([`paper`]) and `Exact`'s
//! Newton steps on the pose with α eliminated ([`newton`], which the robust losses'
//! reweighting also runs).
//!
//! Both share one linear-algebra core, the shape block with the camera fixed:
//! `Ja = [√wᵢ·f·R₁₂·Bᵢ]` (2n × K) and `Λ = λ·diag(1/σ²)`. Its inverse is never formed:
//!
//! - dual (2n ≤ K): `P = (I + Ja·Λ⁻¹·Jaᵀ)⁻¹` via a Cholesky of the 2n × 2n matrix `I + M`,
//!   `Mᵢⱼ = (f²/λ)·√(wᵢwⱼ)·R₁₂·G₀ᵢⱼ·R₁₂ᵀ` (2 × 2 blocks);
//! - primal: `H = JaᵀJa + Λ` (K × K), `P = I − Ja·H⁻¹·Jaᵀ` (Woodbury: the same P).
//!
//! Algorithm 1's shape step (b) is `α = Λ⁻¹Jaᵀ·P·b̃` (dual) = `H⁻¹Jaᵀb̃` (primal); the
//! Newton matrix of the pose is `JpᵀPJp` plus the residual curvature ([`newton_matrix`]).

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{backward, backward_s, cholesky, dot, forward1, forward8, sym_matvec};
use crate::model_data::{Pose, rotation_second_derivatives};
use crate::problem::{Mode, Problem, dim, zeroed};

/// Number of pose parameters: ω (3), log f, t (2).
const NP: usize = 6;
/// Row width of the scratch matrices (the 6 pose columns, padded to 8 for SIMD).
const W: usize = 8;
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
    chol: Vec<f64>,
    /// Primal: Ja (2n × K).
    ja: Vec<f64>,
    /// Dual: R₁₂·G₀ rows of one landmark (2 × 3n).
    h: Vec<f64>,
    /// Residuals (2n).
    r: Vec<f64>,
    /// Row-major 2n × W: the pose Jacobian in columns 0..6.
    v: Vec<f64>,
    /// Row-major sys_len × W: U⁻ᵀ·v (dual) or U⁻ᵀ·Jaᵀ·v (primal).
    y: Vec<f64>,
    /// sys_len scratch.
    z: Vec<f64>,
    /// Newton: the curvature vectors cⱼ and G₀·cⱼ (NC × 3n each).
    cn: Vec<f64>,
    gcn: Vec<f64>,
    /// coef_len scratch.
    e: Vec<f64>,
    /// The instruction set [`paper`] and [`newton`] run with; None: the widest.
    pub isa: Option<crate::InstructionSet>,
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
fn shape_step<const N: usize, S: pulp::Simd>(simd: S, p: &Problem, b: &mut Bufs, pose: &Pose) {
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

/// Result of a minimiser run (the coefficients stay in `Bufs::coef`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outcome {
    pub pose: Pose,
    pub objective: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Algorithm 1 from α = 0. Returns the last iterate (coefficients in `b.coef`) and the
/// best-objective iterate (coefficients in `b.coefb`).
///
/// A failure in a later iteration (the affine camera of a degenerate configuration, a
/// non-finite objective) ends the loop without losing what came before: the last iterate
/// is then the last good one, and the best is the best finite one. Only when the very first
/// iteration fails is the fit an error.
pub(crate) fn paper(
    p: &Problem,
    b: &mut Bufs,
    iterations: usize,
    rel_tol: f64,
) -> Result<(Outcome, Outcome), crate::FitError> {
    struct K<'a>(&'a Problem, &'a mut Bufs, usize, f64);
    impl crate::isa::SingleKernel for K<'_> {
        type Output = Result<(Outcome, Outcome), crate::FitError>;
        #[inline(always)]
        fn run<S: pulp::Simd>(self, simd: S) -> Self::Output {
            // The usual rows (cafm13, cat9) compiled with their landmark count as a constant
            // (same bits).
            match (self.0.n, self.0.mode) {
                (13, Mode::Dual) => paper_kernel::<13, S>(simd, self.0, self.1, self.2, self.3),
                (9, Mode::Dual) => paper_kernel::<9, S>(simd, self.0, self.1, self.2, self.3),
                _ => paper_kernel::<0, S>(simd, self.0, self.1, self.2, self.3),
            }
        }
    }
    crate::isa::widest(b.isa, K(p, b, iterations, rel_tol))
}

/// [`paper`]'s body, compiled into the dispatched copy.
#[inline(always)]
fn paper_kernel<const N: usize, S: pulp::Simd>(
    simd: S,
    p: &Problem,
    b: &mut Bufs,
    iterations: usize,
    rel_tol: f64,
) -> Result<(Outcome, Outcome), crate::FitError> {
    b.coef.fill(0.0);
    b.x.copy_from_slice(&p.m);
    let mut best: Option<Outcome> = None;
    let mut last: Option<Outcome> = None;
    let mut prev = f64::INFINITY;
    for it in 1..=iterations {
        // (a) affine camera from the current 3D landmarks, decomposed into f, R, t.
        let cam = match cafm_affine::estimate(&b.x, &p.u, Some(&p.w))
            .and_then(|a| a.to_weak_perspective())
        {
            Ok(cam) => cam,
            Err(e) if last.is_none() => return Err(e.into()),
            // b.coef still holds the last good iterate's coefficients.
            Err(_) => break,
        };
        let pose = Pose::from_camera(&cam);
        // (b) shape with that camera, kept aside so a non-finite step can be undone.
        b.coeft.copy_from_slice(&b.coef);
        shape_step::<N, S>(simd, p, b, &pose);
        let mut x = std::mem::take(&mut b.x);
        let l = p.objective_n::<N>(&pose, &b.coef, &mut x);
        b.x = x;
        if !l.is_finite() {
            b.coef.copy_from_slice(&b.coeft);
            match last {
                None => return Err(crate::FitError::NotFinite),
                Some(_) => break,
            }
        }
        let out = Outcome {
            pose,
            objective: l,
            iterations: it,
            converged: (prev - l).abs() <= rel_tol * l,
        };
        prev = l;
        if best.is_none_or(|bo| l < bo.objective) {
            best = Some(out);
            b.coefb.copy_from_slice(&b.coef);
        }
        last = Some(out);
    }
    match (last, best) {
        (Some(l), Some(bst)) => Ok((l, bst)),
        // Only reachable with iterations = 0, which validation rejects.
        _ => Err(crate::FitError::NotFinite),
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

/// Residuals and pose Jacobian at (pose, b.x) into `b.r` and columns 0..6 of `b.v`.
#[inline(always)]
fn linearize<const N: usize>(p: &Problem, b: &mut Bufs, pose: &Pose) {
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
fn pose_gradient(b: &Bufs) -> ([f64; NP], [f64; NP]) {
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
fn scaled_gradient2<const N: usize>(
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

/// Damping at which `Exact` gives up on further trials: a step damped by μ·diag is shorter
/// than the undamped one by a factor of about μ, so at 1e16 it is below f64 resolution of
/// the parameters and no trial can change L.
pub(crate) const MAX_DAMPING: f64 = 1e16;
/// Added to each pivot of the 6 × 6 pose system so that a pose column that is identically
/// zero (e.g. a translation row with all weights zero) gives a zero step instead of a 0/0
/// pivot; far below any real curvature, so it changes no other step.
pub(crate) const PIVOT_FLOOR: f64 = 1e-300;
/// Largest ratio of successive relative decreases for which the linear-rate stop applies
/// (a steady, fast linear convergence; slower or erratic progress uses the plain test).
pub(crate) const MAX_RATE: f64 = 0.1;

/// The damping μ of [`newton`] and its stopping test on accepted steps; the lanes keep
/// one per lane.
///
/// Nielsen's gain-ratio rule on accepted steps, with Marquardt's factors: at most ÷10 after
/// a step the model predicted well (Nielsen: ÷3), ×10 after a rejection (Nielsen: ×2, ×4,
/// ×8, …). The rows that need damping at all are those whose first Newton steps from
/// Algorithm 1's iterate overshoot (L up 1.5–100×); Nielsen's factors took three
/// rejections to find a step and then four shrinking, over-damped steps to shed μ. On the
/// bench's 10,000 released-model rows: 6.53 → 6.11 iterations per row.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Damping {
    pub mu: f64,
    /// Relative decrease of the previous accepted step (for the linear-rate stop).
    prev_rel: f64,
}

impl Damping {
    pub fn new(mu0: f64) -> Self {
        Self {
            mu: mu0,
            prev_rel: f64::INFINITY,
        }
    }

    /// An accepted step from L = `l` to `lt`, the model having predicted `pred`: updates
    /// μ; true when the fit has converged.
    pub fn accept(&mut self, l: f64, lt: f64, pred: f64, rel_tol: f64) -> bool {
        let rho = if l > pred { (l - lt) / (l - pred) } else { 1.0 };
        let rel = (l - lt) / l;
        self.mu *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(0.1);
        // Near the minimum successive decreases shrink by a steady ratio ρ (Gauss–Newton:
        // linearly; Newton: faster, so this only errs on the safe side), and the whole
        // remaining decrease is about rel·ρ/(1−ρ). Stopping when that is below a third of
        // the tolerance (margin for the rate's drift) saves the step that would only
        // confirm it.
        let rate = rel / self.prev_rel;
        let settled = self.prev_rel.is_finite() && rate <= MAX_RATE;
        if rel <= rel_tol || (settled && 3.0 * rel * rate / (1.0 - rate) <= rel_tol) {
            return true;
        }
        self.prev_rel = rel;
        false
    }

    /// A rejected (or impossible) step: raises μ; false once no trial can change L.
    pub fn reject(&mut self) -> bool {
        self.mu *= 10.0;
        !(self.mu >= MAX_DAMPING || self.mu.is_nan())
    }
}

/// Initial damping of [`newton`]: its steps are accurate from Algorithm 1's first iterate
/// on (ρ ≈ 1 on the released model), so μ only guards against an indefinite Hessian far
/// from the minimum.
pub(crate) const NEWTON_MU0: f64 = 1e-3;
/// Rotation and log f: the pose parameters whose second derivatives couple with α.
pub(crate) const NC: usize = 4;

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

/// The Newton matrix of the reduced objective `½L(p, α*(p))` for [`newton`], upper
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
fn newton_matrix<const N: usize>(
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

/// `Exact`'s minimiser: Newton's method on the pose by variable projection.
///
/// The shape enters eq. 8 linearly, so for a pose p the best shape α*(p) is Algorithm 1's
/// ridge step (b) and eq. 8 is a function of the six pose parameters alone (Golub–Pereyra).
/// Each iteration takes the exact Hessian of that reduced objective ([`newton_matrix`]:
/// the pose–α curvature that Gauss–Newton drops), damped Levenberg–Marquardt style
/// (`μ·diag(JpᵀJp)`, for the rare indefinite start), and evaluates a trial pose through one
/// shape step, whose factor the next linearisation reuses. Convergence is quadratic where
/// the joint Gauss–Newton / Levenberg–Marquardt this replaced was linear: on the released
/// model from Algorithm 1's first iterate, 4–6 steps against 8–11 from its tenth.
///
/// `b.coef` and `b.x` must hold α*(start.pose) and its shape, and `b.chol` the factor at
/// that pose, as Algorithm 1's last iterate leaves them (`fresh_start` false); otherwise
/// they are recomputed.
pub(crate) fn newton(
    p: &Problem,
    b: &mut Bufs,
    start: &Outcome,
    fresh_start: bool,
    max_iter: usize,
    rel_tol: f64,
    grad_tol: f64,
) -> Outcome {
    struct K<'a>(
        &'a Problem,
        &'a mut Bufs,
        &'a Outcome,
        bool,
        usize,
        f64,
        f64,
    );
    impl crate::isa::SingleKernel for K<'_> {
        type Output = Outcome;
        #[inline(always)]
        fn run<S: pulp::Simd>(self, simd: S) -> Outcome {
            let Self(p, b, start, fresh, max_iter, rel_tol, grad_tol) = self;
            // As in `paper`.
            match (p.n, p.mode) {
                (13, Mode::Dual) => {
                    newton_kernel::<13, S>(simd, p, b, start, fresh, max_iter, rel_tol, grad_tol)
                }
                (9, Mode::Dual) => {
                    newton_kernel::<9, S>(simd, p, b, start, fresh, max_iter, rel_tol, grad_tol)
                }
                _ => newton_kernel::<0, S>(simd, p, b, start, fresh, max_iter, rel_tol, grad_tol),
            }
        }
    }
    crate::isa::widest(
        b.isa,
        K(p, b, start, fresh_start, max_iter, rel_tol, grad_tol),
    )
}

/// [`newton`]'s body, compiled into the dispatched copy.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "newton's arguments, plus the instruction set"
)]
fn newton_kernel<const N: usize, S: pulp::Simd>(
    simd: S,
    p: &Problem,
    b: &mut Bufs,
    start: &Outcome,
    fresh_start: bool,
    max_iter: usize,
    rel_tol: f64,
    grad_tol: f64,
) -> Outcome {
    let mut pose = start.pose;
    let mut l = start.objective;
    if fresh_start {
        shape_step::<N, S>(simd, p, b, &pose);
        let mut x = std::mem::take(&mut b.x);
        l = p.objective_n::<N>(&pose, &b.coef, &mut x);
        b.x = x;
    }
    let mut damping = Damping::new(NEWTON_MU0);
    let mut fresh = true;
    let mut diag = [0.0; NP];
    let mut g = [0.0; NP];
    let mut h = [0.0; NP * NP];
    let mut iterations = 0;
    let mut converged = false;
    while iterations < max_iter {
        if fresh {
            linearize::<N>(p, b, &pose);
            (g, diag) = pose_gradient(b);
            let bound = grad_tol * grad_tol * l;
            if l <= 0.0 || scaled_gradient2::<N>(p, b, &pose, &g, &diag, bound) <= bound {
                converged = true;
                break;
            }
            h = newton_matrix::<N>(p, b, &pose, &g);
            fresh = false;
        }
        iterations += 1;
        let step = newton_step(&h, &g, &diag, damping.mu).map(|(dp, q)| (dp, l + q));
        // The Newton decrement: the model's whole remaining decrease.
        if let Some((_, pred)) = step
            && l - pred <= rel_tol * l
        {
            converged = true;
            break;
        }
        // (A `match`, not `Option::map`: a closure would be compiled outside the
        // dispatched copy, and this is half of the work.)
        let trial = match step {
            Some((dp, pred)) => {
                let new_pose = pose.step(&dp);
                std::mem::swap(&mut b.coef, &mut b.coeft);
                shape_step::<N, S>(simd, p, b, &new_pose);
                let mut xt = std::mem::take(&mut b.xt);
                let lt = p.objective_n::<N>(&new_pose, &b.coef, &mut xt);
                b.xt = xt;
                Some((new_pose, lt, pred))
            }
            None => None,
        };
        let accepted = match trial {
            Some((new_pose, lt, pred)) if lt < l => {
                std::mem::swap(&mut b.x, &mut b.xt);
                pose = new_pose;
                let done = damping.accept(l, lt, pred, rel_tol);
                l = lt;
                fresh = true;
                if done {
                    converged = true;
                    break;
                }
                true
            }
            Some(_) => {
                // Rejected: the coefficients at the current pose come back.
                std::mem::swap(&mut b.coef, &mut b.coeft);
                false
            }
            None => false,
        };
        if !accepted && !damping.reject() {
            break;
        }
    }
    Outcome {
        pose,
        objective: l,
        iterations,
        converged,
    }
}

/// The damped Newton step `δp = −(H + μ·diag)⁻¹·g` and the quadratic model's change
/// `2gᵀδp + δpᵀHδp` (of L, so twice that of ½L); None if the damped matrix is not
/// positive definite or δp is not finite.
pub(crate) fn newton_step(
    h: &[f64; NP * NP],
    g: &[f64; NP],
    diag: &[f64; NP],
    mu: f64,
) -> Option<([f64; NP], f64)> {
    let mut s = *h;
    let mut dp = [0.0; NP];
    for a in 0..NP {
        s[a * NP + a] += mu * diag[a] + PIVOT_FLOOR;
        dp[a] = -g[a];
    }
    if !cholesky(&mut s, NP) {
        return None;
    }
    forward1(&s, NP, &mut dp);
    backward(&s, NP, &mut dp);
    if dp.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // 2gᵀδ + δᵀHδ with the undamped H (upper triangle).
    let mut q = 0.0;
    for a in 0..NP {
        let mut hd = 0.0;
        for c in 0..NP {
            let (lo, hi) = if a <= c { (a, c) } else { (c, a) };
            hd += h[lo * NP + hi] * dp[c];
        }
        q += dp[a] * (2.0 * g[a] + hd);
    }
    Some((dp, q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model_data::ModelData;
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
