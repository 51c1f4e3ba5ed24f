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

/// In-place Cholesky `A = L·Lᵀ` of the `n × n` row-major symmetric matrix `a`; reads and
/// writes the lower triangle only. Returns false if `A` is not (numerically) positive
/// definite, leaving `a` partly overwritten.
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> bool {
    for i in 0..n {
        let (head, tail) = a.split_at_mut(i * n);
        let row_i = &mut tail[..n];
        for j in 0..i {
            let row_j = &head[j * n..j * n + n];
            let s = row_i[j] - dot(&row_i[..j], &row_j[..j]);
            row_i[j] = s / row_j[j];
        }
        let d = row_i[i] - dot(&row_i[..i], &row_i[..i]);
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        row_i[i] = d.sqrt();
    }
    true
}

/// Solves `L·y = b` in place (`b` becomes y), L from [`cholesky`].
pub(crate) fn forward(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let row = &l[i * n..i * n + n];
        let s = b[i] - dot(&row[..i], &b[..i]);
        b[i] = s / row[i];
    }
}

/// Solves `Lᵀ·x = y` in place (`y` becomes x), L from [`cholesky`]. Column-oriented so
/// that it walks the rows of L contiguously.
pub(crate) fn backward(l: &[f64], n: usize, y: &mut [f64]) {
    for i in (0..n).rev() {
        let row = &l[i * n..i * n + n];
        let xi = y[i] / row[i];
        y[i] = xi;
        for (yk, lik) in y[..i].iter_mut().zip(&row[..i]) {
            *yk -= lik * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        // A = Mᵀ M + I for a fixed M; check A·x = b by multiplying back.
        let n = 7;
        let m: Vec<f64> = (0..n * n).map(|k| ((k * 37 % 11) as f64 - 5.0) / 3.0).collect();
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
        forward(&l, n, &mut x);
        backward(&l, n, &mut x);
        for i in 0..n {
            let ax: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum();
            assert!((ax - b[i]).abs() < 1e-12 * 50.0, "row {i}: {ax} vs {}", b[i]);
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
