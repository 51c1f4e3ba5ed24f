use crate::{AffineCamera, AffineError};

/// Smallest number of correspondences the solver accepts: an affine camera has 8 degrees
/// of freedom and each correspondence gives 2 equations.
pub const MIN_POINTS: usize = 4;

/// Coplanarity threshold: the 3D points are rejected as degenerate when the smallest
/// eigenvalue of their normalised weighted scatter matrix is at most `COPLANAR_TOL` times the
/// largest, i.e. when their extent across the thinnest direction is below
/// `√COPLANAR_TOL = 1e-5` of their extent along the widest.
///
/// The least-squares solution's relative error grows like `ε_mach / ratio` (normal
/// equations), so this bound keeps it below ~1e-6 even at the threshold.
pub const COPLANAR_TOL: f64 = 1e-10;

/// Coincidence threshold: the 3D (2D) points are rejected when their weighted mean distance
/// from their centroid is at most `COINCIDENT_TOL` times the magnitude of the coordinates
/// (largest centroid component plus that distance). Below it, the centred coordinates are
/// mostly rounding noise.
pub const COINCIDENT_TOL: f64 = 1e-10;

/// Symmetric 3×3 matrix as its upper triangle `[s00, s01, s02, s11, s12, s22]`.
type Sym3 = [f64; 6];

/// Eigenvalues of a symmetric 3×3 matrix, ascending (closed form of O. K. Smith 1961).
///
/// Fast, but the two eigenvalues that coincide at a repeated root are only accurate to
/// ~√ε·‖S‖ (acos is ill-conditioned near ±1): used only to decide clear cases, see
/// [`RECHECK_RATIO`].
fn sym3_eigenvalues(s: &Sym3) -> [f64; 3] {
    let [a00, a01, a02, a11, a12, a22] = *s;
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let (b00, b11, b22) = (a00 - q, a11 - q, a22 - q);
    let p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1;
    if p2 == 0.0 {
        return [q; 3];
    }
    let p = (p2 / 6.0).sqrt();
    // det(B)/2 with B = (S − qI)/p.
    let det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02);
    let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [lo, 3.0 * q - hi - lo, hi]
}

/// Eigenvalues of a symmetric 3×3 matrix, ascending, by cyclic Jacobi: absolute error a few
/// ε·‖S‖ for every eigenvalue, also when two of them (nearly) coincide, where the closed
/// form above loses half the digits (acos near ±1).
fn sym3_eigenvalues_jacobi(s: &Sym3) -> [f64; 3] {
    let [a00, a01, a02, a11, a12, a22] = *s;
    let mut a = [[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]];
    let norm2: f64 = a.iter().flatten().map(|v| v * v).sum();
    for _sweep in 0..30 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off <= 1e-36 * norm2 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let sn = t * c;
            for row in a.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - sn * y;
                row[q] = sn * x + c * y;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - sn * rq[k]);
            a[q] = std::array::from_fn(|k| sn * rp[k] + c * rq[k]);
        }
    }
    let mut e = [a[0][0], a[1][1], a[2][2]];
    e.sort_by(f64::total_cmp);
    e
}

/// `λmin/λmax` below which the fast closed-form eigenvalues are re-checked with Jacobi:
/// far above the closed form's worst-case error (~1e-7 relative, at repeated eigenvalues)
/// and far below the ratio of any usable configuration, so the fast path decides only
/// clear cases.
const RECHECK_RATIO: f64 = 1e-4;

/// Cholesky factor of an SPD 3×3 matrix (lower triangle `[l00, l10, l11, l20, l21, l22]`),
/// or `None` if a pivot is not positive.
#[inline]
fn cholesky3(s: &Sym3) -> Option<[f64; 6]> {
    let [s00, s01, s02, s11, s12, s22] = *s;
    if s00 <= 0.0 {
        return None;
    }
    let l00 = s00.sqrt();
    let l10 = s01 / l00;
    let l20 = s02 / l00;
    let d1 = s11 - l10 * l10;
    if d1 <= 0.0 {
        return None;
    }
    let l11 = d1.sqrt();
    let l21 = (s12 - l20 * l10) / l11;
    let d2 = s22 - l20 * l20 - l21 * l21;
    if d2 <= 0.0 {
        return None;
    }
    Some([l00, l10, l11, l20, l21, d2.sqrt()])
}

/// Solves `L·Lᵀ·x = b`.
#[inline]
fn cholesky3_solve(l: &[f64; 6], b: [f64; 3]) -> [f64; 3] {
    let [l00, l10, l11, l20, l21, l22] = *l;
    let z0 = b[0] / l00;
    let z1 = (b[1] - l10 * z0) / l11;
    let z2 = (b[2] - l20 * z0 - l21 * z1) / l22;
    let x2 = z2 / l22;
    let x1 = (z1 - l21 * x2) / l11;
    let x0 = (z0 - l10 * x1 - l20 * x2) / l00;
    [x0, x1, x2]
}

/// Gold Standard affine camera from `points3[i] ↦ points2[i]` (H&Z Alg. 7.2), with optional
/// non-negative weights: minimises `Σᵢ wᵢ‖A·[Xᵢ; 1] − xᵢ‖²` over all 2×4 affine cameras A.
///
/// Steps: (i) normalise, `X̃ = U·X` moving the weighted centroid to the origin with weighted
/// mean distance √3, and `x̃ = T·x` likewise with √2; (ii) solve the linear least squares for
/// the 8 entries of Â. The two rows decouple into two 4-unknown problems with one shared
/// design matrix, and since the normalised points are centred its normal matrix is
/// block-diagonal: the translation of Â is 0 and the 3×3 part solves one SPD 3×3 system
/// (Cholesky) with two right-hand sides; (iii) denormalise, `A = T⁻¹·Â·U`.
///
/// A weight of 0 drops the point: its coordinates are then not even read, so missing
/// observations may be NaN. Weights are scale-invariant (only their ratios matter).
///
/// Errors: [`AffineError::LengthMismatch`], [`AffineError::NotFinite`],
/// [`AffineError::NegativeWeight`], [`AffineError::TooFewPoints`] (< [`MIN_POINTS`] with
/// positive weight), [`AffineError::Degenerate3d`] (see [`COPLANAR_TOL`],
/// [`COINCIDENT_TOL`]), [`AffineError::Degenerate2d`], [`AffineError::Overflow`].
pub fn estimate(
    points3: &[[f64; 3]],
    points2: &[[f64; 2]],
    weights: Option<&[f64]>,
) -> Result<AffineCamera, AffineError> {
    let n = points3.len();
    let n_weights = weights.map_or(n, <[f64]>::len);
    if points2.len() != n || n_weights != n {
        return Err(AffineError::LengthMismatch {
            points3: n,
            points2: points2.len(),
            weights: n_weights,
        });
    }
    let weight = |i: usize| weights.map_or(1.0, |w| w[i]);

    // Validate; the largest weight rescales all of them so sums cannot overflow.
    let mut count = 0;
    let mut w_max = 0.0f64;
    for i in 0..n {
        let w = weight(i);
        if !w.is_finite() {
            return Err(AffineError::NotFinite { index: i });
        }
        if w < 0.0 {
            return Err(AffineError::NegativeWeight {
                index: i,
                weight: w,
            });
        }
        if w == 0.0 {
            continue;
        }
        if !points3[i].iter().chain(&points2[i]).all(|v| v.is_finite()) {
            return Err(AffineError::NotFinite { index: i });
        }
        count += 1;
        w_max = w_max.max(w);
    }
    if count < MIN_POINTS {
        return Err(AffineError::TooFewPoints {
            needed: MIN_POINTS,
            got: count,
        });
    }
    let w_scale = 1.0 / w_max;

    // Weighted centroids.
    let mut w_sum = 0.0;
    let mut c3 = [0.0; 3];
    let mut c2 = [0.0; 2];
    for i in 0..n {
        let w = weight(i) * w_scale;
        if w == 0.0 {
            continue;
        }
        let (p, q) = (points3[i], points2[i]);
        w_sum += w;
        c3 = [c3[0] + w * p[0], c3[1] + w * p[1], c3[2] + w * p[2]];
        c2 = [c2[0] + w * q[0], c2[1] + w * q[1]];
    }
    let c3 = c3.map(|v| v / w_sum);
    let c2 = c2.map(|v| v / w_sum);
    if !c3.iter().chain(&c2).all(|v| v.is_finite()) {
        return Err(AffineError::Overflow);
    }

    // Weighted mean distances from the centroids.
    let (mut d3, mut d2) = (0.0, 0.0);
    for i in 0..n {
        let w = weight(i) * w_scale;
        if w == 0.0 {
            continue;
        }
        let (p, q) = (points3[i], points2[i]);
        let (x, y, z) = (p[0] - c3[0], p[1] - c3[1], p[2] - c3[2]);
        d3 += w * (x * x + y * y + z * z).sqrt();
        d2 += w * (q[0] - c2[0]).hypot(q[1] - c2[1]);
    }
    let (d3, d2) = (d3 / w_sum, d2 / w_sum);
    if !(d3.is_finite() && d2.is_finite()) {
        return Err(AffineError::Overflow);
    }
    let mag3 = c3.iter().fold(0.0f64, |a, v| a.max(v.abs())) + d3;
    if d3 <= COINCIDENT_TOL * mag3 {
        return Err(AffineError::Degenerate3d { rank: 0 });
    }
    let mag2 = c2[0].abs().max(c2[1].abs()) + d2;
    if d2 <= COINCIDENT_TOL * mag2 {
        return Err(AffineError::Degenerate2d);
    }
    let k3 = 3f64.sqrt() / d3;
    let k2 = 2f64.sqrt() / d2;

    // Normal equations of the normalised problem: S·âₖ = bₖ (k = image row), with
    // S = Σ w X̃ X̃ᵀ and bₖ = Σ w X̃ x̃ₖ; the translation column of Â vanishes.
    let mut s: Sym3 = [0.0; 6];
    let mut b = [[0.0; 3]; 2];
    for i in 0..n {
        let w = weight(i) * w_scale;
        if w == 0.0 {
            continue;
        }
        let (p, q) = (points3[i], points2[i]);
        let x = [
            k3 * (p[0] - c3[0]),
            k3 * (p[1] - c3[1]),
            k3 * (p[2] - c3[2]),
        ];
        let u = [k2 * (q[0] - c2[0]), k2 * (q[1] - c2[1])];
        let wx = [w * x[0], w * x[1], w * x[2]];
        s[0] += wx[0] * x[0];
        s[1] += wx[0] * x[1];
        s[2] += wx[0] * x[2];
        s[3] += wx[1] * x[1];
        s[4] += wx[1] * x[2];
        s[5] += wx[2] * x[2];
        for (bk, uk) in b.iter_mut().zip(u) {
            bk[0] += wx[0] * uk;
            bk[1] += wx[1] * uk;
            bk[2] += wx[2] * uk;
        }
    }

    let mut eig = sym3_eigenvalues(&s);
    if eig[0] <= RECHECK_RATIO * eig[2] {
        eig = sym3_eigenvalues_jacobi(&s);
    }
    let limit = COPLANAR_TOL * eig[2];
    if eig[0] <= limit {
        let rank = eig.iter().filter(|&&l| l > limit).count();
        return Err(AffineError::Degenerate3d { rank });
    }
    // The eigenvalue test makes S safely positive definite; a failing pivot is still mapped
    // to an error rather than trusted.
    let l = cholesky3(&s).ok_or(AffineError::Degenerate3d { rank: 2 })?;

    // Denormalise: x = c2 + (k3/k2)·Ã·(X − c3), so M = (k3/k2)·Ã and t = c2 − M·c3.
    let ratio = k3 / k2;
    let mut rows = [[0.0; 4]; 2];
    for (row, (bk, ck)) in rows.iter_mut().zip(b.iter().zip(c2)) {
        let a = cholesky3_solve(&l, *bk).map(|v| v * ratio);
        *row = [
            a[0],
            a[1],
            a[2],
            ck - (a[0] * c3[0] + a[1] * c3[1] + a[2] * c3[2]),
        ];
    }
    if !rows.iter().flatten().all(|v| v.is_finite()) {
        return Err(AffineError::Overflow);
    }
    Ok(AffineCamera { rows })
}
