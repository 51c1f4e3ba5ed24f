//! The template head: a subdivided icosphere with named landmark vertices.

use std::collections::HashMap;

use cafm_trimesh::TriMesh;

use crate::geometry::{V3, add, angle, cross, dot, normalize, scale, sub};

/// The cat9 landmark names in the CAT dataset's order (Zhang et al. 2008): eyes,
/// mouth, then the ear points listed left to right in the image (left ear: outer
/// base, tip, inner base; right ear: inner base, tip, outer base).
pub const CAT9_NAMES: [&str; 9] = [
    "left_eye",
    "right_eye",
    "mouth",
    "left_ear_1",
    "left_ear_2",
    "left_ear_3",
    "right_ear_1",
    "right_ear_2",
    "right_ear_3",
];

/// Icosphere subdivision level: 3 gives 642 vertices, enough for cone ears three
/// rings deep while keeping the demo model file small.
const LEVEL: usize = 3;

/// Directions (before normalising) of the viewer's-left landmarks on the unit
/// sphere; the right ones are their mirror images in x.
const LEFT_EYE_DIR: V3 = [-0.36, 0.12, 0.925];
const MOUTH_DIR: V3 = [0.0, -0.45, 0.89];
const LEFT_EAR_DIR: V3 = [-0.52, 0.80, 0.10];

/// Angular radius (radians) of the template region each ear is pulled out of.
pub(crate) const EAR_RADIUS: f64 = 0.45;

/// A local frame at an ear: `centre` (the tip vertex's direction), `lateral`
/// (tangent pointing away from the midline) and `depth` (tangent pointing
/// roughly front to back), all unit and orthogonal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EarFrame {
    pub(crate) centre: V3,
    pub(crate) lateral: V3,
    pub(crate) depth: V3,
}

/// The template every head is deformed from: a closed unit icosphere
/// (counter-clockwise triangles seen from outside) and its cat9 landmark vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    mesh: TriMesh,
    cat9: Vec<(&'static str, u32)>,
    mirror: Vec<u32>,
    pub(crate) ears: [EarFrame; 2],
}

impl Template {
    /// Builds the template (deterministic: same vertices, order and triangles every time).
    pub fn new() -> Self {
        let mesh = icosphere(LEVEL);
        let mirror = mirror_map(&mesh.positions);
        let nearest = |dir: V3, midline: bool| -> u32 {
            let dir = normalize(dir);
            let mut best = (f64::INFINITY, 0u32);
            for (i, p) in mesh.positions.iter().enumerate() {
                if midline && p[0].abs() > 1e-9 {
                    continue;
                }
                let a = angle(*p, dir);
                if a < best.0 {
                    // Vertex counts are far below u32::MAX (642).
                    best = (a, i as u32);
                }
            }
            best.1
        };
        let left_eye = nearest(LEFT_EYE_DIR, false);
        let mouth = nearest(MOUTH_DIR, true);
        let left_tip = nearest(LEFT_EAR_DIR, false);
        let left_frame = ear_frame(mesh.positions[left_tip as usize], -1.0);
        // Bases: the template vertices nearest to points 85 % of the way to the
        // ear region's rim along the lateral tangent, outward and inward.
        let rim = |frame: &EarFrame, sign: f64| -> V3 {
            let a = 0.85 * EAR_RADIUS;
            add(
                scale(frame.centre, a.cos()),
                scale(frame.lateral, sign * a.sin()),
            )
        };
        let left_outer = nearest(rim(&left_frame, 1.0), false);
        let left_inner = nearest(rim(&left_frame, -1.0), false);
        let m = |i: u32| mirror[i as usize];
        let right_tip = m(left_tip);
        let right_frame = ear_frame(mesh.positions[right_tip as usize], 1.0);
        let cat9 = vec![
            ("left_eye", left_eye),
            ("right_eye", m(left_eye)),
            ("mouth", mouth),
            ("left_ear_1", left_outer),
            ("left_ear_2", left_tip),
            ("left_ear_3", left_inner),
            ("right_ear_1", m(left_inner)),
            ("right_ear_2", right_tip),
            ("right_ear_3", m(left_outer)),
        ];
        Self {
            mesh,
            cat9,
            mirror,
            ears: [left_frame, right_frame],
        }
    }

    /// The template mesh (unit sphere positions).
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.mesh.positions.len()
    }

    /// The cat9 landmarks as `(name, vertex index)`, in [`CAT9_NAMES`] order.
    pub fn cat9(&self) -> &[(&'static str, u32)] {
        &self.cat9
    }

    /// The vertex that is the mirror image (x → −x) of vertex `i`; the template
    /// is bilaterally symmetric, so this is a permutation.
    pub fn mirror(&self, i: usize) -> Option<u32> {
        self.mirror.get(i).copied()
    }
}

impl Default for Template {
    fn default() -> Self {
        Self::new()
    }
}

/// The ear frame at tip direction `centre`; `side` is −1 for the viewer's left (−x).
fn ear_frame(centre: V3, side: f64) -> EarFrame {
    let out = [side, 0.0, 0.0];
    let lateral = normalize(sub(out, scale(centre, dot(out, centre))));
    let depth = cross(centre, lateral);
    EarFrame {
        centre,
        lateral,
        depth,
    }
}

/// A subdivided icosahedron on the unit sphere. The base icosahedron
/// `(±1, ±φ, 0), (0, ±1, ±φ), (±φ, 0, ±1)` is symmetric under x → −x, and midpoint
/// subdivision keeps that, so every vertex has a mirror vertex.
fn icosphere(level: usize) -> TriMesh {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<V3> = [
        [-1.0, phi, 0.0],
        [1.0, phi, 0.0],
        [-1.0, -phi, 0.0],
        [1.0, -phi, 0.0],
        [0.0, -1.0, phi],
        [0.0, 1.0, phi],
        [0.0, -1.0, -phi],
        [0.0, 1.0, -phi],
        [phi, 0.0, -1.0],
        [phi, 0.0, 1.0],
        [-phi, 0.0, -1.0],
        [-phi, 0.0, 1.0],
    ]
    .into_iter()
    .map(normalize)
    .collect();
    // Counter-clockwise seen from outside.
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<V3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *midpoints.entry(key).or_insert_with(|| {
                let p = normalize(add(positions[a as usize], positions[b as usize]));
                positions.push(p);
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for &[a, b, c] in &triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// For each vertex, the index of the vertex at its mirror image (x → −x).
fn mirror_map(positions: &[V3]) -> Vec<u32> {
    let key = |p: V3| {
        // Quantised coordinates: mirrored vertices agree to rounding error only.
        let q = |x: f64| (x * 1e9).round() as i64;
        (q(p[0]), q(p[1]), q(p[2]))
    };
    let index: HashMap<_, u32> = positions
        .iter()
        .enumerate()
        .map(|(i, &p)| (key(p), i as u32))
        .collect();
    positions
        .iter()
        .map(|&p| {
            // Normalisation commutes with negating x, so the mirror is always present.
            index
                .get(&key([-p[0], p[1], p[2]]))
                .copied()
                .unwrap_or(u32::MAX)
        })
        .collect()
}
