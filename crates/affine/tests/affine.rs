//! Checks of the affine solver against exact synthetic cameras, the least-squares
//! optimality conditions and closed-form singular values.

// Small fixed-size matrix arithmetic reads more plainly with explicit indices.
#![allow(clippy::needless_range_loop)]

use cafm_affine::{AffineCamera, AffineError, COPLANAR_TOL, MIN_POINTS, RANK_TOL, estimate};
use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use proptest::prelude::*;

const EPS: f64 = f64::EPSILON;

fn max_abs(a: &AffineCamera) -> f64 {
    a.rows.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn max_diff(a: &AffineCamera, b: &AffineCamera) -> f64 {
    a.rows
        .iter()
        .flatten()
        .zip(b.rows.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// A tetrahedron-like cloud: `n` points jittered around well-spread base points, so the
/// scatter is comfortably full rank, then scaled and shifted to exercise normalisation.
fn cloud(n: usize) -> impl Strategy<Value = Vec<[f64; 3]>> {
    let base = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    (
        prop::collection::vec([-0.4..0.4f64, -0.4..0.4f64, -0.4..0.4f64], n),
        -3.0..3.0f64,
        [-1e3..1e3f64, -1e3..1e3f64, -1e3..1e3f64],
    )
        .prop_map(move |(jitter, log_scale, shift)| {
            let scale = 10f64.powf(log_scale);
            jitter
                .iter()
                .enumerate()
                .map(|(i, j)| {
                    let b = base[i % 4];
                    std::array::from_fn(|k| (b[k] + j[k]) * scale + shift[k] * scale.min(1.0))
                })
                .collect()
        })
}

fn affine() -> impl Strategy<Value = AffineCamera> {
    [
        [-5.0..5.0f64, -5.0..5.0, -5.0..5.0, -500.0..500.0],
        [-5.0..5.0f64, -5.0..5.0, -5.0..5.0, -500.0..500.0],
    ]
    .prop_map(|rows| AffineCamera { rows })
}

fn angles() -> impl Strategy<Value = EulerAngles> {
    (-180.0..=180.0f64, -90.0..=90.0f64, -180.0..=180.0f64)
        .prop_map(|(pitch, yaw, roll)| EulerAngles { pitch, yaw, roll })
}

/// Gradient of `Σ w‖A[X;1] − x‖²` w.r.t. A (2×4, up to the factor 2), and the scale of its
/// rounding noise `Σ w (|r| + |x|)·|[X;1]|` entrywise (residuals cannot be computed more
/// accurately than ε·|x|).
fn gradient(
    a: &AffineCamera,
    p3: &[[f64; 3]],
    p2: &[[f64; 2]],
    w: &[f64],
) -> ([[f64; 4]; 2], [[f64; 4]; 2]) {
    let mut g = [[0.0; 4]; 2];
    let mut scale = [[0.0; 4]; 2];
    for i in 0..p3.len() {
        let proj = a.project(p3[i]);
        let h = [p3[i][0], p3[i][1], p3[i][2], 1.0];
        for k in 0..2 {
            let r = proj[k] - p2[i][k];
            for j in 0..4 {
                g[k][j] += w[i] * r * h[j];
                scale[k][j] += w[i] * (r.abs() + p2[i][k].abs()) * h[j].abs();
            }
        }
    }
    (g, scale)
}

fn objective(a: &AffineCamera, p3: &[[f64; 3]], p2: &[[f64; 2]], w: &[f64]) -> f64 {
    (0..p3.len())
        .map(|i| {
            let p = a.project(p3[i]);
            w[i] * ((p[0] - p2[i][0]).powi(2) + (p[1] - p2[i][1]).powi(2))
        })
        .sum()
}

fn orth_error(r: &[[f64; 3]; 3]) -> f64 {
    let mut e = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            e = e.max((d - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    e
}

fn det(a: &[[f64; 3]; 3]) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

proptest! {
    #![proptest_config(cafm_testdata::proptest_config(256))]

    #[test]
    fn recovers_exact_affine_camera(n in MIN_POINTS..20, seed_cloud in cloud(20), a in affine()) {
        let p3 = &seed_cloud[..n];
        let p2: Vec<[f64; 2]> = p3.iter().map(|&x| a.project(x)).collect();
        let got = estimate(p3, &p2, None).unwrap();
        // Exact data: only rounding remains, amplified by the (small) conditioning of the
        // normalised scatter and by centring: coordinates carry an absolute rounding of
        // ε·|X|, relative ε·|X|/extent after centring; the translation then adds M·c3.
        let n_f = n as f64;
        let c: Vec<f64> = (0..3).map(|k| p3.iter().map(|x| x[k]).sum::<f64>() / n_f).collect();
        let extent = (p3.iter().map(|x| (0..3).map(|k| (x[k] - c[k]).powi(2)).sum::<f64>()).sum::<f64>() / n_f).sqrt();
        let coord = p3.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let tol_m = 1e-12 * max_abs(&a) * (1.0 + coord / extent);
        for k in 0..2 {
            for j in 0..3 {
                let err = (got.rows[k][j] - a.rows[k][j]).abs();
                prop_assert!(err <= tol_m, "M error {err:e} > {tol_m:e}");
            }
            let err = (got.rows[k][3] - a.rows[k][3]).abs();
            let tol_t = tol_m * (1.0 + coord) + 1e-12 * a.rows[k][3].abs();
            prop_assert!(err <= tol_t, "t error {err:e} > {tol_t:e}");
        }
    }

    #[test]
    fn noisy_solution_is_least_squares_optimum(
        n in MIN_POINTS..20, pts in cloud(20), a in affine(),
        noise in prop::collection::vec([-1.0..1.0f64, -1.0..1.0], 20),
        w in prop::collection::vec(0.0..3.0f64, 20),
        probe in [[-1.0..1.0f64, -1.0..1.0, -1.0..1.0, -1.0..1.0], [-1.0..1.0f64, -1.0..1.0, -1.0..1.0, -1.0..1.0]],
    ) {
        let p3 = &pts[..n];
        let w = &w[..n];
        prop_assume!(w.iter().filter(|&&x| x > 0.0).count() >= MIN_POINTS);
        let p2: Vec<[f64; 2]> = p3.iter().zip(&noise).map(|(&x, e)| {
            let p = a.project(x);
            [p[0] + e[0], p[1] + e[1]]
        }).collect();
        let got = match estimate(p3, &p2, Some(w)) {
            Ok(g) => g,
            // Only if the images really coincide (the camera generator can give M ≈ 0).
            Err(AffineError::Degenerate2d) => {
                let used: Vec<_> = (0..n).filter(|&i| w[i] > 0.0).map(|i| p2[i]).collect();
                prop_assert!(used.iter().all(|q| (q[0] - used[0][0]).abs() + (q[1] - used[0][1]).abs() <= 1e-9 * (1.0 + used[0][0].abs() + used[0][1].abs())));
                return Ok(());
            }
            Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
        };
        // First-order optimality: the residuals are orthogonal to the design columns.
        let (g, scale) = gradient(&got, p3, &p2, w);
        for k in 0..2 {
            for j in 0..4 {
                prop_assert!(g[k][j].abs() <= 1e-11 * (scale[k][j] + EPS), "grad {:e} vs {:e}", g[k][j], scale[k][j]);
            }
        }
        // And it is a minimum: no perturbation does better.
        let best = objective(&got, p3, &p2, w);
        for step in [1e-6, 1e-3, 1.0] {
            let mut other = got;
            for k in 0..2 { for j in 0..4 { other.rows[k][j] += step * probe[k][j]; } }
            prop_assert!(objective(&other, p3, &p2, w) >= best * (1.0 - 1e-12));
        }
    }

    #[test]
    fn duplicating_a_point_equals_weight_two(n in 5usize..15, pts in cloud(15), a in affine(), k in 0usize..15,
        noise in prop::collection::vec([-1.0..1.0f64, -1.0..1.0], 15)) {
        let k = k % n;
        let p3 = &pts[..n];
        let p2: Vec<[f64; 2]> = p3.iter().zip(&noise).map(|(&x, e)| {
            let p = a.project(x);
            [p[0] + e[0], p[1] + e[1]]
        }).collect();
        let mut w = vec![1.0; n];
        w[k] = 2.0;
        let weighted = estimate(p3, &p2, Some(&w)).unwrap();
        let mut p3d = p3.to_vec();
        let mut p2d = p2.clone();
        p3d.push(p3[k]);
        p2d.push(p2[k]);
        let duplicated = estimate(&p3d, &p2d, None).unwrap();
        let tol = 1e-11 * (max_abs(&weighted) + 1.0) * (1.0 + p3.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())));
        prop_assert!(max_diff(&weighted, &duplicated) <= tol, "{:e}", max_diff(&weighted, &duplicated));
        // Scaling all weights changes nothing.
        let scaled: Vec<f64> = w.iter().map(|v| v * 1e-7).collect();
        prop_assert!(max_diff(&estimate(p3, &p2, Some(&scaled)).unwrap(), &weighted) <= tol);
    }

    #[test]
    fn zero_weight_equals_dropping(n in 5usize..15, pts in cloud(15), a in affine(), k in 0usize..15, nan in prop::bool::ANY) {
        let k = k % n;
        let mut p3 = pts[..n].to_vec();
        let mut p2: Vec<[f64; 2]> = p3.iter().map(|&x| { let p = a.project(x); [p[0] + x[2], p[1]] }).collect();
        let mut w = vec![1.0; n];
        w[k] = 0.0;
        if nan {
            // A missing observation may be NaN when its weight is 0.
            p2[k] = [f64::NAN, f64::INFINITY];
            p3[k][1] = f64::NAN;
        }
        let with_zero = estimate(&p3, &p2, Some(&w)).unwrap();
        p3.remove(k);
        p2.remove(k);
        prop_assert_eq!(with_zero, estimate(&p3, &p2, None).unwrap());
    }

    #[test]
    fn decomposes_weak_perspective_exactly(ang in angles(), log_f in -2.0..3.0f64, t in [-1e3..1e3f64, -1e3..1e3]) {
        let f = 10f64.powf(log_f);
        let cam = WeakPerspective { scale: f, rotation: Rotation::from_angles(ang), translation: t };
        let back = AffineCamera::from(&cam).to_weak_perspective().unwrap();
        prop_assert!((back.scale - f).abs() <= 8.0 * EPS * f);
        prop_assert_eq!(back.translation, t);
        let (r, q) = (back.rotation.rows(), cam.rotation.rows());
        for i in 0..3 {
            for j in 0..3 {
                prop_assert!((r[i][j] - q[i][j]).abs() <= 16.0 * EPS, "{:e}", (r[i][j] - q[i][j]).abs());
            }
        }
    }

    #[test]
    fn decomposition_of_any_affine_is_nearest_weak_perspective(
        a in affine(), log_scale in -100.0..100.0f64, omega in [-1.0..1.0f64, -1.0..1.0, -1.0..1.0],
    ) {
        let dot = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
        // Singular values from the eigenvalues of MMᵀ (closed form for 2×2), computed before
        // scaling by s so the reference itself cannot under- or overflow.
        let m0 = a.rows.map(|r| [r[0], r[1], r[2]]);
        let (p00, p01, p11) = (dot(m0[0], m0[0]), dot(m0[0], m0[1]), dot(m0[1], m0[1]));
        let (tr, dt) = (p00 + p11, p00 * p11 - p01 * p01);
        let disc = (tr * tr - 4.0 * dt).max(0.0).sqrt();
        let (s1, s2) = (((tr + disc) / 2.0).sqrt(), ((tr - disc).max(0.0) / 2.0).sqrt());
        prop_assume!(s2 > 1e-3 * s1);
        let s = 10f64.powf(log_scale);
        let (s1, s2) = (s1 * s, s2 * s);
        let a = AffineCamera { rows: a.rows.map(|r| r.map(|v| v * s)) };
        let m = a.rows.map(|r| [r[0], r[1], r[2]]);
        let wp = a.to_weak_perspective().unwrap();
        let r = wp.rotation.rows();
        prop_assert!(orth_error(&r) < 1e-12);
        prop_assert!((det(&r) - 1.0).abs() < 1e-12);
        let cond = s1 / s2;
        prop_assert!((wp.scale - 0.5 * (s1 + s2)).abs() <= 1e-12 * cond * wp.scale, "{} vs {}", wp.scale, 0.5 * (s1 + s2));
        prop_assert_eq!(wp.translation, [a.rows[0][3], a.rows[1][3]]);
        // Polar factor: M·Qᵀ is symmetric positive definite.
        let mq = [[dot(m[0], r[0]), dot(m[0], r[1])], [dot(m[1], r[0]), dot(m[1], r[1])]];
        prop_assert!((mq[0][1] - mq[1][0]).abs() <= 1e-12 * cond * s1);
        prop_assert!(mq[0][0] > 0.0 && mq[0][0] * mq[1][1] - mq[0][1] * mq[1][0] > 0.0);
        // Nearest: perturbing R (on either side) or f never gets closer to M.
        let dist = |f: f64, q: &[[f64; 3]; 3]| -> f64 {
            (0..2).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| (m[i][j] - f * q[i][j]).powi(2)).sum()
        };
        let best = dist(wp.scale, &r);
        for step in [1e-4, 1e-1, 1.0] {
            let w = omega.map(|v| v * step);
            prop_assert!(dist(wp.scale, &wp.rotation.perturbed(w).rows()) >= best * (1.0 - 1e-12) - 1e-24 * s * s);
            prop_assert!(dist(wp.scale, &Rotation::exp(w).mul(&wp.rotation).rows()) >= best * (1.0 - 1e-12) - 1e-24 * s * s);
            prop_assert!(dist(wp.scale * (1.0 + step), &r) >= best);
            prop_assert!(dist(wp.scale * (1.0 - step.min(0.5)), &r) >= best);
        }
    }

    #[test]
    fn decomposition_matches_constructed_svd(
        u_angle in -180.0..180.0f64, v in angles(), log_s1 in -3.0..3.0f64, log_kappa in 0.0..7.0f64,
    ) {
        // M = U·diag(σ1, σ2)·[v1; v2] with known factors: the polar factor is U·[v1; v2]
        // and f = (σ1 + σ2)/2. Sensitivity of Q to rounding in M is ~ε·σ1/σ2.
        let (s1, kappa) = (10f64.powf(log_s1), 10f64.powf(log_kappa));
        let s2 = s1 / kappa;
        let (su, cu) = u_angle.to_radians().sin_cos();
        let vr = Rotation::from_angles(v).rows();
        let q: [[f64; 3]; 2] = std::array::from_fn(|i| std::array::from_fn(|j| {
            if i == 0 { cu * vr[0][j] - su * vr[1][j] } else { su * vr[0][j] + cu * vr[1][j] }
        }));
        let m: [[f64; 3]; 2] = std::array::from_fn(|i| std::array::from_fn(|j| {
            let (u0, u1) = if i == 0 { (cu, -su) } else { (su, cu) };
            u0 * s1 * vr[0][j] + u1 * s2 * vr[1][j]
        }));
        let cam = AffineCamera { rows: m.map(|r| [r[0], r[1], r[2], 0.0]) };
        let wp = cam.to_weak_perspective().unwrap();
        let r = wp.rotation.rows();
        prop_assert!(orth_error(&r) < 1e-12);
        prop_assert!((det(&r) - 1.0).abs() < 1e-12);
        prop_assert!((wp.scale - 0.5 * (s1 + s2)).abs() <= 16.0 * EPS * wp.scale);
        let tol = 64.0 * EPS * kappa;
        for i in 0..2 {
            for j in 0..3 {
                prop_assert!((r[i][j] - q[i][j]).abs() <= tol, "{:e} > {tol:e}", (r[i][j] - q[i][j]).abs());
            }
        }
    }

    #[test]
    fn estimate_then_decompose_recovers_camera(n in MIN_POINTS..20, pts in cloud(20), ang in angles(), log_f in -1.0..3.0f64, t in [-1e3..1e3f64, -1e3..1e3]) {
        let cam = WeakPerspective { scale: 10f64.powf(log_f), rotation: Rotation::from_angles(ang), translation: t };
        let p3 = &pts[..n];
        let p2: Vec<[f64; 2]> = p3.iter().map(|&x| cam.project(x)).collect();
        let got = estimate(p3, &p2, None).unwrap().to_weak_perspective().unwrap();
        prop_assert!((got.scale - cam.scale).abs() <= 1e-9 * cam.scale);
        prop_assert!(got.rotation.angle_to(&cam.rotation) <= 1e-9);
        let coord = p3.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
        for k in 0..2 {
            prop_assert!((got.translation[k] - t[k]).abs() <= 1e-9 * (1e3 + cam.scale * coord));
        }
    }
}

fn tetra_data() -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
    let p3 = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.3, 0.2, 0.9],
    ];
    let a = AffineCamera {
        rows: [[2.0, 0.1, -0.3, 5.0], [0.2, -1.5, 0.4, -2.0]],
    };
    let p2 = p3.iter().map(|&x| a.project(x)).collect();
    (p3, p2)
}

#[test]
fn degenerate_inputs_give_typed_errors() {
    let (p3, p2) = tetra_data();
    assert_eq!(
        estimate(&p3[..3], &p2[..3], None),
        Err(AffineError::TooFewPoints {
            needed: MIN_POINTS,
            got: 3
        })
    );
    assert_eq!(
        estimate(&p3, &p2, Some(&[1.0, 0.0, 1.0, 0.0, 1.0])),
        Err(AffineError::TooFewPoints {
            needed: MIN_POINTS,
            got: 3
        })
    );
    assert_eq!(
        estimate(&p3, &p2[..4], None),
        Err(AffineError::LengthMismatch {
            points3: 5,
            points2: 4,
            weights: 5
        })
    );
    assert_eq!(
        estimate(&p3, &p2, Some(&[1.0; 4])),
        Err(AffineError::LengthMismatch {
            points3: 5,
            points2: 5,
            weights: 4
        })
    );
    let mut bad = p3.clone();
    bad[2][1] = f64::NAN;
    assert_eq!(
        estimate(&bad, &p2, None),
        Err(AffineError::NotFinite { index: 2 })
    );
    let mut bad2 = p2.clone();
    bad2[4][0] = f64::NEG_INFINITY;
    assert_eq!(
        estimate(&p3, &bad2, None),
        Err(AffineError::NotFinite { index: 4 })
    );
    assert_eq!(
        estimate(&p3, &p2, Some(&[1.0, 1.0, f64::INFINITY, 1.0, 1.0])),
        Err(AffineError::NotFinite { index: 2 })
    );
    assert_eq!(
        estimate(&p3, &p2, Some(&[1.0, 1.0, 1.0, -0.5, 1.0])),
        Err(AffineError::NegativeWeight {
            index: 3,
            weight: -0.5
        })
    );
    assert_eq!(
        estimate(&p3, &p2, Some(&[1.0, 1.0, f64::NAN, 1.0, 1.0])),
        Err(AffineError::NotFinite { index: 2 })
    );
}

#[test]
fn degenerate_geometry_gives_typed_errors() {
    let rot = Rotation::from_angles(EulerAngles {
        pitch: 20.0,
        yaw: -35.0,
        roll: 60.0,
    });
    let a = AffineCamera {
        rows: [[2.0, 0.1, -0.3, 5.0], [0.2, -1.5, 0.4, -2.0]],
    };
    let make = |local: &[[f64; 3]]| -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
        // Rotate and shift so degeneracy is not axis-aligned.
        let p3: Vec<[f64; 3]> = local
            .iter()
            .map(|&x| {
                let r = rot.apply(x);
                [r[0] + 3.0, r[1] - 1.0, r[2] + 0.5]
            })
            .collect();
        let p2 = p3.iter().map(|&x| a.project(x)).collect();
        (p3, p2)
    };
    let planar: Vec<[f64; 3]> = (0..8)
        .map(|i| {
            [
                f64::from(i % 3),
                f64::from(i / 3) * 0.7 - f64::from(i % 2),
                0.0,
            ]
        })
        .collect();
    let (p3, p2) = make(&planar);
    assert_eq!(
        estimate(&p3, &p2, None),
        Err(AffineError::Degenerate3d { rank: 2 })
    );

    let line: Vec<[f64; 3]> = (0..6).map(|i| [f64::from(i), 0.0, 0.0]).collect();
    let (p3, p2) = make(&line);
    assert_eq!(
        estimate(&p3, &p2, None),
        Err(AffineError::Degenerate3d { rank: 1 })
    );

    let point = vec![[1.0, 2.0, 3.0]; 6];
    let (p3, p2) = make(&point);
    assert_eq!(
        estimate(&p3, &p2, None),
        Err(AffineError::Degenerate3d { rank: 0 })
    );

    // Thickness t gives an eigenvalue ratio ~t²: accepted well above √COPLANAR_TOL,
    // rejected well below it.
    for (thickness, ok) in [(1e-3, true), (COPLANAR_TOL.sqrt() * 1e-2, false)] {
        let slab: Vec<[f64; 3]> = planar
            .iter()
            .enumerate()
            .map(|(i, &[x, y, _])| [x, y, if i % 2 == 0 { thickness } else { -thickness }])
            .collect();
        let (p3, p2) = make(&slab);
        let got = estimate(&p3, &p2, None);
        assert_eq!(got.is_ok(), ok, "thickness {thickness:e}: {got:?}");
        if let Ok(got) = got {
            // Conditioning ~1/thickness²: still accurate to ε/1e-6.
            assert!(max_diff(&got, &a) < 1e-8, "{:e}", max_diff(&got, &a));
        }
    }

    // All images coincide.
    let (p3, _) = tetra_data();
    let p2 = vec![[4.0, -7.0]; p3.len()];
    assert_eq!(estimate(&p3, &p2, None), Err(AffineError::Degenerate2d));

    // Collinear images: a valid (rank-1) affine camera, but no weak perspective.
    let p2: Vec<[f64; 2]> = p3
        .iter()
        .map(|x| [x[0] + 2.0 * x[1], 2.0 * (x[0] + 2.0 * x[1])])
        .collect();
    let cam = estimate(&p3, &p2, None).unwrap();
    assert!(matches!(
        cam.to_weak_perspective(),
        Err(AffineError::RankDeficient { singular_values: [s1, s2] }) if s1 > 1.0 && s2 <= RANK_TOL * s1
    ));
}

#[test]
fn decomposition_rejects_bad_cameras() {
    let zero = AffineCamera {
        rows: [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 2.0]],
    };
    assert_eq!(
        zero.to_weak_perspective(),
        Err(AffineError::RankDeficient {
            singular_values: [0.0, 0.0]
        })
    );
    let nan = AffineCamera {
        rows: [[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, f64::NAN, 2.0]],
    };
    assert_eq!(
        nan.to_weak_perspective(),
        Err(AffineError::NotFiniteCamera { row: 1, col: 2 })
    );
    // Parallel rows: singular values (|m1|·√5, 0).
    let parallel = AffineCamera {
        rows: [[1.0, 2.0, 2.0, 0.0], [2.0, 4.0, 4.0, 0.0]],
    };
    match parallel.to_weak_perspective() {
        Err(AffineError::RankDeficient {
            singular_values: [s1, s2],
        }) => {
            assert!(
                (s1 - 3.0 * 5f64.sqrt()).abs() < 1e-12 && s2 < 1e-12,
                "{s1} {s2}"
            );
        }
        other => panic!("{other:?}"),
    }
    // Huge and tiny scales are handled without overflow.
    for s in [1e-300, 1e300] {
        let cam = AffineCamera {
            rows: [[s, 0.0, 0.0, 0.0], [0.0, 0.0, -s, 0.0]],
        };
        let wp = cam.to_weak_perspective().unwrap();
        assert!((wp.scale / s - 1.0).abs() < 1e-15);
        assert_eq!(
            wp.rotation.rows(),
            [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
        );
    }
}

#[test]
fn extreme_coordinates_never_give_nan() {
    let (p3, p2) = tetra_data();
    let reference = estimate(&p3, &p2, None).unwrap();
    // Same units in 3D and 2D: the camera's M is unchanged, t scales.
    for s in [1e-300, 1e-170, 1e-150, 1e150, 1e170, 1e300] {
        let big3: Vec<[f64; 3]> = p3.iter().map(|x| x.map(|v| v * s + s)).collect();
        let big2: Vec<[f64; 2]> = p2.iter().map(|x| x.map(|v| v * s)).collect();
        let cam = estimate(&big3, &big2, None).unwrap();
        for k in 0..2 {
            for j in 0..3 {
                assert!(
                    (cam.rows[k][j] - reference.rows[k][j]).abs() < 1e-12,
                    "scale {s:e}: {cam:?}"
                );
            }
        }
    }
    // Near f64::MAX the centroid sums overflow: a typed error, never NaN.
    let big3: Vec<[f64; 3]> = p3.iter().map(|x| x.map(|v| v * 1e307 + 1e308)).collect();
    assert_eq!(estimate(&big3, &p2, None), Err(AffineError::Overflow));
    // 3D in 1e-300, 2D in 1e300: M would be ~1e600.
    let tiny3: Vec<[f64; 3]> = p3.iter().map(|x| x.map(|v| v * 1e-300)).collect();
    let huge2: Vec<[f64; 2]> = p2.iter().map(|x| x.map(|v| v * 1e300)).collect();
    assert_eq!(estimate(&tiny3, &huge2, None), Err(AffineError::Overflow));
    // Huge weights are rescaled.
    let w = [1e300, 1e300, 1e300, 1e300, 1e300];
    let cam = estimate(&p3, &p2, Some(&w)).unwrap();
    assert!(max_diff(&cam, &estimate(&p3, &p2, None).unwrap()) < 1e-13);
}
