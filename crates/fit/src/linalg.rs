//! Small dense kernels on row-major slices: the fitting systems are at most a few dozen
//! unknowns on the hot path, where hand-rolled loops beat a general library call.

/// Dot product with four accumulators (so the compiler can keep several FMAs in flight).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += x * y;
    }
    s
}

/// In-place Cholesky `A = Uᵀ·U` of the `n × n` row-major symmetric matrix `a`; reads and
/// writes the upper triangle only (U upper). Right-looking, so every update is an axpy on
/// contiguous row tails (vectorises; no reductions, one division per row). Returns false
/// if `A` is not (numerically) positive definite, leaving `a` partly overwritten.
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> bool {
    for k in 0..n {
        let (head, tail) = a.split_at_mut((k + 1) * n);
        let row_k = &mut head[k * n..];
        let d = row_k[k];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let ukk = d.sqrt();
        let inv = 1.0 / ukk;
        row_k[k] = ukk;
        for v in &mut row_k[k + 1..] {
            *v *= inv;
        }
        let row_k = &row_k[..];
        for (off, row_i) in tail.chunks_exact_mut(n).enumerate() {
            let i = k + 1 + off;
            let uki = row_k[i];
            for (x, u) in row_i[i..].iter_mut().zip(&row_k[i..]) {
                *x -= uki * u;
            }
        }
    }
    true
}

/// Solves `Uᵀ·Y = B` in place for the columns `cols` of the row-major `n × width` matrix
/// `y` (B on entry, Y on exit), U from [`cholesky`]. Several right-hand sides at once.
pub(crate) fn forward(
    u: &[f64],
    n: usize,
    y: &mut [f64],
    width: usize,
    cols: std::ops::Range<usize>,
) {
    for i in 0..n {
        let row = &u[i * n..(i + 1) * n];
        let inv = 1.0 / row[i];
        let (head, tail) = y.split_at_mut((i + 1) * width);
        let yi = &mut head[i * width + cols.start..i * width + cols.end];
        for v in yi.iter_mut() {
            *v *= inv;
        }
        let yi = &yi[..];
        for (off, yj) in tail.chunks_exact_mut(width).enumerate().take(n - i - 1) {
            let uij = row[i + 1 + off];
            for (a, b) in yj[cols.clone()].iter_mut().zip(yi) {
                *a -= uij * b;
            }
        }
    }
}

/// Solves `U·x = y` in place (`y` becomes x), U from [`cholesky`].
pub(crate) fn backward(u: &[f64], n: usize, y: &mut [f64]) {
    for i in (0..n).rev() {
        let row = &u[i * n..(i + 1) * n];
        let s = y[i] - dot(&row[i + 1..], &y[i + 1..n]);
        y[i] = s / row[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        // A = Mᵀ M + I for a fixed M; check A·x = b by multiplying back.
        let n = 7;
        let m: Vec<f64> = (0..n * n)
            .map(|k| ((k * 37 % 11) as f64 - 5.0) / 3.0)
            .collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| m[k * n + i] * m[k * n + j]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let b: Vec<f64> = (0..n).map(|i| i as f64 - 2.5).collect();
        let mut l = a.clone();
        assert!(cholesky(&mut l, n));
        let mut x = b.clone();
        forward(&l, n, &mut x, 1, 0..1);
        backward(&l, n, &mut x);
        for i in 0..n {
            let ax: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum();
            assert!(
                (ax - b[i]).abs() < 1e-12 * 50.0,
                "row {i}: {ax} vs {}",
                b[i]
            );
        }
    }

    #[test]
    fn cholesky_rejects_indefinite() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut a, 2));
        let mut z = vec![f64::NAN];
        assert!(!cholesky(&mut z, 1));
    }
}
