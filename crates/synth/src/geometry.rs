//! Small vector helpers on `[f64; 3]` (the project's public vertex type).

pub(crate) type V3 = [f64; 3];

pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(crate) fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

pub(crate) fn normalize(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}

/// Angle between two unit vectors, robust near 0 and π.
pub(crate) fn angle(a: V3, b: V3) -> f64 {
    norm(cross(a, b)).atan2(dot(a, b))
}

/// A smooth (C¹) bump on the sphere: 1 at `centre`, falling to 0 at angular
/// radius `radius` and staying 0 beyond, so deformations stay local.
pub(crate) fn bump(d: V3, centre: V3, radius: f64) -> f64 {
    let x = angle(d, centre) / radius;
    if x >= 1.0 {
        0.0
    } else {
        let s = 1.0 - x * x;
        s * s
    }
}

/// Rotates `v` by `angle` radians about the unit `axis` (Rodrigues).
pub(crate) fn rotate(v: V3, axis: V3, angle: f64) -> V3 {
    let (s, c) = angle.sin_cos();
    add(
        add(scale(v, c), scale(cross(axis, v), s)),
        scale(axis, dot(axis, v) * (1.0 - c)),
    )
}
