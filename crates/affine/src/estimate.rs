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
/// equations, condition number 1/ratio), so this bound keeps it at a few 1e-6 even at the
/// threshold.
pub const COPLANAR_TOL: f64 = 1e-10;

/// Coincidence threshold: the 3D (2D) points are rejected when the largest side of their
/// bounding box is at most `COINCIDENT_TOL` times the magnitude of the coordinates (largest
/// centroid component plus that side). Below it, the centred coordinates are mostly rounding
/// noise.
pub const COINCIDENT_TOL: f64 = 1e-10;

/// Symmetric 3×3 matrix as its upper triangle `[s00, s01, s02, s11, s12, s22]`.
type Sym3 = [f64; 6];

/// Eigenvalues of a symmetric 3×3 matrix, ascending, by cyclic Jacobi: absolute error a few
/// ε·‖S‖ for every eigenvalue, also when two of them (nearly) coincide, where the
/// trigonometric closed form loses half the digits (acos near ±1).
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

/// Fast acceptance of the scatter S: with `c2 = λ1λ2 + λ1λ3 + λ2λ3` (sum of the principal
/// 2×2 minors), `λmin ≥ det S / c2` and `λmax ≤ tr S`, so `det S > CLEAR_RATIO·tr S·c2`
/// proves `λmin/λmax > CLEAR_RATIO`, far above [`COPLANAR_TOL`]. `det S` comes from the
/// Cholesky pivots (backward stable: exact for S + E with ‖E‖ ~ ε·tr S). Only scatters that
/// fail this test pay for the Jacobi eigenvalues.
///
/// Public so that lane-batched copies of [`estimate`] make the same decision.
pub const CLEAR_RATIO: f64 = 1e-4;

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
/// The normalisation scales are scalars, so they are applied to the centred moments after
/// accumulation (one pass over the points instead of two; the same numbers up to one
/// rounding). The centring is what makes the normal equations well-conditioned.
///
/// A weight of 0 drops the point: its coordinates are then not even read, so missing
/// observations may be NaN. Only the weights' ratios matter.
///
/// Errors: [`AffineError::LengthMismatch`], [`AffineError::NotFinite`],
/// [`AffineError::NegativeWeight`], [`AffineError::TooFewPoints`] (< [`MIN_POINTS`] with
/// positive weight), [`AffineError::Degenerate3d`] (see [`COPLANAR_TOL`],
/// [`COINCIDENT_TOL`]), [`AffineError::Degenerate2d`], [`AffineError::Overflow`] (sums
/// beyond f64::MAX, or a camera whose entries are not representable).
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
    // Monomorphised twice so the unweighted case has no per-point branch on the Option.
    match weights {
        None => estimate_with(points3, points2, |_| 1.0),
        Some(w) => estimate_with(points3, points2, |i| w[i]),
    }
}

/// Sums of one pass over the positive-weight points.
struct Sums {
    /// Number of positive-weight points.
    count: usize,
    /// Σw.
    w_sum: f64,
    /// Σw·X.
    c3: [f64; 3],
    /// Σw·x.
    c2: [f64; 2],
    /// Largest side of the 3D bounding box.
    extent3: f64,
    /// Largest side of the 2D bounding box.
    extent2: f64,
}

/// Validates the input and accumulates [`Sums`] with weights multiplied by `scale`.
#[inline(always)]
fn centroid_sums(
    points3: &[[f64; 3]],
    points2: &[[f64; 2]],
    weight: impl Fn(usize) -> f64,
    scale: f64,
) -> Result<Sums, AffineError> {
    let mut count = 0;
    let mut w_sum = 0.0;
    let mut c3 = [0.0; 3];
    let mut c2 = [0.0; 2];
    let (mut lo3, mut hi3) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let (mut lo2, mut hi2) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (i, (p, q)) in points3.iter().zip(points2).enumerate() {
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
        if !p.iter().chain(q).all(|v| v.is_finite()) {
            return Err(AffineError::NotFinite { index: i });
        }
        let w = w * scale;
        count += 1;
        w_sum += w;
        for k in 0..3 {
            c3[k] += w * p[k];
            lo3[k] = lo3[k].min(p[k]);
            hi3[k] = hi3[k].max(p[k]);
        }
        for k in 0..2 {
            c2[k] += w * q[k];
            lo2[k] = lo2[k].min(q[k]);
            hi2[k] = hi2[k].max(q[k]);
        }
    }
    Ok(Sums {
        count,
        w_sum,
        c3,
        c2,
        extent3: (0..3).map(|k| hi3[k] - lo3[k]).fold(0.0, f64::max),
        extent2: (0..2).map(|k| hi2[k] - lo2[k]).fold(0.0, f64::max),
    })
}

#[inline(always)]
fn estimate_with(
    points3: &[[f64; 3]],
    points2: &[[f64; 2]],
    weight: impl Fn(usize) -> f64 + Copy,
) -> Result<AffineCamera, AffineError> {
    let n = points3.len();
    let mut w_scale = 1.0;
    let mut sums = centroid_sums(points3, points2, weight, w_scale)?;
    if sums.count < MIN_POINTS {
        return Err(AffineError::TooFewPoints {
            needed: MIN_POINTS,
            got: sums.count,
        });
    }
    if !sums.w_sum.is_finite() || !sums.c3.iter().chain(&sums.c2).all(|v| v.is_finite()) {
        // Rare: huge weights. Only the ratios matter, so divide by the largest and retry.
        let w_max = (0..n).map(weight).fold(0.0f64, f64::max);
        w_scale = 1.0 / w_max;
        sums = centroid_sums(points3, points2, weight, w_scale)?;
    }
    let Sums {
        w_sum,
        c3,
        c2,
        extent3,
        extent2,
        ..
    } = sums;
    let c3 = c3.map(|v| v / w_sum);
    let c2 = c2.map(|v| v / w_sum);
    if !c3.iter().chain(&c2).all(|v| v.is_finite()) || !(extent3 + extent2).is_finite() {
        return Err(AffineError::Overflow);
    }
    // Coincidence, relative to the coordinates' magnitude: the extent bounds the distances
    // from the centroid (d ≤ extent·√dim).
    let mag3 = c3.iter().fold(0.0f64, |a, v| a.max(v.abs())) + extent3;
    if extent3 <= COINCIDENT_TOL * mag3 {
        return Err(AffineError::Degenerate3d { rank: 0 });
    }
    let mag2 = c2[0].abs().max(c2[1].abs()) + extent2;
    if extent2 <= COINCIDENT_TOL * mag2 {
        return Err(AffineError::Degenerate2d);
    }
    // Pre-scale the centred coordinates by the extents, so the second moments can neither
    // overflow nor underflow whatever the units; the exact H&Z scales follow below.
    let (e3, e2) = (1.0 / extent3, 1.0 / extent2);

    // Centred moments C33 = Σ w X'X'ᵀ, C32 = Σ w X'x'ᵀ and the mean distances, in one pass.
    let (mut d3, mut d2) = (0.0, 0.0);
    let mut s: Sym3 = [0.0; 6];
    let mut b = [[0.0; 3]; 2];
    for (i, (p, q)) in points3.iter().zip(points2).enumerate() {
        let w = weight(i) * w_scale;
        if w == 0.0 {
            continue;
        }
        let x = [
            (p[0] - c3[0]) * e3,
            (p[1] - c3[1]) * e3,
            (p[2] - c3[2]) * e3,
        ];
        let u = [(q[0] - c2[0]) * e2, (q[1] - c2[1]) * e2];
        d3 += w * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        d2 += w * (u[0] * u[0] + u[1] * u[1]).sqrt();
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
    // Mean distances in extent units (positive: positive weights, positive extent).
    let (d3, d2) = (d3 / w_sum, d2 / w_sum);
    // H&Z normalisation: X̃ = k3·X', x̃ = k2·x' (X', x' the pre-scaled centred points);
    // normal equations S̃·âₖ = b̃ₖ of Â's rows.
    let k3 = 3f64.sqrt() / d3;
    let k2 = 2f64.sqrt() / d2;
    let s = s.map(|v| v * (k3 * k3));
    let b = b.map(|r| r.map(|v| v * (k3 * k2)));

    let tr = s[0] + s[3] + s[5];
    let c2_minors =
        (s[0] * s[3] - s[1] * s[1]) + (s[0] * s[5] - s[2] * s[2]) + (s[3] * s[5] - s[4] * s[4]);
    let chol = cholesky3(&s);
    let clear = chol.is_some_and(|l| {
        let det = (l[0] * l[2] * l[5]).powi(2);
        // The minors' sum must itself be well above its rounding (~ε·tr²) to be trusted.
        c2_minors > 1e-6 * tr * tr && det > CLEAR_RATIO * tr * c2_minors
    });
    if !clear {
        let eig = sym3_eigenvalues_jacobi(&s);
        let limit = COPLANAR_TOL * eig[2];
        if eig[0] <= limit {
            let rank = eig.iter().filter(|&&l| l > limit).count();
            return Err(AffineError::Degenerate3d { rank });
        }
    }
    // Above COPLANAR_TOL the pivots are safely positive; a failure is still an error.
    let l = chol.ok_or(AffineError::Degenerate3d { rank: 2 })?;

    // Denormalise: x̃ = Ã·X̃ with X̃ = k3·e3·(X − c3), x̃ = k2·e2·(x − c2), so
    // M = (k3·e3)/(k2·e2)·Ã and t = c2 − M·c3.
    let ratio = (k3 / k2) * (e3 / e2);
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
