//! Checks of the camera crate against independently built matrices and closed forms.

use cafm_camera::{
    CameraError, EulerAngles, GIMBAL_LOCK_COS, ImageFrame, Rotation, WeakPerspective,
};
use proptest::prelude::*;

const EPS: f64 = f64::EPSILON;

type M3 = [[f64; 3]; 3];

fn matmul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

fn max_diff(a: &M3, b: &M3) -> f64 {
    let mut d = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            d = d.max((a[i][j] - b[i][j]).abs());
        }
    }
    d
}

fn identity() -> M3 {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

fn det(a: &M3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

/// Largest entry of RᵀR − I.
fn orth_error(r: &M3) -> f64 {
    max_diff(&matmul(&transpose(r), r), &identity())
}

fn rx(deg: f64) -> M3 {
    let (s, c) = deg.to_radians().sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}
fn ry(deg: f64) -> M3 {
    let (s, c) = deg.to_radians().sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}
fn rz(deg: f64) -> M3 {
    let (s, c) = deg.to_radians().sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn hat(w: [f64; 3]) -> M3 {
    [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
}

/// Matrix exponential by Taylor series with scaling and squaring (independent of Rodrigues).
fn expm(a: &M3) -> M3 {
    let norm = a.iter().flatten().map(|v| v.abs()).sum::<f64>();
    let mut s = 0;
    while norm / f64::from(1u32 << s) > 0.25 {
        s += 1;
    }
    let scale = 1.0 / f64::from(1u32 << s);
    let b = a.map(|r| r.map(|v| v * scale));
    let mut result = identity();
    let mut term = identity();
    for k in 1..25 {
        term = matmul(&term, &b).map(|r| r.map(|v| v / k as f64));
        for i in 0..3 {
            for j in 0..3 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        result = matmul(&result, &result);
    }
    result
}

/// Orthogonal polar factor by Newton's iteration X ← (X + X⁻ᵀ)/2 (Higham), via glam's inverse.
fn polar_newton(m: &M3) -> M3 {
    let mut x = glam::DMat3::from_cols_array_2d(&transpose(m)); // glam takes columns
    for _ in 0..100 {
        let next = (x + x.inverse().transpose()) * 0.5;
        let d = (next - x).abs();
        let done = d.x_axis.max(d.y_axis).max(d.z_axis).max_element() < 1e-16;
        x = next;
        if done {
            break;
        }
    }
    transpose(&x.to_cols_array_2d())
}

/// Difference of two angles in degrees modulo 360, in [0, 180].
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

fn angles() -> impl Strategy<Value = EulerAngles> {
    (-180.0..=180.0f64, -90.0..=90.0f64, -180.0..=180.0f64)
        .prop_map(|(pitch, yaw, roll)| EulerAngles { pitch, yaw, roll })
}

fn omega(max: f64) -> impl Strategy<Value = [f64; 3]> {
    [-max..max, -max..max, -max..max]
}

/// Round-trip tolerance on matrix entries: a few roundings in each direction, plus the
/// documented `2·cos(yaw)` the gimbal-lock branch may move the matrix.
const ROUND_TRIP_TOL: f64 = 32.0 * EPS + 2.0 * GIMBAL_LOCK_COS;

fn check_round_trip(a: EulerAngles) -> Result<(), TestCaseError> {
    let r = Rotation::from_angles(a);
    let b = r.to_angles();
    prop_assert!((-90.0..=90.0).contains(&b.yaw), "{b:?}");
    prop_assert!(b.pitch > -180.0 && b.pitch <= 180.0, "{b:?}");
    prop_assert!(b.roll > -180.0 && b.roll <= 180.0, "{b:?}");
    let back = Rotation::from_angles(b);
    let d = max_diff(&back.rows(), &r.rows());
    prop_assert!(d <= ROUND_TRIP_TOL, "{a:?} -> {b:?}: matrix error {d:e}");
    let cy = a.yaw.to_radians().cos();
    if cy > 1e3 * GIMBAL_LOCK_COS {
        // R's entries carry errors ~eps; pitch comes from a pair of size cos(yaw), roll
        // inherits the pitch error: both are accurate to ~eps/cos(yaw) radians.
        let tol = (16.0 * EPS / cy).to_degrees();
        // Yaw comes from a well-conditioned atan2 everywhere; the input's degree → radian
        // conversion adds a relative rounding of 90°.
        let yaw_tol = (8.0 * EPS).to_degrees() + 4.0 * EPS * 90.0;
        prop_assert!(angle_diff(a.yaw, b.yaw) <= yaw_tol, "{a:?} -> {b:?}");
        prop_assert!(
            angle_diff(a.pitch, b.pitch) <= tol,
            "{a:?} -> {b:?}, tol {tol:e}"
        );
        prop_assert!(
            angle_diff(a.roll, b.roll) <= tol,
            "{a:?} -> {b:?}, tol {tol:e}"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(cafm_testdata::proptest_config(512))]

    #[test]
    fn from_angles_is_rz_ry_rx(a in angles(), wrap in -1i32..=1) {
        // Any angle (also outside the canonical ranges) gives the same explicit product.
        let a = EulerAngles { pitch: a.pitch + 360.0 * f64::from(wrap), ..a };
        let explicit = matmul(&rz(a.roll), &matmul(&ry(a.yaw), &rx(a.pitch)));
        let d = max_diff(&Rotation::from_angles(a).rows(), &explicit);
        prop_assert!(d <= 8.0 * EPS, "{d:e}");
    }

    #[test]
    fn angles_round_trip(a in angles()) {
        check_round_trip(a)?;
    }

    #[test]
    fn angles_round_trip_near_gimbal_lock(
        a in angles(), delta in 0.0..1e-6f64, sign in prop::bool::ANY, exact in prop::bool::ANY,
    ) {
        let yaw = if exact { 90.0 } else { 90.0 - delta };
        let a = EulerAngles { yaw: if sign { yaw } else { -yaw }, ..a };
        check_round_trip(a)?;
        let b = Rotation::from_angles(a).to_angles();
        if exact {
            // cos(90° in f64) ≈ 6e-17: gimbal lock, so roll is 0 by convention.
            prop_assert_eq!(b.roll, 0.0);
        }
    }

    #[test]
    fn to_angles_of_arbitrary_rotations(w in omega(4.0)) {
        let r = Rotation::exp(w);
        let back = Rotation::from_angles(r.to_angles());
        prop_assert!(max_diff(&back.rows(), &r.rows()) <= ROUND_TRIP_TOL);
    }

    #[test]
    fn nearest_of_rotation_is_itself(a in angles()) {
        let r = Rotation::from_angles(a);
        let n = Rotation::nearest(r.rows()).unwrap();
        prop_assert!(max_diff(&n.rows(), &r.rows()) <= 1e-14);
    }

    #[test]
    fn nearest_of_perturbed_is_procrustes(a in angles(), e in [omega(0.3), omega(0.3), omega(0.3)], s in 0.1..10.0f64) {
        let r = Rotation::from_angles(a).rows();
        let m: M3 = std::array::from_fn(|i| std::array::from_fn(|j| s * (r[i][j] + e[i][j])));
        prop_assume!(det(&m) > 0.05 * s * s * s);
        // With det M > 0 the orthogonal polar factor is the nearest proper rotation.
        let truth = polar_newton(&m);
        let n = Rotation::nearest(m).unwrap().rows();
        prop_assert!(max_diff(&n, &truth) <= 1e-12, "{:e}", max_diff(&n, &truth));
        prop_assert!(orth_error(&n) <= 1e-12);
        prop_assert!((det(&n) - 1.0).abs() <= 1e-12);
    }

    #[test]
    fn nearest_is_proper_and_optimal_for_any_matrix(
        rows in [omega(1.0), omega(1.0), omega(1.0)],
        rank in 0usize..4,
        log_scale in -100.0..100.0f64,
        probes in prop::collection::vec(omega(3.0), 8),
    ) {
        let scale = 10f64.powf(log_scale);
        // Force the requested rank by repeating / zeroing rows.
        let mut m = rows;
        if rank <= 2 { m[2] = [m[0][0] + m[1][0], m[0][1] + m[1][1], m[0][2] + m[1][2]]; }
        if rank <= 1 { m[1] = m[0].map(|v| -2.0 * v); m[2] = m[0].map(|v| 0.5 * v); }
        if rank == 0 { m = [[0.0; 3]; 3]; }
        let m = m.map(|r| r.map(|v| v * scale));
        let n = Rotation::nearest(m).unwrap();
        let nr = n.rows();
        prop_assert!(orth_error(&nr) <= 1e-12);
        prop_assert!((det(&nr) - 1.0).abs() <= 1e-12);
        // Optimal: tr(RᵀM) is not beaten by any other rotation, near or far.
        let objective = |q: &M3| (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| q[i][j] * m[i][j]).sum::<f64>();
        let best = objective(&nr);
        let mnorm = m.iter().flatten().map(|v| v.abs()).sum::<f64>();
        for w in &probes {
            for step in [1.0, 1e-3] {
                let w = w.map(|v| v * step);
                let far = Rotation::exp(w).rows();
                let near = n.perturbed(w).rows();
                prop_assert!(objective(&far) <= best + 1e-13 * mnorm);
                prop_assert!(objective(&near) <= best + 1e-13 * mnorm);
            }
        }
    }

    #[test]
    fn perturbed_is_matrix_exponential(a in angles(), w in omega(3.0), log_size in -12.0..0.5f64) {
        let dir_len = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        prop_assume!(dir_len > 1e-3);
        let w = w.map(|v| v / dir_len * 10f64.powf(log_size));
        let r = Rotation::from_angles(a);
        let truth = matmul(&r.rows(), &expm(&hat(w)));
        let p = r.perturbed(w).rows();
        prop_assert!(max_diff(&p, &truth) <= 1e-14, "{:e}", max_diff(&p, &truth));
        // Off-diagonal entries (≈ ±ω_k) are accurate relative to θ, even for tiny θ (no
        // cancellation); the diagonal (1 − O(θ²)) is accurate to rounding of 1. Only below
        // θ = 0.1, where the reference needs at most one squaring and is itself that accurate.
        let e = Rotation::exp(w).rows();
        let et = expm(&hat(w));
        let theta = 10f64.powf(log_size);
        for i in 0..3 {
            for j in 0..3 {
                let tol = if i == j { 2.0 * EPS } else { 8.0 * EPS * theta };
                prop_assert!(theta >= 0.1 ||(e[i][j] - et[i][j]).abs() <= tol, "({i},{j}) at θ = {theta:e}");
            }
        }
        // Geodesic angle between R and R·exp(ω) is |ω| (for |ω| ≤ π).
        prop_assert!((r.angle_to(&r.perturbed(w)) - theta).abs() <= 1e-14 + 4.0 * EPS * theta);
    }

    #[test]
    fn apply_transpose_mul_agree_with_matrices(a in angles(), b in angles(), v in omega(10.0)) {
        let (r, q) = (Rotation::from_angles(a), Rotation::from_angles(b));
        let (rm, qm) = (r.rows(), q.rows());
        let rv: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| rm[i][k] * v[k]).sum());
        let got = r.apply(v);
        for i in 0..3 {
            prop_assert!((got[i] - rv[i]).abs() <= 1e-14 * 10.0);
        }
        let back = r.apply_transpose(got);
        for i in 0..3 {
            prop_assert!((back[i] - v[i]).abs() <= 1e-13);
        }
        prop_assert!(max_diff(&r.mul(&q).rows(), &matmul(&rm, &qm)) <= 8.0 * EPS);
        prop_assert!(max_diff(&(r * q).rows(), &matmul(&rm, &qm)) <= 8.0 * EPS);
        prop_assert_eq!(r.transpose().rows(), transpose(&rm));
        prop_assert!(max_diff(&r.transpose().mul(&r).rows(), &identity()) <= 8.0 * EPS);
        prop_assert_eq!(Rotation::from_glam_checked(r.to_glam()), Ok(r));
        prop_assert_eq!(Rotation::from_rows(rm), Ok(r));
    }

    #[test]
    fn from_two_rows_completes_a_rotation(a in angles(), e in [omega(1.0), omega(1.0)], log_e in -16.0..-9.5f64) {
        let r = Rotation::from_angles(a).rows();
        let exact = Rotation::from_two_rows(r[0], r[1]).unwrap();
        prop_assert!(max_diff(&exact.rows(), &r) <= 4.0 * EPS);
        // Rows off by up to ~3e-10 (inside ROTATION_TOL): repaired to rounding, and moved by
        // no more than the perturbation.
        let size = 10f64.powf(log_e);
        let r1: [f64; 3] = std::array::from_fn(|j| r[0][j] + size * e[0][j]);
        let r2: [f64; 3] = std::array::from_fn(|j| r[1][j] + size * e[1][j]);
        let q = Rotation::from_two_rows(r1, r2).unwrap().rows();
        prop_assert!(orth_error(&q) <= 4.0 * EPS);
        prop_assert!((det(&q) - 1.0).abs() <= 4.0 * EPS);
        prop_assert!(max_diff(&q, &r) <= 4.0 * size + 4.0 * EPS);
    }

    #[test]
    fn weak_perspective_is_eq3(a in angles(), f in 0.01..100.0f64, t in omega(500.0), x in omega(2.0)) {
        let cam = WeakPerspective { scale: f, rotation: Rotation::from_angles(a), translation: [t[0], t[1]] };
        let r = matmul(&rz(a.roll), &matmul(&ry(a.yaw), &rx(a.pitch)));
        let rx_: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| r[i][k] * x[k]).sum());
        let p = cam.project(x);
        let posed = cam.posed(x);
        let tol = 1e-13 * (f * 4.0 + 500.0);
        prop_assert!((p[0] - (f * rx_[0] + t[0])).abs() <= tol);
        prop_assert!((p[1] - (f * rx_[1] + t[1])).abs() <= tol);
        prop_assert!((posed[2] - f * rx_[2]).abs() <= tol);
        prop_assert!((posed[0] - p[0]).abs() <= tol && (posed[1] - p[1]).abs() <= tol);
    }

    #[test]
    fn image_frame_flips_y(x in -1e4..1e4f64, y in -1e4..1e4f64, h in 1.0..1e4f64) {
        let frame = ImageFrame { height: Some(h) };
        prop_assert_eq!(frame.from_pixel([x, y]), [x, h - y]);
        prop_assert_eq!(frame.to_pixel(frame.from_pixel([x, y])), [x, h - (h - y)]);
        prop_assert_eq!(ImageFrame::default().from_pixel([x, y]), [x, -y]);
    }
}

#[test]
fn image_frame_corners() {
    let frame = ImageFrame {
        height: Some(480.0),
    };
    // Top-left pixel is the top of the y-up frame, bottom-left its origin.
    assert_eq!(frame.from_pixel([0.0, 0.0]), [0.0, 480.0]);
    assert_eq!(frame.from_pixel([0.0, 480.0]), [0.0, 0.0]);
    assert_eq!(frame.to_pixel([640.0, 480.0]), [640.0, 0.0]);
}

#[test]
fn elementary_rotations_are_right_handed() {
    // Rx(90°) takes y to z, Ry(90°) takes z to x, Rz(90°) takes x to y.
    let tol = 1e-15;
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() <= tol);
    let pitch = Rotation::from_angles(EulerAngles {
        pitch: 90.0,
        yaw: 0.0,
        roll: 0.0,
    });
    let yaw = Rotation::from_angles(EulerAngles {
        pitch: 0.0,
        yaw: 90.0,
        roll: 0.0,
    });
    let roll = Rotation::from_angles(EulerAngles {
        pitch: 0.0,
        yaw: 0.0,
        roll: 90.0,
    });
    assert!(close(pitch.apply([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
    assert!(close(yaw.apply([0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
    assert!(close(roll.apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
}

#[test]
fn gimbal_lock_sets_roll_zero_and_pitch_absorbs() {
    // At yaw = +90°, R depends on pitch − roll only; at −90°, on pitch + roll.
    for (yaw, expected_pitch) in [(90.0, 30.0 - 50.0), (-90.0, 30.0 + 50.0)] {
        let r = Rotation::from_angles(EulerAngles {
            pitch: 30.0,
            yaw,
            roll: 50.0,
        });
        let a = r.to_angles();
        assert_eq!(a.roll, 0.0);
        assert!((a.pitch - expected_pitch).abs() < 1e-12, "{a:?}");
        assert!((a.yaw - yaw).abs() < 1e-12, "{a:?}");
    }
}

#[test]
fn angle_range_edges() {
    // 180° stays 180 (not −180); −180° maps to 180.
    let a = Rotation::from_angles(EulerAngles {
        pitch: -180.0,
        yaw: 0.0,
        roll: 180.0,
    })
    .to_angles();
    assert!(angle_diff(a.pitch, 180.0) < 1e-12 && a.pitch > 0.0, "{a:?}");
    assert!(angle_diff(a.roll, 180.0) < 1e-12 && a.roll > 0.0, "{a:?}");
}

#[test]
fn nearest_of_rank_one_aligns_directions() {
    // M = a·bᵀ: tr(RᵀM) = aᵀ·R·b is maximal exactly when R maps b̂ to â.
    let (a, b) = ([0.3, -1.2, 2.0], [1.5, 0.2, -0.7]);
    let m: M3 = std::array::from_fn(|i| std::array::from_fn(|j| a[i] * b[j]));
    let r = Rotation::nearest(m).unwrap();
    let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let nb = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    let rb = r.apply(b.map(|v| v / nb));
    for i in 0..3 {
        assert!((rb[i] - a[i] / na).abs() < 1e-12, "{rb:?}");
    }
}

#[test]
fn nearest_of_diagonal_reflection_is_a_half_turn() {
    // diag(1, 1, −1) has det −1; the nearest proper rotation flips the sign of the two
    // smallest singular directions' product: diag(1, 1, −1) → a rotation with trace ≥ −1
    // and tr(RᵀM) = 1 (e.g. diag(1, −1, −1) or diag(−1, 1, −1)); check the optimum value.
    let m = [[3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, -1.0]];
    let r = Rotation::nearest(m).unwrap().rows();
    let value: f64 = (0..3).map(|i| r[i][i] * m[i][i]).sum();
    // Max over SO(3) of tr(RᵀΣ·S) is σ1 + σ2 − σ3 = 3 + 2 − 1.
    assert!((value - 4.0).abs() < 1e-12, "{r:?}");
    assert!(orth_error(&r) < 1e-12 && (det(&r) - 1.0).abs() < 1e-12);
}

#[test]
fn checked_constructors_reject_non_rotations() {
    assert!(matches!(
        Rotation::from_two_rows([1.0, 0.0, 0.0], [1e-6, 1.0, 0.0]),
        Err(CameraError::NotOrthonormal { orthogonality_error }) if (orthogonality_error - 1e-6).abs() < 1e-12
    ));
    assert!(matches!(
        Rotation::from_two_rows([2.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        Err(CameraError::NotOrthonormal { .. })
    ));
    assert!(matches!(
        Rotation::from_two_rows([f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]),
        Err(CameraError::NotFinite { .. })
    ));
    let reflection = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
    assert!(matches!(
        Rotation::from_rows(reflection),
        Err(CameraError::NotARotation { determinant, .. }) if (determinant + 1.0).abs() < 1e-15
    ));
    let sheared = [[1.0, 1e-6, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert!(matches!(
        Rotation::from_rows(sheared),
        Err(CameraError::NotARotation { orthogonality_error, .. }) if orthogonality_error > 1e-7
    ));
    let almost = [[1.0, 1e-11, 0.0], [-1e-11, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert!(Rotation::from_rows(almost).is_ok());
    let nan = [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert!(matches!(
        Rotation::from_rows(nan),
        Err(CameraError::NotFinite { .. })
    ));
    assert!(matches!(
        Rotation::nearest(nan),
        Err(CameraError::NotFinite { .. })
    ));
    let huge = [[1e300, 0.0, 0.0], [0.0, 1e300, 0.0], [0.0, 0.0, 1e300]];
    assert!(matches!(
        Rotation::from_rows(huge),
        Err(CameraError::NotARotation { .. })
    ));
    assert_eq!(Rotation::nearest(huge), Ok(Rotation::IDENTITY));
}
