//! Algorithm 1 step (a) on eight lanes: the lane form of [`cafm_affine::estimate`] (Gold
//! Standard affine camera, H&Z Alg. 7.2) followed by
//! [`AffineCamera::to_weak_perspective`], for eight problems that share one landmark
//! mask.
//!
//! Only the common path is laned, with the scalar code's operations in the scalar code's
//! order, so a lane that takes it gets the scalar result bit for bit. Every branch the
//! scalar code can take away from that path (a non-finite value, too few points, the
//! huge-weight rescaling, a degenerate or nearly coplanar configuration that needs the
//! Jacobi eigenvalues, a rank-deficient camera) marks the lane, and the caller runs the
//! scalar code itself on it: rare branches stay in one place, the scalar oracle.

use cafm_affine::{AffineCamera, CLEAR_RATIO, COINCIDENT_TOL, MIN_POINTS, RANK_TOL};
use cafm_camera::{Rotation, WeakPerspective};

use super::f8::{F8, LANES, Lanes, Mask, and, finite};

/// Per lane: `Some(camera)` where the laned common path applies (the scalar
/// `estimate(x, u, Some(w))?.to_weak_perspective()` returns exactly this), `None` where
/// the caller must run the scalar code (which then decides, error or not).
///
/// Every lane's weights are positive (the rows were grouped by the mask of positive
/// weights), so no point is skipped.
#[inline(always)]
pub(super) fn weak_perspective<S: Lanes>(
    simd: S,
    x: &[[F8; 3]],
    u: &[[F8; 2]],
    w: &[F8],
) -> [Option<WeakPerspective>; LANES] {
    let (rows, mut ok) = affine(simd, x, u, w);
    let (m1, m2, t, mu, tau, ok2) = polar(&rows);
    ok = and(ok, ok2);
    std::array::from_fn(|l| {
        if !ok[l] {
            return None;
        }
        // `Rotation::from_two_rows` checks and polishes: scalar per lane (a dozen flops).
        let rotation = Rotation::from_two_rows(m1.map(|v| v.0[l]), m2.map(|v| v.0[l])).ok()?;
        Some(WeakPerspective {
            scale: mu.0[l] * 0.5 * tau.0[l],
            rotation,
            translation: [t[0].0[l], t[1].0[l]],
        })
    })
}

/// The scalar `estimate_with`'s common path: the 2 × 4 camera per lane, and which lanes
/// took that path.
#[inline(always)]
fn affine<S: Lanes>(simd: S, x: &[[F8; 3]], u: &[[F8; 2]], w: &[F8]) -> ([[F8; 4]; 2], Mask) {
    let n = x.len().min(u.len()).min(w.len());
    let mut ok = [n >= MIN_POINTS; LANES];
    // centroid_sums with scale 1 (`w·1` is `w`), one vector of the lanes at a time.
    let mut w_sum = F8::default();
    let mut c3 = [F8::default(); 3];
    let mut c2 = [F8::default(); 2];
    let (mut lo3, mut hi3) = ([F8::default(); 3], [F8::default(); 3]);
    let (mut lo2, mut hi2) = ([F8::default(); 2], [F8::default(); 2]);
    let (mut all_finite, mut w_min) = (F8::default(), F8::default());
    let (add, mul) = (|a, b| simd.add(a, b), |a, b| simd.mul(a, b));
    let (min, max) = (|a, b| simd.min(a, b), |a, b| simd.max(a, b));
    for h in 0..S::v(&w_sum).len() {
        let at = |v: &F8| S::v(v)[h];
        let z = simd.splat(0.0);
        let (inf, ninf) = (simd.splat(f64::INFINITY), simd.splat(f64::NEG_INFINITY));
        let (mut fin, mut ws, mut wl) = (z, z, inf);
        let (mut c3h, mut lo3h, mut hi3h) = ([z; 3], [inf; 3], [ninf; 3]);
        let (mut c2h, mut lo2h, mut hi2h) = ([z; 2], [inf; 2], [ninf; 2]);
        for ((p, q), wi) in x[..n].iter().zip(&u[..n]).zip(&w[..n]) {
            let wi = at(wi);
            let (p, q) = ([at(&p[0]), at(&p[1]), at(&p[2])], [at(&q[0]), at(&q[1])]);
            // NaN/∞ anywhere poisons the sum (so may an overflow, which sends a lane to
            // the scalar code): one test at the end instead of one per value. The raw
            // min and max below are then f64's on every lane that is kept.
            let all = add(add(add(wi, p[0]), add(p[1], p[2])), add(q[0], q[1]));
            fin = add(fin, mul(all, z));
            ws = add(ws, wi);
            wl = min(wl, wi);
            for k in 0..3 {
                c3h[k] = add(c3h[k], mul(wi, p[k]));
                lo3h[k] = min(lo3h[k], p[k]);
                hi3h[k] = max(hi3h[k], p[k]);
            }
            for k in 0..2 {
                c2h[k] = add(c2h[k], mul(wi, q[k]));
                lo2h[k] = min(lo2h[k], q[k]);
                hi2h[k] = max(hi2h[k], q[k]);
            }
        }
        let put = |dst: &mut F8, v| S::v_mut(dst)[h] = v;
        put(&mut all_finite, fin);
        put(&mut w_sum, ws);
        put(&mut w_min, wl);
        for k in 0..3 {
            put(&mut c3[k], c3h[k]);
            put(&mut lo3[k], lo3h[k]);
            put(&mut hi3[k], hi3h[k]);
        }
        for k in 0..2 {
            put(&mut c2[k], c2h[k]);
            put(&mut lo2[k], lo2h[k]);
            put(&mut hi2[k], hi2h[k]);
        }
    }
    // Every weight positive (a NaN one fails `all_finite`).
    let positive = w_min.gt(F8::splat(0.0));
    ok = and(ok, and(positive, finite(&[all_finite])));
    // Huge weights (non-finite sums) take the scalar rescaling.
    ok = and(ok, finite(&[w_sum, c3[0], c3[1], c3[2], c2[0], c2[1]]));
    let extent3 = F8::splat(0.0)
        .max(hi3[0] - lo3[0])
        .max(hi3[1] - lo3[1])
        .max(hi3[2] - lo3[2]);
    let extent2 = F8::splat(0.0).max(hi2[0] - lo2[0]).max(hi2[1] - lo2[1]);
    let c3 = c3.map(|v| v / w_sum);
    let c2 = c2.map(|v| v / w_sum);
    ok = and(
        ok,
        finite(&[c3[0], c3[1], c3[2], c2[0], c2[1], extent3 + extent2]),
    );
    let mag3 = F8::splat(0.0)
        .max(c3[0].abs())
        .max(c3[1].abs())
        .max(c3[2].abs())
        + extent3;
    let mag2 = c2[0].abs().max(c2[1].abs()) + extent2;
    ok = and(ok, extent3.gt(F8::splat(COINCIDENT_TOL) * mag3));
    ok = and(ok, extent2.gt(F8::splat(COINCIDENT_TOL) * mag2));
    let one = F8::splat(1.0);
    let (e3, e2) = (one / extent3, one / extent2);

    let (mut d3, mut d2) = (F8::default(), F8::default());
    let mut s = [F8::default(); 6];
    let mut b = [[F8::default(); 3]; 2];
    // One vector of the lanes at a time (`h`), so that the fourteen sums stay in registers
    // (all eight lanes at once would spill them); per lane the same operations in the same
    // order.
    let (add, sub, mul) = (
        |a, b| simd.add(a, b),
        |a, b| simd.sub(a, b),
        |a, b| simd.mul(a, b),
    );
    for h in 0..S::v(&e3).len() {
        let at = |v: &F8| S::v(v)[h];
        let (c30, c31, c32, c20, c21) =
            (at(&c3[0]), at(&c3[1]), at(&c3[2]), at(&c2[0]), at(&c2[1]));
        let (e3, e2) = (at(&e3), at(&e2));
        let z = simd.splat(0.0);
        let (mut d3h, mut d2h, mut sh, mut bh) = (z, z, [z; 6], [[z; 3]; 2]);
        for ((p, q), wi) in x[..n].iter().zip(&u[..n]).zip(&w[..n]) {
            let wi = at(wi);
            let x = [
                mul(sub(at(&p[0]), c30), e3),
                mul(sub(at(&p[1]), c31), e3),
                mul(sub(at(&p[2]), c32), e3),
            ];
            let u = [mul(sub(at(&q[0]), c20), e2), mul(sub(at(&q[1]), c21), e2)];
            let n3 = add(add(mul(x[0], x[0]), mul(x[1], x[1])), mul(x[2], x[2]));
            d3h = add(d3h, mul(wi, simd.sqrt(n3)));
            d2h = add(
                d2h,
                mul(wi, simd.sqrt(add(mul(u[0], u[0]), mul(u[1], u[1])))),
            );
            let wx = [mul(wi, x[0]), mul(wi, x[1]), mul(wi, x[2])];
            sh[0] = add(sh[0], mul(wx[0], x[0]));
            sh[1] = add(sh[1], mul(wx[0], x[1]));
            sh[2] = add(sh[2], mul(wx[0], x[2]));
            sh[3] = add(sh[3], mul(wx[1], x[1]));
            sh[4] = add(sh[4], mul(wx[1], x[2]));
            sh[5] = add(sh[5], mul(wx[2], x[2]));
            for (bk, uk) in bh.iter_mut().zip(u) {
                bk[0] = add(bk[0], mul(wx[0], uk));
                bk[1] = add(bk[1], mul(wx[1], uk));
                bk[2] = add(bk[2], mul(wx[2], uk));
            }
        }
        S::v_mut(&mut d3)[h] = d3h;
        S::v_mut(&mut d2)[h] = d2h;
        for (sk, v) in s.iter_mut().zip(sh) {
            S::v_mut(sk)[h] = v;
        }
        for (bk, vk) in b.iter_mut().zip(bh) {
            for (bkc, v) in bk.iter_mut().zip(vk) {
                S::v_mut(bkc)[h] = v;
            }
        }
    }
    let (d3, d2) = (d3 / w_sum, d2 / w_sum);
    let k3 = F8::splat(3f64.sqrt()) / d3;
    let k2 = F8::splat(2f64.sqrt()) / d2;
    let s = s.map(|v| v * (k3 * k3));
    let b = b.map(|r| r.map(|v| v * (k3 * k2)));

    let tr = s[0] + s[3] + s[5];
    let c2_minors =
        (s[0] * s[3] - s[1] * s[1]) + (s[0] * s[5] - s[2] * s[2]) + (s[3] * s[5] - s[4] * s[4]);
    // cholesky3, its pivots tested per lane.
    let [s00, s01, s02, s11, s12, s22] = s;
    let zero = F8::splat(0.0);
    ok = and(ok, s00.gt(zero));
    let l00 = s00.sqrt();
    let l10 = s01 / l00;
    let l20 = s02 / l00;
    let dd1 = s11 - l10 * l10;
    ok = and(ok, dd1.gt(zero));
    let l11 = dd1.sqrt();
    let l21 = (s12 - l20 * l10) / l11;
    let dd2 = s22 - l20 * l20 - l21 * l21;
    ok = and(ok, dd2.gt(zero));
    let l22 = dd2.sqrt();
    let det = {
        let v = l00 * l11 * l22;
        v * v
    };
    // Scatters that are not clearly non-coplanar need the Jacobi eigenvalues: scalar.
    ok = and(ok, c2_minors.gt(F8::splat(1e-6) * tr * tr));
    ok = and(ok, det.gt(F8::splat(CLEAR_RATIO) * tr * c2_minors));

    let ratio = (k3 / k2) * (e3 / e2);
    let mut rows = [[F8::default(); 4]; 2];
    for (row, (bk, ck)) in rows.iter_mut().zip(b.iter().zip(c2)) {
        // cholesky3_solve.
        let z0 = bk[0] / l00;
        let z1 = (bk[1] - l10 * z0) / l11;
        let z2 = (bk[2] - l20 * z0 - l21 * z1) / l22;
        let x2 = z2 / l22;
        let x1 = (z1 - l21 * x2) / l11;
        let x0 = (z0 - l10 * x1 - l20 * x2) / l00;
        let a = [x0 * ratio, x1 * ratio, x2 * ratio];
        *row = [
            a[0],
            a[1],
            a[2],
            ck - (a[0] * c3[0] + a[1] * c3[1] + a[2] * c3[2]),
        ];
    }
    ok = and(ok, finite(&rows[0]));
    ok = and(ok, finite(&rows[1]));
    (rows, ok)
}

#[inline(always)]
fn dot(a: [F8; 3], b: [F8; 3]) -> F8 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross(a: [F8; 3], b: [F8; 3]) -> [F8; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `AffineCamera::to_weak_perspective` up to the two rows it hands to
/// `Rotation::from_two_rows`: (row 1, row 2, t, μ, τ, which lanes are full rank).
#[inline(always)]
#[allow(
    clippy::type_complexity,
    reason = "the scalar function's intermediate values"
)]
fn polar(rows: &[[F8; 4]; 2]) -> ([F8; 3], [F8; 3], [F8; 2], F8, F8, Mask) {
    let [r0, r1] = *rows;
    let mu = F8::splat(0.0)
        .max(r0[0].abs())
        .max(r0[1].abs())
        .max(r0[2].abs())
        .max(r1[0].abs())
        .max(r1[1].abs())
        .max(r1[2].abs());
    let mut ok: Mask = std::array::from_fn(|l| mu.0[l] != 0.0);
    let inv = F8::splat(1.0) / mu;
    let m1 = [r0[0] * inv, r0[1] * inv, r0[2] * inv];
    let m2 = [r1[0] * inv, r1[1] * inv, r1[2] * inv];
    let (a, b, c) = (dot(m1, m1), dot(m1, m2), dot(m2, m2));
    let s = dot(cross(m1, m2), cross(m1, m2)).sqrt();
    let tau = (a + c + F8::splat(2.0) * s).sqrt();
    ok = and(ok, s.gt(F8::splat(RANK_TOL) * (a + c)));
    let k = F8::splat(1.0) / (tau * s);
    let q1: [F8; 3] = std::array::from_fn(|j| k * ((c + s) * m1[j] - b * m2[j]));
    let q2: [F8; 3] = std::array::from_fn(|j| k * ((a + s) * m2[j] - b * m1[j]));
    let e = F8::splat(0.5) * dot(q1, q2);
    let q1c: [F8; 3] = std::array::from_fn(|j| q1[j] - e * q2[j]);
    let q2c: [F8; 3] = std::array::from_fn(|j| q2[j] - e * q1[j]);
    let one = F8::splat(1.0);
    let (n1, n2) = (one / dot(q1c, q1c).sqrt(), one / dot(q2c, q2c).sqrt());
    (
        q1c.map(|v| v * n1),
        q2c.map(|v| v * n2),
        [r0[3], r1[3]],
        mu,
        tau,
        ok,
    )
}

/// The scalar path for one lane, for lanes [`weak_perspective`] left to it.
pub(super) fn scalar(
    x: &[[f64; 3]],
    u: &[[f64; 2]],
    w: &[f64],
) -> Result<WeakPerspective, cafm_affine::AffineError> {
    cafm_affine::estimate(x, u, Some(w)).and_then(|a: AffineCamera| a.to_weak_perspective())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::f8::Plain;

    /// A camera's bits, for exact comparison.
    fn bits(c: &WeakPerspective) -> Vec<u64> {
        let mut v = vec![c.scale.to_bits()];
        v.extend(c.rotation.rows().as_flattened().iter().map(|x| x.to_bits()));
        v.extend(c.translation.map(f64::to_bits));
        v
    }

    struct Rng(u64);
    impl Rng {
        fn unit(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// One lane's problem: 13 points seen by a random affine camera, 0.5 px noise, and
    /// a way to spoil it (0: none; the others send the scalar code off its common path or
    /// into an error, or exercise what the vector code treats differently: ±0 and the
    /// raw min/max).
    fn lane(rng: &mut Rng, kind: usize) -> (Vec<[f64; 3]>, Vec<[f64; 2]>, Vec<f64>) {
        let n = 13;
        let m: [[f64; 4]; 2] = std::array::from_fn(|_| std::array::from_fn(|_| 200.0 * rng.unit()));
        let mut x: Vec<[f64; 3]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.unit()))
            .collect();
        let mut w: Vec<f64> = (0..n).map(|_| 1.0 + rng.unit()).collect();
        match kind {
            1 => x[3][1] = f64::NAN,
            3 => w.iter_mut().for_each(|v| *v *= 1e300),
            4 => x.iter_mut().for_each(|p| *p = [0.25, -0.5, 0.125]),
            5 => x.iter_mut().for_each(|p| p[2] = 0.0),
            // x ≥ 0 with its minimum a mix of +0 and −0, z ≤ 0 with its maximum so.
            6 => x.iter_mut().enumerate().for_each(|(i, p)| {
                p[0] = if i < 4 {
                    [0.0, -0.0][i % 2]
                } else {
                    p[0].abs()
                };
                p[2] = if i > 8 {
                    [-0.0, 0.0][i % 2]
                } else {
                    -p[2].abs()
                };
            }),
            7 => w[5] = f64::NAN,
            8 => w[2] = -1.0,
            9 => x.iter_mut().for_each(|p| p[0] *= 1e-9),
            _ => {}
        }
        let mut u: Vec<[f64; 2]> = x
            .iter()
            .map(|p| {
                std::array::from_fn(|r| {
                    m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3] + 0.5 * rng.unit()
                })
            })
            .collect();
        if kind == 2 {
            u[7][0] = f64::INFINITY;
        }
        (x, u, w)
    }

    fn check<S: Lanes>(simd: S, name: &str) {
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        let (mut laned, mut plain_ok) = (0, 0);
        for batch in 0..300 {
            // The first batches hold one of each kind, later ones random kinds.
            let kinds: [usize; LANES] = std::array::from_fn(|l| match batch {
                0 => l,
                1 => [0, 9, 8, 0, 6, 0, 0, 0][l],
                _ => (rng.unit() * 20.0 + 10.0) as usize % 10,
            });
            let lanes: Vec<_> = kinds.iter().map(|&k| lane(&mut rng, k)).collect();
            let n = lanes[0].0.len();
            let x: Vec<[F8; 3]> = (0..n)
                .map(|i| std::array::from_fn(|a| F8(std::array::from_fn(|l| lanes[l].0[i][a]))))
                .collect();
            let u: Vec<[F8; 2]> = (0..n)
                .map(|i| std::array::from_fn(|a| F8(std::array::from_fn(|l| lanes[l].1[i][a]))))
                .collect();
            let w: Vec<F8> = (0..n)
                .map(|i| F8(std::array::from_fn(|l| lanes[l].2[i])))
                .collect();
            let got = weak_perspective(simd, &x, &u, &w);
            for (l, g) in got.iter().enumerate() {
                let want = scalar(&lanes[l].0, &lanes[l].1, &lanes[l].2);
                if kinds[l] == 0 || kinds[l] == 6 {
                    plain_ok += 1;
                    assert!(
                        g.is_some(),
                        "{name}: batch {batch} lane {l} (kind {}) left the laned path",
                        kinds[l]
                    );
                }
                if let Some(c) = g {
                    laned += 1;
                    let want = want.unwrap_or_else(|e| {
                        panic!("{name}: batch {batch} lane {l} (kind {}): laned camera, scalar error {e}", kinds[l])
                    });
                    assert_eq!(
                        bits(c),
                        bits(&want),
                        "{name}: batch {batch} lane {l} kind {}",
                        kinds[l]
                    );
                }
            }
        }
        assert!(
            plain_ok > 100 && laned >= plain_ok,
            "{name}: {laned} laned, {plain_ok} plain"
        );
    }

    /// Every lane the vector code keeps gets the scalar camera bit for bit, beside lane
    /// mates that are NaN, infinite, coincident, coplanar, ±0, huge-weighted or negatively
    /// weighted; plain problems always stay on the vector path.
    #[test]
    fn laned_cameras_are_the_scalar_cameras() {
        check(Plain, "baseline");
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        match pulp::x86::V3::try_new() {
            Some(v3) => check(v3, "avx2"),
            None => cafm_testdata::skip(
                "laned_cameras_are_the_scalar_cameras",
                "no AVX2 on this CPU, the vector form is not checked",
            ),
        }
    }
}
