//! Small dense kernels on row-major slices: the fitting systems are at most a few dozen
//! unknowns on the hot path, where hand-rolled loops beat a general library call.

/// Dot product with four accumulators (so the compiler can keep several FMAs in flight).
#[inline(always)]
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
    let mut n = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        n += x * y;
    }
    n
}

/// [`dot`] with its four running sums as one vector of `S` when S's vectors hold four
/// f64 (AVX2's): the same sums in the same order, so the same bits; otherwise [`dot`]
/// itself. (Written on [`dot`]'s arrays, the compiler paired the sums two by two in
/// 128-bit registers.)
#[inline(always)]
pub(crate) fn dot_s<S: pulp::Simd>(simd: S, a: &[f64], b: &[f64]) -> f64 {
    if size_of::<S::f64s>() != 4 * size_of::<f64>() {
        return dot(a, b);
    }
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (va, ra) = S::as_simd_f64s(a);
    let (vb, rb) = S::as_simd_f64s(b);
    let mut acc = simd.splat_f64s(0.0);
    for (x, y) in va.iter().zip(vb) {
        acc = simd.add_f64s(acc, simd.mul_f64s(*x, *y));
    }
    let l: &[f64] = pulp::bytemuck::cast_slice(std::slice::from_ref(&acc));
    let mut s = (l[0] + l[1]) + (l[2] + l[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `G·v_j` for the exactly symmetric row-major `n × n` matrix `g` and the `J` vectors
/// `v[j·n..(j+1)·n]`, handed to `emit(j, row, value)` once per entry. Each entry is summed
/// in column order, `((0 + G_r0·v_0) + G_r1·v_1) + …`, the order the lanes repeat; by
/// symmetry column c is row c, so the sums run down contiguous rows, `B` outputs per
/// vector at a time held in registers (a dot product per row is a latency chain of scalar
/// adds instead).
///
/// `CROSS` (with J = 3) is for the rotation curvature vectors `cⱼ = (qᵢ × eⱼ)ᵢ`, whose
/// entries `3i + j` are zero: those terms are left out of vector j's sums (a third of
/// the products; adding an exact zero changes no sum but the sign of a zero).
#[inline(always)]
pub(crate) fn sym_matvec<const J: usize, const B: usize, const CROSS: bool>(
    g: &[f64],
    n: usize,
    v: &[f64],
    mut emit: impl FnMut(usize, usize, f64),
) {
    if n < B {
        for row in 0..n {
            let mut acc = [0.0f64; J];
            for col in 0..n {
                for (j, a) in acc.iter_mut().enumerate() {
                    if !(CROSS && j == col % 3) {
                        *a += g[col * n + row] * v[j * n + col];
                    }
                }
            }
            for (j, &a) in acc.iter().enumerate() {
                emit(j, row, a);
            }
        }
        return;
    }
    let mut r0 = 0;
    while r0 < n {
        // The last block ends at n, recomputing (identically) rows already emitted.
        let start = r0.min(n - B);
        let mut acc = [[0.0f64; B]; J];
        // Sliced to length n up front, so that the indexing below needs no checks.
        let vs: [&[f64]; J] = std::array::from_fn(|j| &v[j * n..][..n]);
        if CROSS && J == 3 && n.is_multiple_of(3) {
            // Column 3i + a feeds the two vectors j ≠ a; the accumulators as locals, which
            // stay in registers.
            let (mut a0, mut a1, mut a2) = ([0.0f64; B], [0.0f64; B], [0.0f64; B]);
            let (v0, v1, v2) = (vs[0], vs[1 % J], vs[2 % J]);
            for (i, g3) in g.chunks_exact(3 * n).take(n / 3).enumerate() {
                let c = 3 * i;
                let r0: &[f64; B] = g3[start..][..B].try_into().expect("B columns");
                let r1: &[f64; B] = g3[n + start..][..B].try_into().expect("B columns");
                let r2: &[f64; B] = g3[2 * n + start..][..B].try_into().expect("B columns");
                axpy(&mut a1, r0, v1[c]);
                axpy(&mut a2, r0, v2[c]);
                axpy(&mut a0, r1, v0[c + 1]);
                axpy(&mut a2, r1, v2[c + 1]);
                axpy(&mut a0, r2, v0[c + 2]);
                axpy(&mut a1, r2, v1[c + 2]);
            }
            acc[0] = a0;
            acc[1 % J] = a1;
            acc[2 % J] = a2;
        } else {
            for (col, grow) in g.chunks_exact(n).take(n).enumerate() {
                let gr: &[f64; B] = grow[start..start + B].try_into().expect("B columns");
                for (j, (a, vj)) in acc.iter_mut().zip(&vs).enumerate() {
                    if !(CROSS && j == col % 3) {
                        axpy(a, gr, vj[col]);
                    }
                }
            }
        }
        for (j, a) in acc.iter().enumerate() {
            for (q, &x) in a.iter().enumerate().skip(r0 - start) {
                emit(j, start + q, x);
            }
        }
        r0 = start + B;
    }
}

/// `acc += g·v` elementwise.
#[inline(always)]
fn axpy<const B: usize>(acc: &mut [f64; B], g: &[f64; B], v: f64) {
    for (x, gq) in acc.iter_mut().zip(g) {
        *x += gq * v;
    }
}

/// In-place Cholesky `A = Uᵀ·U` of the `n × n` row-major symmetric matrix `a`; reads the
/// upper triangle only and leaves the strict lower triangle unspecified (the trailing
/// updates run over whole 4-column chunks, which reach into it), storing U (upper) with
/// `1/Uₖₖ` on the diagonal so the
/// triangular solves multiply instead of divide (a division's latency would sit on their
/// dependency chain once per row). Right-looking, so every update is an axpy on
/// contiguous row tails (no reductions, one division per row). Returns false if `A` is
/// not (numerically) positive definite, leaving `a` partly overwritten.
///
/// Inlined, so that it runs in the instruction set of its caller (`dispatch::widest`).
#[inline(always)]
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> bool {
    // Pivots in blocks of 4: each trailing row is read and written once per four rank-1
    // updates (the memory traffic dominates at this size). `((x − a·u) − b·v) − …` is the
    // same arithmetic, in the same order, as the single updates.
    let mut k = 0;
    while k < n {
        let bs = (n - k).min(4);
        let (head, tail) = a.split_at_mut((k + bs) * n);
        let block = &mut head[k * n..];
        // The block's own rows, one pivot at a time.
        for p in 0..bs {
            let (done, rest) = block.split_at_mut((p + 1) * n);
            let row_p = &mut done[p * n..];
            if !pivot(row_p, k + p) {
                return false;
            }
            for (q, row_q) in rest.chunks_exact_mut(n).enumerate() {
                let j = k + p + 1 + q;
                let u = row_p[j];
                for (x, v) in row_q[j..].iter_mut().zip(&row_p[j..]) {
                    *x -= u * v;
                }
            }
        }
        let rows = tail.chunks_exact_mut(n).take(n - k - bs);
        if bs == 4 {
            let (r0, r) = block.split_at(n);
            let (r1, r) = r.split_at(n);
            let (r2, r3) = r.split_at(n);
            // Trailing rows in pairs (i, i+1), sharing the loads of the four pivot rows.
            let trailing = &mut tail[..(n - k - 4) * n];
            let mut pairs = trailing.chunks_exact_mut(2 * n);
            let mut i = k + 4;
            for pair in &mut pairs {
                let (ri, rj) = pair.split_at_mut(n);
                let a = [r0[i], r1[i], r2[i], r3[i]];
                let c = [r0[i + 1], r1[i + 1], r2[i + 1], r3[i + 1]];
                let s = quad_start(n, i);
                let u = [&r0[s..], &r1[s..], &r2[s..], &r3[s..]];
                let (ri, rj) = (&mut ri[s..], &mut rj[s..]);
                for q in (0..n - s).step_by(4) {
                    let (x, y) = (quad(ri, q), quad(rj, q));
                    let u: [[f64; 4]; 4] = std::array::from_fn(|p| quad(u[p], q));
                    let (mut nx, mut ny) = ([0.0; 4], [0.0; 4]);
                    for t in 0..4 {
                        nx[t] = (((x[t] - a[0] * u[0][t]) - a[1] * u[1][t]) - a[2] * u[2][t])
                            - a[3] * u[3][t];
                        ny[t] = (((y[t] - c[0] * u[0][t]) - c[1] * u[1][t]) - c[2] * u[2][t])
                            - c[3] * u[3][t];
                    }
                    ri[q..q + 4].copy_from_slice(&nx);
                    rj[q..q + 4].copy_from_slice(&ny);
                }
                i += 2;
            }
            if let Some(row_i) = pairs.into_remainder().get_mut(..n) {
                let a = [r0[i], r1[i], r2[i], r3[i]];
                let s = quad_start(n, i);
                let u = [&r0[s..], &r1[s..], &r2[s..], &r3[s..]];
                let ri = &mut row_i[s..];
                for q in (0..n - s).step_by(4) {
                    let x = quad(ri, q);
                    let u: [[f64; 4]; 4] = std::array::from_fn(|p| quad(u[p], q));
                    let mut nx = [0.0; 4];
                    for t in 0..4 {
                        nx[t] = (((x[t] - a[0] * u[0][t]) - a[1] * u[1][t]) - a[2] * u[2][t])
                            - a[3] * u[3][t];
                    }
                    ri[q..q + 4].copy_from_slice(&nx);
                }
            }
        } else {
            for (off, row_i) in rows.enumerate() {
                let i = k + bs + off;
                for row_p in block.chunks_exact(n).take(bs) {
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

/// The first column of [`cholesky`]'s trailing update of row `i ≥ 3`: `i` rounded down
/// so that `n − start` is a multiple of 4. The columns before `i` are in the strict lower
/// triangle, which the factor does not use, so whole 4-column chunks can be updated: no
/// scalar epilogue, and every load of a chunk precedes its stores, so the compiler
/// vectorises it without runtime alias checks.
#[inline(always)]
fn quad_start(n: usize, i: usize) -> usize {
    n - (n - i).div_ceil(4) * 4
}

/// Columns `q..q + 4` of `row`, loaded before anything is stored.
#[inline(always)]
fn quad(row: &[f64], q: usize) -> [f64; 4] {
    let mut v = [0.0; 4];
    v.copy_from_slice(&row[q..q + 4]);
    v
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
/// The general form of [`forward8`]/[`forward1`], which the solver uses; the tests check
/// the kernels against it.
#[cfg(test)]
pub(crate) fn forward(
    u: &[f64],
    n: usize,
    y: &mut [f64],
    width: usize,
    cols: std::ops::Range<usize>,
) {
    for i in 0..n {
        let row = &u[i * n..(i + 1) * n];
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

/// The general `forward` solve (tested against it) for the first `C` of the 8 columns of
/// a row-major `n × 8` matrix (fixed width, so each row update is a few 2-wide vector
/// operations; the solver's pose Jacobian uses 6, the rest is padding left as it is).
#[inline(always)]
pub(crate) fn forward8<const C: usize>(u: &[f64], n: usize, y: &mut [f64]) {
    // Row j at once (dot form): `Y_j = (((B_j − U_0j·Y_0) − U_1j·Y_1) − …)·(1/U_jj)`, the
    // axpy form's operations on each entry in the same order, with the C running sums in
    // registers instead of stored and reloaded once per pivot row.
    for j in 0..n {
        let (done, rest) = y.split_at_mut(j * 8);
        let yj: &mut [f64; C] = (&mut rest[..C]).try_into().expect("C columns");
        let mut acc = *yj;
        for (i, yi) in done.chunks_exact(8).enumerate() {
            let uij = u[i * n + j];
            for (a, b) in acc.iter_mut().zip(&yi[..C]) {
                *a -= uij * b;
            }
        }
        let inv = u[j * n + j];
        for a in acc.iter_mut() {
            *a *= inv;
        }
        *yj = acc;
    }
}

/// Solves `Uᵀ·y = b` in place for one contiguous vector (axpy form on rows of U).
#[inline(always)]
pub(crate) fn forward1(u: &[f64], n: usize, y: &mut [f64]) {
    for i in 0..n {
        let row = &u[i * n..(i + 1) * n];
        let yi = y[i] * row[i];
        y[i] = yi;
        for (a, b) in y[i + 1..n].iter_mut().zip(&row[i + 1..]) {
            *a -= yi * b;
        }
    }
}

/// Solves `U·x = y` in place (`y` becomes x), U from [`cholesky`].
#[inline(always)]
pub(crate) fn backward(u: &[f64], n: usize, y: &mut [f64]) {
    backward_s(pulp::Scalar::new(), u, n, y);
}

/// [`backward`] with its dots as [`dot_s`] (the same bits).
#[inline(always)]
pub(crate) fn backward_s<S: pulp::Simd>(simd: S, u: &[f64], n: usize, y: &mut [f64]) {
    for i in (0..n).rev() {
        let row = &u[i * n..(i + 1) * n];
        // The term of the just-solved x_{i+1} goes last: the rest of the dot does not wait
        // for it, which shortens the row-to-row dependency chain.
        let v = if i + 1 < n {
            (y[i] - dot_s(simd, &row[i + 2..], &y[i + 2..n])) - row[i + 1] * y[i + 1]
        } else {
            y[i]
        };
        y[i] = v * row[i];
    }
}

/// The hand-tuned kernels against plain textbook versions, for every size the fitter
/// can meet (n = 1…64 covers the 6 pose unknowns, every coefficient count up to 58 and
/// every remainder of the 4-pivot blocking and the row pairing).
///
/// Test matrices are `A = Q·D·Qᵀ` with Q a product of Householder reflections and D
/// log-spaced from 1 down to 1/κ, so the 2-norm condition number κ(A) is known exactly.
/// Tolerances are the textbook error bounds (Higham, *Accuracy and Stability of
/// Numerical Algorithms*, 2nd ed.), with `γₖ = k·u/(1 − k·u)` and `u = ε/2`:
/// - Cholesky (Thm 10.3): `‖ÛᵀÛ − A‖_F ≤ γ_{n+1}·‖|Ûᵀ|·|Û|‖_F ≤ γ_{n+1}·tr(A)`; two more
///   roundings for the stored reciprocal pivot, and `γₙ·tr(A)` for forming ÛᵀÛ here.
/// - Solving `A·x = b` (Thm 10.4: backward error `γ_{3n+1}·|Ûᵀ||Û|`): relative forward
///   error `≤ κ·η/(1 − κ·η)` with `η = γ_{3n+1}·tr(A)/‖A‖₂`.
/// - Triangular solves (Thm 8.5: backward error `γₙ·|T|`): relative forward error
///   `≤ κ(T)·η/(1 − κ(T)·η)`, `η = γₙ·√n`, and κ(Û) = √κ(A).
///
/// Both the kernel and the reference obey these bounds, so they differ by at most twice.
#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{RngAlgorithm, TestCaseError, TestRng, TestRunner};

    const MAX_N: usize = 64;

    fn gamma(k: usize) -> f64 {
        let ku = k as f64 * f64::EPSILON / 2.0;
        ku / (1.0 - ku)
    }

    /// `η·κ/(1 − η·κ)`: the relative forward error of a backward-stable solve; infinite
    /// when the bound says nothing (the strategies keep κ far below that).
    fn forward_bound(kappa: f64, eta: f64) -> f64 {
        let e = kappa * eta;
        if e < 1.0 {
            e / (1.0 - e)
        } else {
            f64::INFINITY
        }
    }

    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
        let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        norm(&d) / norm(b).max(f64::MIN_POSITIVE)
    }

    /// A deterministic runner: the same cases on every machine and every run.
    fn runner(cases: u32) -> TestRunner {
        TestRunner::new(cafm_testdata::proptest_config(cases))
    }

    /// An SPD test problem of size n with known condition number.
    #[derive(Debug, Clone)]
    struct Spd {
        n: usize,
        /// Row-major `Q·D·Qᵀ`, symmetric.
        a: Vec<f64>,
        /// Its eigenvalues (D's diagonal), largest first.
        eig: Vec<f64>,
        /// A right-hand side / true solution, unit entries at most.
        x: Vec<f64>,
    }

    impl Spd {
        fn kappa(&self) -> f64 {
            self.eig[0] / self.eig[self.n - 1]
        }
        fn trace(&self) -> f64 {
            self.eig.iter().sum()
        }
    }

    /// `Q·D·Qᵀ` with `Q = H₁·…·H_h` (Householder reflections of the given vectors).
    fn q_d_qt(n: usize, eig: &[f64], reflectors: &[Vec<f64>]) -> Vec<f64> {
        // Start from D and apply each reflection on both sides, A ← H·A·H with
        // H = I − 2vvᵀ/(vᵀv).
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = eig[i];
        }
        for v in reflectors {
            let vv: f64 = v.iter().map(|x| x * x).sum();
            if vv < 1e-3 {
                continue;
            }
            // A·H, then H·(A·H).
            for r in 0..n {
                let d: f64 = (0..n).map(|c| a[r * n + c] * v[c]).sum::<f64>() * 2.0 / vv;
                for c in 0..n {
                    a[r * n + c] -= d * v[c];
                }
            }
            for c in 0..n {
                let d: f64 = (0..n).map(|r| v[r] * a[r * n + c]).sum::<f64>() * 2.0 / vv;
                for r in 0..n {
                    a[r * n + c] -= d * v[r];
                }
            }
        }
        // Exact symmetry (the kernel reads the upper triangle, the reference the lower).
        for i in 0..n {
            for j in 0..i {
                let m = 0.5 * (a[i * n + j] + a[j * n + i]);
                a[i * n + j] = m;
                a[j * n + i] = m;
            }
        }
        a
    }

    /// SPD matrices of size n, κ log-uniform in [1, 10⁸], scale log-uniform in [10⁻³, 10³].
    fn spd(n: usize) -> impl Strategy<Value = Spd> {
        let h = n.min(4);
        (
            0.0f64..8.0,
            -3.0f64..3.0,
            prop::collection::vec(prop::collection::vec(-1.0f64..1.0, n), h),
            prop::collection::vec(-1.0f64..1.0, n),
        )
            .prop_map(move |(log_kappa, log_scale, reflectors, x)| {
                let scale = 10f64.powf(log_scale);
                let eig: Vec<f64> = (0..n)
                    .map(|i| {
                        let t = if n > 1 {
                            i as f64 / (n - 1) as f64
                        } else {
                            0.0
                        };
                        scale * 10f64.powf(-log_kappa * t)
                    })
                    .collect();
                let a = q_d_qt(n, &eig, &reflectors);
                Spd { n, a, eig, x }
            })
    }

    /// Textbook Cholesky–Banachiewicz, `A = L·Lᵀ` from the lower triangle, dividing.
    fn reference_cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
                if i == j {
                    let d = a[i * n + i] - s;
                    if d.is_nan() || d <= 0.0 {
                        return None;
                    }
                    l[i * n + i] = d.sqrt();
                } else {
                    l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
                }
            }
        }
        Some(l)
    }

    /// Textbook substitution `L·y = b`, L lower triangular, dividing by the pivots.
    fn reference_lower_solve(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; n];
        for i in 0..n {
            let s: f64 = (0..i).map(|k| l[i * n + k] * y[k]).sum();
            y[i] = (b[i] - s) / l[i * n + i];
        }
        y
    }

    /// Textbook substitution `Lᵀ·x = y`.
    fn reference_upper_solve(l: &[f64], n: usize, y: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; n];
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x[k]).sum();
            x[i] = (y[i] - s) / l[i * n + i];
        }
        x
    }

    /// The kernel's factor as a plain lower-triangular L = Ûᵀ (true pivots on the diagonal).
    fn kernel_factor_as_lower(u: &[f64], n: usize) -> Vec<f64> {
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            l[i * n + i] = 1.0 / u[i * n + i];
            for j in i + 1..n {
                l[j * n + i] = u[i * n + j];
            }
        }
        l
    }

    fn factor(p: &Spd) -> Result<Vec<f64>, TestCaseError> {
        let mut u = p.a.clone();
        prop_assert!(
            cholesky(&mut u, p.n),
            "SPD matrix rejected, κ = {:e}",
            p.kappa()
        );
        Ok(u)
    }

    #[test]
    fn cholesky_reproduces_a_within_its_backward_error_for_n_1_to_64() {
        for n in 1..=MAX_N {
            runner(16)
                .run(&spd(n), |p| {
                    let u = factor(&p)?;
                    let l = kernel_factor_as_lower(&u, n);
                    let mut err = 0.0;
                    for i in 0..n {
                        for j in 0..n {
                            let llt: f64 =
                                (0..=i.min(j)).map(|k| l[i * n + k] * l[j * n + k]).sum();
                            err += (llt - p.a[i * n + j]).powi(2);
                        }
                    }
                    let bound = (gamma(n + 3) + gamma(n)) * p.trace();
                    prop_assert!(
                        err.sqrt() <= bound,
                        "n = {n}: ‖ÛᵀÛ − A‖ = {:e} > {bound:e}",
                        err.sqrt()
                    );
                    // The same factor as the textbook algorithm's: both are exact factors of
                    // A + ΔA with ‖ΔA‖_F within the bound above, and a factor moves by at
                    // most κ·‖ΔA‖_F/‖A‖₂ relative to ‖L‖₂ ≤ ‖L‖_F (Sun 1991).
                    let r = reference_cholesky(&p.a, n).expect("reference factor");
                    let tol = forward_bound(p.kappa(), 2.0 * bound / p.eig[0]);
                    prop_assert!(
                        rel_diff(&l, &r) <= tol,
                        "n = {n}: factor differs by {:e} > {tol:e}",
                        rel_diff(&l, &r)
                    );
                    Ok(())
                })
                .unwrap();
        }
    }

    #[test]
    fn solves_match_the_truth_and_the_textbook_solve_for_n_1_to_64() {
        for n in 1..=MAX_N {
            runner(16)
                .run(&spd(n), |p| {
                    let u = factor(&p)?;
                    // b = A·x_true, rounded: ‖δb‖ ≤ γₙ·‖|A|‖₂·‖x‖ ≤ γₙ·√n·‖A‖₂·‖x‖.
                    let b: Vec<f64> = (0..n)
                        .map(|i| (0..n).map(|j| p.a[i * n + j] * p.x[j]).sum())
                        .collect();
                    let eta_a = gamma(3 * n + 1) * p.trace() / p.eig[0];
                    let eta_b = gamma(n) * (n as f64).sqrt();
                    let tol = forward_bound(p.kappa(), eta_a + eta_b);
                    // forward1 + backward, and forward on a 1-column matrix + backward.
                    let mut x1 = b.clone();
                    forward1(&u, n, &mut x1);
                    backward(&u, n, &mut x1);
                    let mut xw = b.clone();
                    forward(&u, n, &mut xw, 1, 0..1);
                    backward(&u, n, &mut xw);
                    let l = reference_cholesky(&p.a, n).expect("reference factor");
                    let xr = reference_upper_solve(&l, n, &reference_lower_solve(&l, n, &b));
                    for (what, x) in [("forward1", &x1), ("forward", &xw), ("reference", &xr)] {
                        let e = rel_diff(x, &p.x);
                        prop_assert!(
                            e <= tol,
                            "n = {n}, {what}: error {e:e} > {tol:e}, κ = {:e}",
                            p.kappa()
                        );
                    }
                    prop_assert!(rel_diff(&x1, &xr) <= 2.0 * tol);
                    Ok(())
                })
                .unwrap();
        }
    }

    /// The factor's triangular solves for many right-hand sides at once: `forward8` (all 8
    /// columns) and `forward` on any column range of any width, against the textbook
    /// substitution with the same factor, column by column; other columns untouched.
    #[test]
    fn multi_column_forward_solves_match_column_by_column_substitution() {
        let cases = (1..=MAX_N).prop_flat_map(|n| {
            (
                spd(n),
                1usize..=12,
                prop::collection::vec(-1.0f64..1.0, n * 12),
                any::<(usize, usize)>(),
            )
        });
        runner(512)
            .run(&cases, |(p, width, b, (c0, c1))| {
                let n = p.n;
                let u = factor(&p)?;
                let l = kernel_factor_as_lower(&u, n);
                let column = |y: &[f64], w: usize, c: usize| -> Vec<f64> {
                    (0..n).map(|i| y[i * w + c]).collect()
                };
                // One more rounding than Thm 8.5 counts: the kernel multiplies by the stored
                // reciprocal pivot, the reference divides by its reciprocal.
                let tol = 2.0 * forward_bound(p.kappa().sqrt(), gamma(n + 2) * (n as f64).sqrt());
                // forward8.
                let b8 = &b[..n * 8];
                let mut y8 = b8.to_vec();
                forward8::<8>(&u, n, &mut y8);
                for c in 0..8 {
                    let want = reference_lower_solve(&l, n, &column(b8, 8, c));
                    let e = rel_diff(&column(&y8, 8, c), &want);
                    prop_assert!(e <= tol, "forward8 n = {n}, column {c}: {e:e} > {tol:e}");
                }
                // The solver's six: the same columns, the padding untouched.
                let mut y6 = b8.to_vec();
                forward8::<6>(&u, n, &mut y6);
                for (i, (r6, r8)) in y6.chunks_exact(8).zip(y8.chunks_exact(8)).enumerate() {
                    prop_assert_eq!(&r6[..6], &r8[..6], "forward8::<6> n = {}, row {}", n, i);
                    prop_assert_eq!(&r6[6..], &b8[i * 8 + 6..i * 8 + 8]);
                }
                // forward on columns start..end of a width-`width` matrix.
                let start = c0 % width;
                let end = start + 1 + c1 % (width - start);
                let bw = &b[..n * width];
                let mut yw = bw.to_vec();
                forward(&u, n, &mut yw, width, start..end);
                for c in 0..width {
                    let got = column(&yw, width, c);
                    if (start..end).contains(&c) {
                        let want = reference_lower_solve(&l, n, &column(bw, width, c));
                        let e = rel_diff(&got, &want);
                        prop_assert!(
                            e <= tol,
                            "forward n = {n}, width {width}, column {c}: {e:e} > {tol:e}"
                        );
                    } else {
                        prop_assert_eq!(
                            got,
                            column(bw, width, c),
                            "column {} outside {}..{}",
                            c,
                            start,
                            end
                        );
                    }
                }
                Ok(())
            })
            .unwrap();
    }

    /// A clearly indefinite matrix (one eigenvalue −λ_max/10) and non-finite input are
    /// rejected, for every n.
    #[test]
    fn cholesky_rejects_indefinite_and_non_finite_matrices() {
        for n in 1..=MAX_N {
            runner(4)
                .run(&spd(n), |p| {
                    let mut eig = p.eig.clone();
                    let last = n - 1;
                    eig[last] = -0.1 * eig[0];
                    // One reflector built from x is enough to make the matrix dense.
                    let v: Vec<f64> = p.x.iter().map(|x| x + 1.5).collect();
                    let mut a = q_d_qt(n, &eig, &[v]);
                    prop_assert!(!cholesky(&mut a, n), "indefinite n = {n} accepted");
                    let mut a = p.a.clone();
                    a[last * n + last] = f64::NAN;
                    prop_assert!(!cholesky(&mut a, n), "NaN pivot n = {n} accepted");
                    let mut a = p.a.clone();
                    a[0] = f64::INFINITY;
                    prop_assert!(!cholesky(&mut a, n), "infinite pivot n = {n} accepted");
                    Ok(())
                })
                .unwrap();
        }
    }

    /// `sym_matvec` is the plain column-order sum, bit for bit, for every n and block
    /// shape the solver and the lanes use (the last block's overlap included, and the
    /// `CROSS` terms left out), and each entry is emitted exactly once.
    #[test]
    fn sym_matvec_is_the_column_order_sum_bit_for_bit() {
        fn check<const J: usize, const B: usize, const CROSS: bool>(
            n: usize,
            g: &[f64],
            v: &[f64],
        ) {
            let mut got = vec![f64::NAN; J * n];
            let mut count = vec![0; J * n];
            sym_matvec::<J, B, CROSS>(g, n, v, |j, row, x| {
                got[j * n + row] = x;
                count[j * n + row] += 1;
            });
            for j in 0..J {
                for row in 0..n {
                    let mut want = 0.0;
                    for col in 0..n {
                        if !(CROSS && col % 3 == j) {
                            want += g[col * n + row] * v[j * n + col];
                        }
                    }
                    let i = j * n + row;
                    assert_eq!(count[i], 1, "n = {n}, J = {J}, B = {B}, entry {i}");
                    assert_eq!(
                        got[i].to_bits(),
                        want.to_bits(),
                        "n = {n}, J = {J}, B = {B}"
                    );
                }
            }
        }
        let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
        for n in 1..=MAX_N {
            let mut g = vec![0.0; n * n];
            for r in 0..n {
                for c in 0..=r {
                    let x = f64::from(rng.next_u32()) / f64::from(u32::MAX) - 0.5;
                    g[r * n + c] = x;
                    g[c * n + r] = x;
                }
            }
            let v: Vec<f64> = (0..3 * n)
                .map(|_| f64::from(rng.next_u32()) / f64::from(u32::MAX) - 0.5)
                .collect();
            check::<1, 8, false>(n, &g, &v);
            check::<3, 4, false>(n, &g, &v);
            check::<1, 1, false>(n, &g, &v);
            check::<3, 4, true>(n, &g, &v);
            check::<3, 1, true>(n, &g, &v);
        }
    }

    /// `dot_s` is `dot` bit for bit, with AVX2's four-wide vectors where the CPU has them
    /// and through the scalar fallback, for every length up to 64 (every remainder) and
    /// values spanning many magnitudes (so that a change of summation order would show:
    /// `(s0 + s2) + (s1 + s3)` fails it).
    #[test]
    fn dot_s_is_dot_bit_for_bit() {
        let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
        let mut value = || {
            let m = f64::from(rng.next_u32()) / f64::from(u32::MAX) - 0.5;
            m * 2f64.powi((rng.next_u32() % 40) as i32 - 20)
        };
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        let v3 = pulp::x86::V3::try_new();
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        if v3.is_none() {
            cafm_testdata::skip(
                "dot_s_is_dot_bit_for_bit",
                "no AVX2 on this CPU, the vector form is not checked",
            );
        }
        for n in 0..=MAX_N {
            for _ in 0..20 {
                let a: Vec<f64> = (0..n).map(|_| value()).collect();
                let b: Vec<f64> = (0..n + 3).map(|_| value()).collect();
                let want = dot(&a, &b).to_bits();
                assert_eq!(
                    dot_s(pulp::Scalar::new(), &a, &b).to_bits(),
                    want,
                    "n = {n}"
                );
                #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
                if let Some(v3) = v3 {
                    assert_eq!(dot_s(v3, &a, &b).to_bits(), want, "n = {n}, AVX2");
                }
            }
        }
    }
}
