//! Head parameters and the deformation that turns the template into a cat-like head.

use cafm_trimesh::TriMesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

use crate::geometry::{V3, add, bump, dot, normalize, rotate, scale};
use crate::template::{EAR_RADIUS, EarFrame, Template};

/// Number of random smooth bumps per head: individual variation that no named
/// parameter explains, so the PCA spectrum decays smoothly instead of stopping dead.
const NOISE_BUMPS: usize = 4;

/// The strengths of every deformation of one head (lengths in template units:
/// the template sphere has radius 1).
#[derive(Debug, Clone, PartialEq)]
pub struct HeadParams {
    /// Half-width of the head (x semi-axis).
    pub width: f64,
    /// Half-height of the head (y semi-axis).
    pub height: f64,
    /// Half-depth of the head (z semi-axis).
    pub depth: f64,
    /// Outward push of the lower cheeks.
    pub cheeks: f64,
    /// Forward protrusion of the muzzle.
    pub snout: f64,
    /// Forward protrusion of the nose tip on top of the muzzle.
    pub nose: f64,
    /// Forward/down push of the chin.
    pub chin: f64,
    /// Forward bulge of the forehead.
    pub forehead: f64,
    /// Extra half-distance between the eyes (moves each eye region sideways).
    pub eye_spacing: f64,
    /// Depth of the eye sockets.
    pub eye_depth: f64,
    /// Height of the left and right ear cones (viewer's left first).
    pub ear_height: [f64; 2],
    /// Widening (> 1) or narrowing (< 1) of the raised part of the ears.
    pub ear_width: f64,
    /// Front-to-back flattening of the ears (0 = round cone, 1 = flat blade).
    pub ear_flatness: f64,
    /// Outward tilt of the ears (radians, rotation of the ear axis about z).
    pub ear_splay: f64,
    /// Forward tilt of the ears (radians, rotation about the ear's lateral axis).
    pub ear_tilt: f64,
    /// Sideways shift of the whole ear region (away from the midline when > 0).
    pub ear_shift: f64,
    /// Individual smooth bumps: (unit direction, radial amplitude).
    pub bumps: Vec<(V3, f64)>,
}

impl HeadParams {
    /// The average head: every parameter at the centre of its distribution.
    pub fn average() -> Self {
        Self {
            width: 1.0,
            height: 0.88,
            depth: 0.85,
            cheeks: 0.14,
            snout: 0.22,
            nose: 0.06,
            chin: 0.06,
            forehead: 0.04,
            eye_spacing: 0.0,
            eye_depth: 0.06,
            ear_height: [0.55, 0.55],
            ear_width: 1.0,
            ear_flatness: 0.55,
            ear_splay: 0.0,
            ear_tilt: 0.0,
            ear_shift: 0.0,
            bumps: Vec::new(),
        }
    }

    /// A random head: `seed` picks the population, `index` the individual (each
    /// index draws from its own ChaCha stream, so heads do not depend on how many
    /// others are generated).
    pub fn seeded(seed: u64, index: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        let avg = Self::average();
        let mut n = |mean: f64, sd: f64| -> f64 {
            // sd > 0 and finite by construction, so the distribution always exists.
            Normal::new(mean, sd).map_or(mean, |d| d.sample(&mut rng))
        };
        let width = n(avg.width, 0.07);
        let height = n(avg.height, 0.05);
        let depth = n(avg.depth, 0.05);
        let cheeks = n(avg.cheeks, 0.06);
        let snout = n(avg.snout, 0.07);
        let nose = n(avg.nose, 0.02);
        let chin = n(avg.chin, 0.03);
        let forehead = n(avg.forehead, 0.04);
        let eye_spacing = n(avg.eye_spacing, 0.04);
        let eye_depth = n(avg.eye_depth, 0.015);
        let ear = n(avg.ear_height[0], 0.10);
        // Mild asymmetry between the two ears of one cat.
        let ear_height = [ear * n(1.0, 0.04), ear * n(1.0, 0.04)];
        let ear_width = n(avg.ear_width, 0.12);
        let ear_flatness = n(avg.ear_flatness, 0.08).clamp(0.0, 0.9);
        let ear_splay = n(0.0, 0.12);
        let ear_tilt = n(0.0, 0.10);
        let ear_shift = n(0.0, 0.05);
        let bumps = (0..NOISE_BUMPS)
            .map(|_| {
                let dir = random_direction(&mut rng);
                let amp: f64 = rng.sample::<f64, _>(StandardNormal) * 0.02;
                (dir, amp)
            })
            .collect();
        Self {
            width,
            height,
            depth,
            cheeks,
            snout,
            nose,
            chin,
            forehead,
            eye_spacing,
            eye_depth,
            ear_height,
            ear_width,
            ear_flatness,
            ear_splay,
            ear_tilt,
            ear_shift,
            bumps,
        }
    }
}

/// A uniformly distributed unit vector (normalised Gaussian).
fn random_direction(rng: &mut ChaCha8Rng) -> V3 {
    loop {
        let v: V3 = [
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
        ];
        if dot(v, v) > 1e-12 {
            return normalize(v);
        }
    }
}

/// Region centres (before normalising) of the face deformations; mirrored in x where paired.
const CHEEK_RIGHT: V3 = [0.75, -0.35, 0.55];
const MUZZLE: V3 = [0.0, -0.32, 0.95];
const NOSE: V3 = [0.0, -0.12, 0.99];
const CHIN: V3 = [0.0, -0.72, 0.69];
const FOREHEAD: V3 = [0.0, 0.55, 0.83];

/// The head with parameters `p`: the template's vertices moved, its triangles kept.
pub fn head(template: &Template, p: &HeadParams) -> TriMesh {
    let mesh = template.mesh();
    let cat9 = template.cat9();
    let eye_of = |name: &str| -> V3 {
        cat9.iter()
            .find(|(n, _)| *n == name)
            .map_or([0.0, 0.0, 1.0], |&(_, i)| mesh.positions[i as usize])
    };
    let eyes = [eye_of("left_eye"), eye_of("right_eye")];
    let cheek_r = normalize(CHEEK_RIGHT);
    let cheek_l = [-cheek_r[0], cheek_r[1], cheek_r[2]];
    let (muzzle, nose, chin, forehead) = (
        normalize(MUZZLE),
        normalize(NOSE),
        normalize(CHIN),
        normalize(FOREHEAD),
    );
    let positions = mesh
        .positions
        .iter()
        .map(|&d| {
            let mut q = [p.width * d[0], p.height * d[1], p.depth * d[2]];
            q[0] += p.cheeks * (bump(d, cheek_r, 0.9) - bump(d, cheek_l, 0.9));
            let b = bump(d, muzzle, 0.6);
            q[2] += p.snout * b;
            q[1] -= 0.2 * p.snout * b;
            q[2] += p.nose * bump(d, nose, 0.25);
            let b = bump(d, chin, 0.45);
            q[2] += p.chin * b;
            q[1] -= 0.5 * p.chin * b;
            q[2] += p.forehead * bump(d, forehead, 0.6);
            for (eye, side) in eyes.iter().zip([-1.0, 1.0]) {
                q[0] += side * p.eye_spacing * bump(d, *eye, 0.35);
                q = add(q, scale(d, -p.eye_depth * bump(d, *eye, 0.22)));
            }
            for (k, frame) in template.ears.iter().enumerate() {
                q = add(q, ear_displacement(d, frame, p, k));
            }
            for &(dir, amp) in &p.bumps {
                q = add(q, scale(d, amp * bump(d, dir, 0.7)));
            }
            q
        })
        .collect();
    TriMesh {
        positions,
        triangles: mesh.triangles.clone(),
    }
}

/// The displacement of template direction `d` by ear `k` (0 = viewer's left): a
/// cone with its apex at the ear frame's centre vertex, flattened front to back,
/// tilted by splay and tilt, and the whole region shifted sideways.
fn ear_displacement(d: V3, frame: &EarFrame, p: &HeadParams, k: usize) -> V3 {
    let side = if k == 0 { -1.0 } else { 1.0 };
    let mut out = scale(
        frame.lateral,
        p.ear_shift * bump(d, frame.centre, 1.6 * EAR_RADIUS),
    );
    let theta = crate::geometry::angle(d, frame.centre);
    if theta < EAR_RADIUS {
        let t = 1.0 - theta / EAR_RADIUS;
        // Splay turns the tip away from the midline for both ears.
        let axis = rotate(frame.centre, [0.0, 0.0, 1.0], -side * p.ear_splay);
        let axis = rotate(axis, frame.lateral, side * p.ear_tilt);
        out = add(out, scale(axis, p.ear_height[k] * t));
        out = add(
            out,
            scale(frame.depth, -p.ear_flatness * t * dot(d, frame.depth)),
        );
        out = add(
            out,
            scale(
                frame.lateral,
                (p.ear_width - 1.0) * t * dot(d, frame.lateral),
            ),
        );
    }
    out
}

/// `count` random heads of population `seed` (head i from [`HeadParams::seeded`]`(seed, i)`).
pub fn heads(seed: u64, count: usize) -> Vec<TriMesh> {
    let template = Template::new();
    (0..count as u64)
        .map(|i| head(&template, &HeadParams::seeded(seed, i)))
        .collect()
}
