//! faer wrappers: the only place the build crate touches faer types.

use faer::Mat;

use crate::error::BuildError;

/// The thin SVD `A = U·diag(s)·Vᵀ` of a row-major `rows × cols` matrix: the singular
/// values (non-increasing) and the rows of Vᵀ (right singular vectors), row-major
/// `min(rows, cols) × cols`. U is not needed by any caller.
pub(crate) fn thin_svd_values_vt(
    data: &[f64],
    rows: usize,
    cols: usize,
    what: &'static str,
) -> Result<(Vec<f64>, Vec<f64>), BuildError> {
    let a = Mat::<f64>::from_fn(rows, cols, |i, j| data[i * cols + j]);
    let svd = a.thin_svd().map_err(|_| BuildError::Svd { what })?;
    let r = rows.min(cols);
    let s = svd.S().column_vector();
    let v = svd.V();
    let values = (0..r).map(|i| s[i]).collect();
    let mut vt = Vec::with_capacity(r * cols);
    for i in 0..r {
        vt.extend((0..cols).map(|j| v[(j, i)]));
    }
    Ok((values, vt))
}

/// A 3×3 matrix, row-major.
pub(crate) type M3 = [[f64; 3]; 3];

/// The full SVD `A = U·diag(s)·Vᵀ` of a 3×3 matrix, as `(U, s, V)`.
pub(crate) fn svd3(a: [[f64; 3]; 3]) -> Result<(M3, [f64; 3], M3), BuildError> {
    let m = Mat::<f64>::from_fn(3, 3, |i, j| a[i][j]);
    let svd = m.svd().map_err(|_| BuildError::Svd {
        what: "Procrustes 3×3",
    })?;
    let (u, s, v) = (svd.U(), svd.S().column_vector(), svd.V());
    Ok((
        std::array::from_fn(|i| std::array::from_fn(|j| u[(i, j)])),
        [s[0], s[1], s[2]],
        std::array::from_fn(|i| std::array::from_fn(|j| v[(i, j)])),
    ))
}

/// Principal angles (radians, ascending) between the subspaces spanned by the rows of
/// `a` and of `b` (row-major, `dim` columns each; rows need not be orthonormal).
///
/// Both row sets are first orthonormalised by a thin SVD (rows of Vᵀ with non-zero
/// singular value). The cosines are the singular values of `Q_a·Q_bᵀ` (Björck & Golub
/// 1973); the sines are those of `Q_b − (Q_b·Q_aᵀ)·Q_a`, so small angles keep full
/// precision instead of the `√ε` floor of `acos` near 1.
pub fn principal_angles(a: &[f64], b: &[f64], dim: usize) -> Result<Vec<f64>, BuildError> {
    let qa = orthonormal_rows(a, dim)?;
    let qb = orthonormal_rows(b, dim)?;
    let (ka, kb) = (qa.len() / dim.max(1), qb.len() / dim.max(1));
    let k = ka.min(kb);
    if k == 0 {
        return Ok(Vec::new());
    }
    // Cosines: singular values of Qb·Qaᵀ (kb × ka), descending.
    let mut c = vec![0.0; kb * ka];
    for i in 0..kb {
        for j in 0..ka {
            c[i * ka + j] = dot(&qb[i * dim..(i + 1) * dim], &qa[j * dim..(j + 1) * dim]);
        }
    }
    let (cos, _) = thin_svd_values_vt(&c, kb, ka, "principal angles (cosines)")?;
    // Sines: singular values of the part of Qb outside span(Qa), ascending after
    // reversal; with kb ≤ ka the k smallest pair with the k largest cosines.
    let (small, big, kbig) = if kb <= ka {
        (&qb, &qa, ka)
    } else {
        (&qa, &qb, kb)
    };
    let ksmall = k;
    let mut r = small.clone();
    for i in 0..ksmall {
        let row = &small[i * dim..(i + 1) * dim];
        for j in 0..kbig {
            let q = &big[j * dim..(j + 1) * dim];
            let w = dot(row, q);
            for (x, &y) in r[i * dim..(i + 1) * dim].iter_mut().zip(q) {
                *x -= w * y;
            }
        }
    }
    let (mut sin, _) = thin_svd_values_vt(&r, ksmall, dim, "principal angles (sines)")?;
    sin.resize(k, 0.0);
    sin.reverse();
    let mut angles: Vec<f64> = (0..k)
        .map(|i| sin[i].clamp(0.0, 1.0).atan2(cos[i].clamp(0.0, 1.0)))
        .collect();
    angles.sort_by(f64::total_cmp);
    Ok(angles)
}

/// An orthonormal basis (rows) of the row space of `a` (`dim` columns): the rows of Vᵀ
/// whose singular value is numerically non-zero.
pub(crate) fn orthonormal_rows(a: &[f64], dim: usize) -> Result<Vec<f64>, BuildError> {
    if dim == 0 || a.is_empty() {
        return Ok(Vec::new());
    }
    let rows = a.len() / dim;
    let (s, vt) = thin_svd_values_vt(a, rows, dim, "orthonormalisation")?;
    let rank = numerical_rank(&s, rows, dim);
    Ok(vt[..rank * dim].to_vec())
}

/// The number of singular values above `s₀·ε·max(rows, cols)`, the usual rank cutoff
/// (values below it are rounding noise of a rank-deficient matrix).
pub(crate) fn numerical_rank(s: &[f64], rows: usize, cols: usize) -> usize {
    let cutoff = s.first().copied().unwrap_or(0.0) * f64::EPSILON * rows.max(cols) as f64;
    s.iter().take_while(|&&x| x > cutoff && x > 0.0).count()
}

/// Dot product of two equal-length slices.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
