//! The full Jacobian of eq. 8 over `(ω, log f, t, α)` for one image, and dense
//! symmetric positive definite solves on it: the Laplace posterior and the block-arrow
//! group solver need the α block explicitly (K columns), which the hot single-fit path
//! never forms.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{backward, cholesky, dot, forward1};
use crate::model_data::{ModelData, NP, Pose};

/// One image's present landmarks (positive weight), gathered.
#[derive(Debug, Clone, Default)]
pub(crate) struct Image {
    pub idx: Vec<usize>,
    pub u: Vec<[f64; 2]>,
    pub w: Vec<f64>,
}

impl Image {
    /// Landmarks with a point and a positive weight (`weights[i] · extra[i]`).
    pub fn gather(points: &[Option<[f64; 2]>], weights: &[f64], extra: Option<&[f64]>) -> Self {
        let mut im = Image::default();
        for (i, (p, &w)) in points.iter().zip(weights).enumerate() {
            let w = w * extra.map_or(1.0, |e| e[i]);
            if let Some(p) = p
                && w > 0.0
            {
                im.idx.push(i);
                im.u.push(*p);
                im.w.push(w);
            }
        }
        im
    }
}

/// `Xᵢ = mᵢ + Bᵢα` of scheme landmark `i`.
pub(crate) fn landmark(md: &ModelData, i: usize, alpha: &[f64]) -> [f64; 3] {
    let k = md.k;
    let mut x = md.mean[i];
    for (a, xa) in x.iter_mut().enumerate() {
        *xa += dot(&md.basis[(3 * i + a) * k..(3 * i + a + 1) * k], alpha);
    }
    x
}

/// The data term `Σ wᵢ‖f·R₁₂·Xᵢ + t − uᵢ‖²` of one image.
pub(crate) fn data_term(md: &ModelData, im: &Image, pose: &Pose, alpha: &[f64]) -> f64 {
    let mut s = 0.0;
    for (j, &i) in im.idx.iter().enumerate() {
        let x = landmark(md, i, alpha);
        for k in 0..2 {
            let rk = pose.r[k];
            let d = pose.f * (rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2]) + pose.t[k] - im.u[j][k];
            s += im.w[j] * d * d;
        }
    }
    s
}

/// The regulariser `λ Σ (αⱼ/σⱼ)²`.
pub(crate) fn prior(md: &ModelData, lambda: f64, alpha: &[f64]) -> f64 {
    lambda
        * alpha
            .iter()
            .zip(&md.sigma2)
            .map(|(a, s2)| a * a / s2)
            .sum::<f64>()
}

/// Residuals `√wᵢ(f·R₁₂·Xᵢ + t − uᵢ)` into `r` (2n) and their Jacobian into `j`
/// (2n × (6 + K), row-major; columns ω, log f, t, α; ω perturbs `R ← R·exp([ω]×)`).
pub(crate) fn jacobian(
    md: &ModelData,
    im: &Image,
    pose: &Pose,
    alpha: &[f64],
    r: &mut Vec<f64>,
    j: &mut Vec<f64>,
) {
    let (k, n) = (md.k, im.idx.len());
    let d = NP + k;
    r.clear();
    r.resize(2 * n, 0.0);
    j.clear();
    j.resize(2 * n * d, 0.0);
    for (l, &i) in im.idx.iter().enumerate() {
        let x = landmark(md, i, alpha);
        let s = im.w[l].sqrt();
        let b = &md.basis[3 * i * k..(3 * i + 3) * k];
        for c in 0..2 {
            let rk = pose.r[c];
            let a = rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2];
            let row = 2 * l + c;
            r[row] = s * (pose.f * a + pose.t[c] - im.u[l][c]);
            let sf = s * pose.f;
            let v = &mut j[row * d..(row + 1) * d];
            // ∂/∂ω of R_k·exp([ω]×)·X at 0 is X × R_k.
            v[0] = sf * (x[1] * rk[2] - x[2] * rk[1]);
            v[1] = sf * (x[2] * rk[0] - x[0] * rk[2]);
            v[2] = sf * (x[0] * rk[1] - x[1] * rk[0]);
            v[3] = sf * a;
            v[4] = if c == 0 { s } else { 0.0 };
            v[5] = if c == 1 { s } else { 0.0 };
            for q in 0..k {
                v[NP + q] = sf * (rk[0] * b[q] + rk[1] * b[k + q] + rk[2] * b[2 * k + q]);
            }
        }
    }
}

/// Adds to `h` (d × d, full, from [`accumulate`]) the residual curvature of one image,
/// `Σ rᵢ·∂²rᵢ`, so that it becomes the exact Hessian of ½ × the image's data term (as
/// `solver::curvature`, over the full α): the pose block E (rotation–rotation from
/// `exp([ω]×)`'s second-order term; rotation–log f and log f–log f equal to the gradient
/// `g = jᵀr`, as f multiplies the projection) and the pose–α block `C = cᵀ·B` (r is linear
/// in α, so there is no α–α term). `r` are the residuals of [`jacobian`] at the same point.
pub(crate) fn add_curvature(
    md: &ModelData,
    im: &Image,
    pose: &Pose,
    alpha: &[f64],
    r: &[f64],
    g: &[f64],
    h: &mut [f64],
) {
    const NC: usize = 4;
    let k = md.k;
    let d = NP + k;
    let mut e = [[0.0; NP]; NP];
    let mut c = vec![[0.0; NC]; k];
    for (l, &i) in im.idx.iter().enumerate() {
        let x = landmark(md, i, alpha);
        let sf = im.w[l].sqrt() * pose.f;
        let mut q = [0.0; 3];
        for comp in 0..2 {
            let rk = pose.r[comp];
            let rr = sf * r[2 * l + comp];
            for a in 0..3 {
                q[a] += rr * rk[a];
            }
            let d2 = crate::model_data::rotation_second_derivatives(&rk, &x);
            for j in 0..3 {
                for m in j..3 {
                    e[j][m] += rr * d2[j][m];
                }
            }
        }
        // cⱼ = q × eⱼ for the rotations (Σ rr·(Rₖ × eⱼ)), q itself for log f.
        let cv = [
            [0.0, q[2], -q[1]],
            [-q[2], 0.0, q[0]],
            [q[1], -q[0], 0.0],
            q,
        ];
        let b = &md.basis[3 * i * k..(3 * i + 3) * k];
        for (a, ca) in c.iter_mut().enumerate() {
            for j in 0..NC {
                ca[j] += cv[j][0] * b[a] + cv[j][1] * b[k + a] + cv[j][2] * b[2 * k + a];
            }
        }
    }
    for j in 0..NC {
        e[j][3] += g[j];
    }
    for j in 0..NP {
        for m in j..NP {
            h[j * d + m] += e[j][m];
            if m != j {
                h[m * d + j] += e[j][m];
            }
        }
    }
    for (a, ca) in c.iter().enumerate() {
        for j in 0..NC {
            h[j * d + NP + a] += ca[j];
            h[(NP + a) * d + j] += ca[j];
        }
    }
}

/// `h += jᵀj` (d × d, full), `g += jᵀr`.
pub(crate) fn accumulate(j: &[f64], r: &[f64], d: usize, h: &mut [f64], g: &mut [f64]) {
    for (row, &rv) in j.chunks_exact(d).zip(r) {
        for a in 0..d {
            let ja = row[a];
            if ja == 0.0 {
                continue;
            }
            g[a] += ja * rv;
            let dst = &mut h[a * d..(a + 1) * d];
            for (hv, jb) in dst.iter_mut().zip(row) {
                *hv += ja * jb;
            }
        }
    }
}

/// A Cholesky factor of a symmetric positive definite matrix (the layout of
/// [`crate::linalg::cholesky`]).
#[derive(Debug, Clone)]
pub(crate) struct Spd {
    u: Vec<f64>,
    n: usize,
}

impl Spd {
    /// Factors the n × n row-major symmetric `a` (upper triangle read); None if not
    /// positive definite.
    pub fn factor(a: &[f64], n: usize) -> Option<Self> {
        let mut u = a[..n * n].to_vec();
        // The factor is the upper triangle; the kernel leaves the lower one unspecified.
        let finite =
            |u: &[f64]| (0..n).all(|i| u[i * n + i..(i + 1) * n].iter().all(|v| v.is_finite()));
        (cholesky(&mut u, n) && finite(&u)).then_some(Self { u, n })
    }

    /// `x ← A⁻¹x`.
    pub fn solve(&self, x: &mut [f64]) {
        forward1(&self.u, self.n, x);
        backward(&self.u, self.n, x);
    }

    /// A⁻¹ (n × n, row-major, symmetrised).
    pub fn inverse(&self) -> Vec<f64> {
        let n = self.n;
        let mut inv = vec![0.0; n * n];
        let mut col = vec![0.0; n];
        for c in 0..n {
            col.fill(0.0);
            col[c] = 1.0;
            self.solve(&mut col);
            for r in 0..n {
                inv[r * n + c] = col[r];
            }
        }
        for r in 0..n {
            for c in 0..r {
                let m = 0.5 * (inv[r * n + c] + inv[c * n + r]);
                inv[r * n + c] = m;
                inv[c * n + r] = m;
            }
        }
        inv
    }
}
