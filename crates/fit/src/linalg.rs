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

/// Row stride of the stored factors (kept as a function so a padded layout can be tried
/// without touching callers; padding to multiples of 4 measured slower here).
pub(crate) fn stride(n: usize) -> usize {
    n
}

/// In-place Cholesky `A = Uᵀ·U` of the `n × n` row-major symmetric matrix `a`; reads and
/// writes the upper triangle only (U upper), storing `1/Uₖₖ` on the diagonal so the
/// triangular solves multiply instead of divide (a division's latency would sit on their
/// dependency chain once per row). Right-looking, so every update is an axpy on
/// contiguous row tails (no reductions, one division per row). Returns false if `A` is
/// not (numerically) positive definite, leaving `a` partly overwritten.
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> bool {
    let s = stride(n);
    // Pivots in blocks of 4: each trailing row is read and written once per four rank-1
    // updates (the memory traffic dominates at this size). `((x − a·u) − b·v) − …` is the
    // same arithmetic, in the same order, as the single updates.
    let mut k = 0;
    while k < n {
        let bs = (n - k).min(4);
        let (head, tail) = a.split_at_mut((k + bs) * s);
        let block = &mut head[k * s..];
        // The block's own rows, one pivot at a time.
        for p in 0..bs {
            let (done, rest) = block.split_at_mut((p + 1) * s);
            let row_p = &mut done[p * s..];
            if !pivot(row_p, k + p) {
                return false;
            }
            for (q, row_q) in rest.chunks_exact_mut(s).enumerate() {
                let j = k + p + 1 + q;
                let u = row_p[j];
                for (x, v) in row_q[j..].iter_mut().zip(&row_p[j..]) {
                    *x -= u * v;
                }
            }
        }
        let rows = tail.chunks_exact_mut(s).take(n - k - bs);
        if bs == 4 {
            let (r0, r) = block.split_at(s);
            let (r1, r) = r.split_at(s);
            let (r2, r3) = r.split_at(s);
            // Trailing rows in pairs (i, i+1), sharing the loads of the four pivot rows.
            let trailing = &mut tail[..(n - k - 4) * s];
            let mut pairs = trailing.chunks_exact_mut(2 * s);
            let mut i = k + 4;
            for pair in &mut pairs {
                let (ri, rj) = pair.split_at_mut(s);
                let a = [r0[i], r1[i], r2[i], r3[i]];
                let c = [r0[i + 1], r1[i + 1], r2[i + 1], r3[i + 1]];
                ri[i] = (((ri[i] - a[0] * r0[i]) - a[1] * r1[i]) - a[2] * r2[i]) - a[3] * r3[i];
                let j = i + 1;
                for (((((x, y), u0), u1), u2), u3) in ri[j..n]
                    .iter_mut()
                    .zip(&mut rj[j..n])
                    .zip(&r0[j..n])
                    .zip(&r1[j..n])
                    .zip(&r2[j..n])
                    .zip(&r3[j..n])
                {
                    *x = (((*x - a[0] * u0) - a[1] * u1) - a[2] * u2) - a[3] * u3;
                    *y = (((*y - c[0] * u0) - c[1] * u1) - c[2] * u2) - c[3] * u3;
                }
                i += 2;
            }
            if let Some(row_i) = pairs.into_remainder().get_mut(..s) {
                let (a0, a1, a2, a3) = (r0[i], r1[i], r2[i], r3[i]);
                for ((((x, u0), u1), u2), u3) in row_i[i..]
                    .iter_mut()
                    .zip(&r0[i..])
                    .zip(&r1[i..])
                    .zip(&r2[i..])
                    .zip(&r3[i..])
                {
                    *x = (((*x - a0 * u0) - a1 * u1) - a2 * u2) - a3 * u3;
                }
            }
        } else {
            for (off, row_i) in rows.enumerate() {
                let i = k + bs + off;
                for row_p in block.chunks_exact(s).take(bs) {
                    let u = row_p[i];
                    for (x, v) in row_i[i..].iter_mut().zip(&row_p[i..]) {
                        *x -= u * v;
                    }
                }
            }
        }
        k += bs;
    }
    true
}

/// Pivot step of [`cholesky`] on row `k`: checks `Aₖₖ > 0`, stores `1/Uₖₖ` and scales the
/// rest of the row to `Uₖⱼ`.
#[inline(always)]
fn pivot(row: &mut [f64], k: usize) -> bool {
    let d = row[k];
    if !(d > 0.0 && d.is_finite()) {
        return false;
    }
    let inv = 1.0 / d.sqrt();
    row[k] = inv;
    for v in &mut row[k + 1..] {
        *v *= inv;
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
    let s = stride(n);
    for i in 0..n {
        let row = &u[i * s..i * s + n];
        let inv = row[i];
        let (head, tail) = y.split_at_mut((i + 1) * width);
        let yi = &mut head[i * width + cols.start..i * width + cols.end];
        for v in yi.iter_mut() {
            *v *= inv;
        }
        let yi = &yi[..];
        for (yj, &uij) in tail.chunks_exact_mut(width).zip(&row[i + 1..]) {
            for (a, b) in yj[cols.clone()].iter_mut().zip(yi) {
                *a -= uij * b;
            }
        }
    }
}

/// [`forward`] for all 8 columns of a row-major `n × 8` matrix (fixed width, so each row
/// update is four 2-wide vector operations).
pub(crate) fn forward8(u: &[f64], n: usize, y: &mut [f64]) {
    let s = stride(n);
    for i in 0..n {
        let row = &u[i * s..i * s + n];
        let inv = row[i];
        let (head, tail) = y.split_at_mut((i + 1) * 8);
        let yi: &mut [f64; 8] = (&mut head[i * 8..]).try_into().expect("8 columns");
        for v in yi.iter_mut() {
            *v *= inv;
        }
        let yi = *yi;
        for (yj, &uij) in tail.chunks_exact_mut(8).zip(&row[i + 1..]) {
            for (a, b) in yj.iter_mut().zip(&yi) {
                *a -= uij * b;
            }
        }
    }
}

/// Solves `Uᵀ·y = b` in place for one contiguous vector (axpy form on rows of U).
pub(crate) fn forward1(u: &[f64], n: usize, y: &mut [f64]) {
    let s = stride(n);
    for i in 0..n {
        let row = &u[i * s..i * s + n];
        let yi = y[i] * row[i];
        y[i] = yi;
        for (a, b) in y[i + 1..n].iter_mut().zip(&row[i + 1..]) {
            *a -= yi * b;
        }
    }
}

/// Solves `U·x = y` in place (`y` becomes x), U from [`cholesky`].
pub(crate) fn backward(u: &[f64], n: usize, y: &mut [f64]) {
    let s = stride(n);
    for i in (0..n).rev() {
        let row = &u[i * s..i * s + n];
        // The term of the just-solved x_{i+1} goes last: the rest of the dot does not wait
        // for it, which shortens the row-to-row dependency chain.
        let v = if i + 1 < n {
            (y[i] - dot(&row[i + 2..], &y[i + 2..n])) - row[i + 1] * y[i + 1]
        } else {
            y[i]
        };
        y[i] = v * row[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Copies a dense n × n matrix into the strided layout of [`cholesky`].
    pub(super) fn padded(a: &[f64], n: usize) -> Vec<f64> {
        let s = stride(n);
        let mut p = vec![0.0; n * s];
        for i in 0..n {
            p[i * s..i * s + n].copy_from_slice(&a[i * n..(i + 1) * n]);
        }
        p
    }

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
        let mut l = padded(&a, n);
        assert!(cholesky(&mut l, n));
        let mut x = b.clone();
        forward(&l, n, &mut x, 1, 0..1);
        backward(&l, n, &mut x);
        let mut x1 = b.clone();
        forward1(&l, n, &mut x1);
        backward(&l, n, &mut x1);
        for (a, b) in x.iter().zip(&x1) {
            assert!((a - b).abs() <= 1e-14 * a.abs().max(1.0));
        }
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
        let mut a = padded(&[1.0, 2.0, 2.0, 1.0], 2);
        assert!(!cholesky(&mut a, 2));
        let mut z = vec![f64::NAN; 4];
        assert!(!cholesky(&mut z, 1));
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    #[test]
    #[ignore]
    fn time_kernels() {
        let n = 26;
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] =
                    1.0 / (1.0 + (i as f64 - j as f64).abs()) + if i == j { n as f64 } else { 0.0 };
            }
        }
        let a = super::tests::padded(&a, n);
        let reps = 200_000;
        let t = std::time::Instant::now();
        let mut s = 0.0;
        for _ in 0..reps {
            let mut l = a.clone();
            cholesky(std::hint::black_box(&mut l), n);
            s += l[n * n - 1];
        }
        eprintln!(
            "cholesky 26: {:.1} ns ({s})",
            t.elapsed().as_nanos() as f64 / reps as f64
        );
        let mut l = a.clone();
        cholesky(&mut l, n);
        let mut y = vec![1.0; n * 8];
        let t = std::time::Instant::now();
        for _ in 0..reps {
            forward(std::hint::black_box(&l), n, &mut y, 8, 0..7);
        }
        eprintln!(
            "forward 26x7: {:.1} ns",
            t.elapsed().as_nanos() as f64 / reps as f64
        );
        let t = std::time::Instant::now();
        for _ in 0..reps {
            forward8(std::hint::black_box(&l), n, &mut y);
        }
        eprintln!(
            "forward8 26: {:.1} ns",
            t.elapsed().as_nanos() as f64 / reps as f64
        );
        let t = std::time::Instant::now();
        for _ in 0..reps {
            forward(std::hint::black_box(&l), n, &mut y, 8, 6..7);
        }
        eprintln!(
            "forward 26x1: {:.1} ns",
            t.elapsed().as_nanos() as f64 / reps as f64
        );
        let mut z = vec![1.0; n];
        let t = std::time::Instant::now();
        for _ in 0..reps {
            forward1(std::hint::black_box(&l), n, &mut z);
        }
        eprintln!(
            "forward1 26: {:.1} ns",
            t.elapsed().as_nanos() as f64 / reps as f64
        );
        let t = std::time::Instant::now();
        for _ in 0..reps {
            backward(std::hint::black_box(&l), n, &mut z);
        }
        eprintln!(
            "backward 26: {:.1} ns",
            t.elapsed().as_nanos() as f64 / reps as f64
        );
    }
}
