//! Shared helpers of the build tests: seeded random shapes and transforms.
#![allow(dead_code)]

use cafm_learn::Transform;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// A random rotation from a normalised Gaussian quaternion (uniform on SO(3)).
pub fn random_rotation(rng: &mut ChaCha8Rng) -> [[f64; 3]; 3] {
    let q: [f64; 4] = std::array::from_fn(|_| gauss(rng));
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let [w, x, y, z] = q.map(|v| v / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// A random similarity (scale in [0.5, 2]) or, with `rigid`, a rigid transform.
pub fn random_transform(rng: &mut ChaCha8Rng, rigid: bool) -> Transform {
    Transform {
        scale: if rigid {
            1.0
        } else {
            rng.random_range(0.5..2.0)
        },
        rotation: random_rotation(rng),
        translation: std::array::from_fn(|_| 5.0 * gauss(rng)),
    }
}

/// A random point cloud of `n` points with unit-ish spread.
pub fn random_shape(rng: &mut ChaCha8Rng, n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|_| std::array::from_fn(|_| gauss(rng)))
        .collect()
}

/// `base` plus a small random perturbation of size `eps`.
pub fn perturb(rng: &mut ChaCha8Rng, base: &[[f64; 3]], eps: f64) -> Vec<[f64; 3]> {
    base.iter()
        .map(|p| std::array::from_fn(|k| p[k] + eps * gauss(rng)))
        .collect()
}

pub fn max_dist(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Triangles of a fan over `n` vertices (any fixed triangulation will do for PCA).
pub fn fan(n: usize) -> Vec<[u32; 3]> {
    (1..n as u32 - 1).map(|i| [0, i, i + 1]).collect()
}
