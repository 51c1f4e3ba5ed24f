//! The dense kernels of [`crate::linalg`] on lanes: each lane gets the scalar kernel's
//! operations in the scalar kernel's order, so its bits, whatever the instruction set.

use crate::model_data::NP;

use super::f8::{F8, LANES, Lanes, Mask};

/// [`crate::linalg::sym_matvec`] per lane: every entry summed in the same column order
/// (from G's rows, equal to its columns; the same `CROSS` terms left out), `B` rows at a
/// time for independent chains.
#[inline(always)]
pub(super) fn sym_matvec<const J: usize, const B: usize, const CROSS: bool, S: Lanes>(
    simd: S,
    g: &[f64],
    n: usize,
    v: &[F8],
    mut emit: impl FnMut(usize, usize, F8),
) {
    if n < B {
        return sym_matvec::<J, 1, CROSS, S>(simd, g, n, v, emit);
    }
    let mut r0 = 0;
    while r0 < n {
        // As in the scalar kernel, the last block ends at n.
        let start = r0.min(n - B);
        let mut acc = [[F8::default(); B]; J];
        let vs: [&[F8]; J] = std::array::from_fn(|j| &v[j * n..][..n]);
        // acc[q] += G[row q][col]·v[col], the B entries `g` of one column.
        #[inline(always)]
        fn axpy<const B: usize, S: Lanes>(simd: S, acc: &mut [F8; B], g: [f64; B], v: &F8) {
            let vv = S::v(v);
            for (x, g) in acc.iter_mut().zip(g) {
                let (xv, gs) = (S::v_mut(x), simd.splat(g));
                for h in 0..xv.len() {
                    xv[h] = simd.add(xv[h], simd.mul(gs, vv[h]));
                }
            }
        }
        // G's columns are read from its rows (one slice per column and block; indexing
        // the block's B rows per column paid a bounds check for each).
        if CROSS && J == 3 && n.is_multiple_of(3) {
            // As in the scalar kernel: column 3i + a feeds the two vectors j ≠ a.
            let (mut a0, mut a1, mut a2) =
                ([F8::default(); B], [F8::default(); B], [F8::default(); B]);
            let (v0, v1, v2) = (
                vs[0].as_chunks::<3>().0,
                vs[1 % J].as_chunks::<3>().0,
                vs[2 % J].as_chunks::<3>().0,
            );
            // Rows 3t.. of G, three at a time: their entries start.. are the block rows'
            // columns 3t + a (G is exactly symmetric).
            // (Zipped: no index checked per row triple.)
            let rows = g.chunks_exact(3 * n).zip(v0).zip(v1).zip(v2);
            for (((g3, x0), x1), x2) in rows {
                let col = |a: usize| -> [f64; B] {
                    g3[a * n + start..][..B].try_into().expect("B entries")
                };
                let (c0, c1, c2) = (col(0), col(1), col(2));
                axpy(simd, &mut a1, c0, &x1[0]);
                axpy(simd, &mut a2, c0, &x2[0]);
                axpy(simd, &mut a0, c1, &x0[1]);
                axpy(simd, &mut a2, c1, &x2[1]);
                axpy(simd, &mut a0, c2, &x0[2]);
                axpy(simd, &mut a1, c2, &x1[2]);
            }
            acc[0] = a0;
            acc[1 % J] = a1;
            acc[2 % J] = a2;
        } else if J == 1 && !CROSS {
            // The common case, its column loop zipped (no index to check per column).
            let a = &mut acc[0];
            for (grow, vc) in g.chunks_exact(n).zip(vs[0]) {
                let gc: [f64; B] = grow[start..][..B].try_into().expect("B entries");
                axpy(simd, a, gc, vc);
            }
        } else {
            // Column col of the block's rows is row col's entries start.., contiguous
            // (G is exactly symmetric): one slice per column instead of B indexings.
            for (col, grow) in g.chunks_exact(n).take(n).enumerate() {
                let gc: [f64; B] = grow[start..][..B].try_into().expect("B entries");
                for (j, (a, vj)) in acc.iter_mut().zip(&vs).enumerate() {
                    if !(CROSS && j == col % 3) {
                        axpy(simd, a, gc, &vj[col]);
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

/// [`crate::linalg::dot`] of two lane vectors.
#[inline(always)]
pub(super) fn dot_l<S: Lanes>(simd: S, a: &[F8], b: &[F8]) -> F8 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [F8::default(); 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for j in 0..4 {
            let (sv, xv, yv) = (S::v_mut(&mut acc[j]), S::v(&x[j]), S::v(&y[j]));
            for h in 0..sv.len() {
                sv[h] = simd.add(sv[h], simd.mul(xv[h], yv[h]));
            }
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += *x * *y;
    }
    s
}

/// [`crate::linalg::cholesky`], blocked the same way (pivots in fours, each trailing
/// element updated by the block's four pivots in one pass: `(((x − a·u) − b·v) − …)`, the
/// same operations in the same order as four single updates), so that a trailing element
/// is loaded and stored once per four updates. The mask says which lanes were positive
/// definite (a failed lane goes on computing garbage that is then discarded).
#[inline(always)]
pub(super) fn cholesky<S: Lanes>(simd: S, a: &mut [F8], n: usize) -> Mask {
    // 0 while every pivot of the lane was positive and finite (a select per pivot in
    // vector registers instead of eight boolean updates).
    let mut bad = F8::default();
    let mut k = 0;
    while k < n {
        let bs = (n - k).min(4);
        let (head, tail) = a.split_at_mut((k + bs) * n);
        let block = &mut head[k * n..];
        // The block's own rows, one pivot at a time.
        for p in 0..bs {
            let (done, rest) = block.split_at_mut((p + 1) * n);
            let row_p = &mut done[p * n..];
            let kp = k + p;
            let d = row_p[kp];
            let (bv, dv) = (S::v_mut(&mut bad), S::v(&d));
            for h in 0..bv.len() {
                bv[h] = simd.flag_bad_pivot(dv[h], bv[h]);
            }
            let inv = F8::splat(1.0) / d.sqrt();
            row_p[kp] = inv;
            // Only the diagonal block here; the columns right of it follow in one sweep.
            let end = k + bs;
            for v in &mut row_p[kp + 1..end] {
                *v *= inv;
            }
            for (q, row_q) in rest.chunks_exact_mut(n).enumerate() {
                let j = kp + 1 + q;
                let u = row_p[j];
                for (x, v) in row_q[j..end].iter_mut().zip(&row_p[j..end]) {
                    *x -= u * *v;
                }
            }
        }
        let rows = tail.chunks_exact_mut(n);
        // (A block of fewer than four is the last one: nothing lies right of it.)
        if bs == 4 {
            let (r0, r) = block.split_at_mut(n);
            let (r1, r) = r.split_at_mut(n);
            let (r2, r3) = r.split_at_mut(n);
            // The block's rows right of the diagonal block, a column at a time: each entry
            // gets the row-at-a-time loop's operations in its order (the updates by the
            // block's earlier pivot rows, then the scaling), with the four entries in
            // registers instead of ten passes that load and store them.
            let (i0, i1, i2, i3) = (r0[k], r1[k + 1], r2[k + 2], r3[k + 3]);
            let (m01, m02, m03) = (r0[k + 1], r0[k + 2], r0[k + 3]);
            let (m12, m13, m23) = (r1[k + 2], r1[k + 3], r2[k + 3]);
            let (i0, i1, i2, i3) = (S::v(&i0), S::v(&i1), S::v(&i2), S::v(&i3));
            let (m01, m02, m03) = (S::v(&m01), S::v(&m02), S::v(&m03));
            let (m12, m13, m23) = (S::v(&m12), S::v(&m13), S::v(&m23));
            let (sub, mul) = (|a, b| simd.sub(a, b), |a, b| simd.mul(a, b));
            let m = n - k - 4;
            let (x0, x1, x2, x3) = (
                &mut r0[k + 4..][..m],
                &mut r1[k + 4..][..m],
                &mut r2[k + 4..][..m],
                &mut r3[k + 4..][..m],
            );
            for c in 0..m {
                let (c0, c1, c2, c3) = (
                    S::v_mut(&mut x0[c]),
                    S::v_mut(&mut x1[c]),
                    S::v_mut(&mut x2[c]),
                    S::v_mut(&mut x3[c]),
                );
                for h in 0..c0.len() {
                    let y0 = mul(c0[h], i0[h]);
                    let y1 = mul(sub(c1[h], mul(m01[h], y0)), i1[h]);
                    let y2 = mul(sub(sub(c2[h], mul(m02[h], y0)), mul(m12[h], y1)), i2[h]);
                    let t3 = sub(sub(c3[h], mul(m03[h], y0)), mul(m13[h], y1));
                    c3[h] = mul(sub(t3, mul(m23[h], y2)), i3[h]);
                    (c0[h], c1[h], c2[h]) = (y0, y1, y2);
                }
            }
            let (r0, r1, r2, r3) = (&*r0, &*r1, &*r2, &*r3);
            // The trailing rows in pairs (i, i + 1), one vector of the lanes at a time with
            // both rows' four multipliers in registers: a column's four pivot-row entries
            // are loaded once for two rows (loads, not arithmetic, bounded this loop).
            // Each entry gets the same four updates in the same order as alone.
            let halves = S::v(&r0[k]).len();
            let trailing = &mut tail[..(n - k - 4) * n];
            let mut pairs = trailing.chunks_exact_mut(2 * n);
            let mut i = k + 4;
            for pair in &mut pairs {
                let (ri, rj) = pair.split_at_mut(n);
                let m = n - i - 1;
                let (di, xi) = ri[i..].split_at_mut(1);
                let (xi, xj) = (&mut xi[..m], &mut rj[i + 1..][..m]);
                let (u0, u1, u2, u3) = (
                    &r0[i + 1..][..m],
                    &r1[i + 1..][..m],
                    &r2[i + 1..][..m],
                    &r3[i + 1..][..m],
                );
                let (a0, a1, a2, a3) = (S::v(&r0[i]), S::v(&r1[i]), S::v(&r2[i]), S::v(&r3[i]));
                let (b0, b1, b2, b3) = (
                    S::v(&r0[i + 1]),
                    S::v(&r1[i + 1]),
                    S::v(&r2[i + 1]),
                    S::v(&r3[i + 1]),
                );
                for h in 0..halves {
                    let (a0, a1, a2, a3) = (a0[h], a1[h], a2[h], a3[h]);
                    let (b0, b1, b2, b3) = (b0[h], b1[h], b2[h], b3[h]);
                    // Row i's diagonal entry, whose column row i + 1 does not reach.
                    let d = &mut S::v_mut(&mut di[0])[h];
                    let t = sub(sub(*d, mul(a0, a0)), mul(a1, a1));
                    *d = sub(sub(t, mul(a2, a2)), mul(a3, a3));
                    let cols = xi.iter_mut().zip(xj.iter_mut());
                    let us = u0.iter().zip(u1).zip(u2).zip(u3);
                    for ((x, y), (((w0, w1), w2), w3)) in cols.zip(us) {
                        let (w0, w1, w2, w3) = (S::v(w0)[h], S::v(w1)[h], S::v(w2)[h], S::v(w3)[h]);
                        let xv = &mut S::v_mut(x)[h];
                        let t = sub(sub(*xv, mul(a0, w0)), mul(a1, w1));
                        *xv = sub(sub(t, mul(a2, w2)), mul(a3, w3));
                        let yv = &mut S::v_mut(y)[h];
                        let t = sub(sub(*yv, mul(b0, w0)), mul(b1, w1));
                        *yv = sub(sub(t, mul(b2, w2)), mul(b3, w3));
                    }
                }
                i += 2;
            }
            if let Some(row_i) = pairs.into_remainder().get_mut(..n) {
                let (a0, a1, a2, a3) = (r0[i], r1[i], r2[i], r3[i]);
                // Five slices of one length and one index: a single offset register
                // instead of five pointers to step.
                let m = n - i;
                let (x, u0, u1, u2, u3) = (
                    &mut row_i[i..][..m],
                    &r0[i..][..m],
                    &r1[i..][..m],
                    &r2[i..][..m],
                    &r3[i..][..m],
                );
                let (a0, a1, a2, a3) = (S::v(&a0), S::v(&a1), S::v(&a2), S::v(&a3));
                for j in 0..m {
                    let xv = S::v_mut(&mut x[j]);
                    let (w0, w1, w2, w3) = (S::v(&u0[j]), S::v(&u1[j]), S::v(&u2[j]), S::v(&u3[j]));
                    for h in 0..xv.len() {
                        let t = sub(sub(xv[h], mul(a0[h], w0[h])), mul(a1[h], w1[h]));
                        xv[h] = sub(sub(t, mul(a2[h], w2[h])), mul(a3[h], w3[h]));
                    }
                }
            }
        } else {
            for (off, row_i) in rows.enumerate() {
                let i = k + bs + off;
                for row_p in block.chunks_exact(n).take(bs) {
                    let u = row_p[i];
                    for (x, v) in row_i[i..].iter_mut().zip(&row_p[i..]) {
                        *x -= u * *v;
                    }
                }
            }
        }
        k += bs;
    }
    std::array::from_fn(|l| bad.0[l] == 0.0)
}

/// [`crate::linalg::forward1`].
#[inline(always)]
pub(super) fn forward1<S: Lanes>(simd: S, u: &[F8], n: usize, y: &mut [F8]) {
    // Dot form (as forward6): entry j's running sum stays in registers while the solved
    // entries above it are subtracted in order, the axpy form's operations on it. Two
    // entries at a time, sharing the loads of the solved ones: entry j + 1 then takes its
    // term of entry j last, as it would alone.
    let mut j = 0;
    while j + 1 < n {
        let (done, rest) = y[..n].split_at_mut(j);
        let (mut a0, mut a1) = (rest[0], rest[1]);
        let (v0, v1) = (S::v_mut(&mut a0), S::v_mut(&mut a1));
        for (urow, yi) in u.chunks_exact(n).zip(done.iter()) {
            let (u0, u1, yv) = (S::v(&urow[j]), S::v(&urow[j + 1]), S::v(yi));
            for h in 0..v0.len() {
                v0[h] = simd.sub(v0[h], simd.mul(yv[h], u0[h]));
                v1[h] = simd.sub(v1[h], simd.mul(yv[h], u1[h]));
            }
        }
        let y0 = a0 * u[j * n + j];
        let (yv, uj) = (S::v(&y0), S::v(&u[j * n + j + 1]));
        let v1 = S::v_mut(&mut a1);
        for h in 0..v1.len() {
            v1[h] = simd.sub(v1[h], simd.mul(yv[h], uj[h]));
        }
        rest[0] = y0;
        rest[1] = a1 * u[(j + 1) * n + j + 1];
        j += 2;
    }
    if j < n {
        let (done, rest) = y[..n].split_at_mut(j);
        let mut acc = rest[0];
        let av = S::v_mut(&mut acc);
        for (urow, yi) in u.chunks_exact(n).zip(done.iter()) {
            let (uv, yv) = (S::v(&urow[j]), S::v(yi));
            for h in 0..av.len() {
                av[h] = simd.sub(av[h], simd.mul(yv[h], uv[h]));
            }
        }
        rest[0] = acc * u[j * n + j];
    }
}

/// [`crate::linalg::forward8`] on the six pose columns.
#[inline(always)]
pub(super) fn forward6<S: Lanes>(simd: S, u: &[F8], n: usize, y: &mut [[F8; NP]]) {
    // Dot form, as the scalar kernel: row j's six running sums stay in registers while
    // the solved rows above it are subtracted in order (the axpy form stored all six
    // after every pivot row).
    for j in 0..n {
        let (done, rest) = y[..n].split_at_mut(j);
        let mut acc = rest[0];
        for (urow, yi) in u.chunks_exact(n).zip(done.iter()) {
            let uv = S::v(&urow[j]);
            for (a, b) in acc.iter_mut().zip(yi) {
                let (av, bv) = (S::v_mut(a), S::v(b));
                for h in 0..av.len() {
                    av[h] = simd.sub(av[h], simd.mul(uv[h], bv[h]));
                }
            }
        }
        let inv = u[j * n + j];
        for a in acc.iter_mut() {
            *a *= inv;
        }
        rest[0] = acc;
    }
}

/// [`crate::linalg::backward`]: each dot [`dot_l`]'s operations in its order, its four
/// running sums kept as vectors in registers for all of the lanes' vectors at once
/// (through `dot_l`'s `F8` sums the compiler keeps them in memory).
#[inline(always)]
pub(super) fn backward<S: Lanes>(simd: S, u: &[F8], n: usize, y: &mut [F8]) {
    let (u, y) = (&u[..n * n], &mut y[..n]);
    let hn = S::v(&F8::default()).len();
    for i in (0..n).rev() {
        let row = &u[i * n..(i + 1) * n];
        let (head, tail) = y.split_at_mut(i + 1);
        let yi = &mut head[i];
        if let Some((y1, rest)) = tail.split_first() {
            let (a, b) = (&row[i + 2..], rest);
            let zero = simd.splat(0.0);
            let mut acc = [[zero; 4]; LANES];
            let (ca, cb) = (a.as_chunks::<4>(), b.as_chunks::<4>());
            for (x, w) in ca.0.iter().zip(cb.0) {
                for j in 0..4 {
                    let (xv, wv) = (S::v(&x[j]), S::v(&w[j]));
                    for h in 0..hn {
                        acc[h][j] = simd.add(acc[h][j], simd.mul(xv[h], wv[h]));
                    }
                }
            }
            let (u1, y1v) = (S::v(&row[i + 1]), S::v(y1));
            let ui = S::v(&row[i]);
            let yv = S::v_mut(yi);
            for h in 0..hn {
                let a = acc[h];
                let mut s = simd.add(simd.add(a[0], a[1]), simd.add(a[2], a[3]));
                for (x, w) in ca.1.iter().zip(cb.1) {
                    s = simd.add(s, simd.mul(S::v(x)[h], S::v(w)[h]));
                }
                let v = simd.sub(simd.sub(yv[h], s), simd.mul(u1[h], y1v[h]));
                yv[h] = simd.mul(v, ui[h]);
            }
        } else {
            *yi *= row[i];
        }
    }
}
