//! Shapes and helpers shared by the integration tests.
#![allow(dead_code)]

use cafm_mesh::TriMesh;

/// The regular octahedron with vertices ±e_x, ±e_y, ±e_z, faces counter-clockwise
/// from outside.
pub fn octahedron() -> TriMesh {
    TriMesh {
        positions: vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ],
        // Each face (sx e_x, sy e_y, sz e_z) ordered so the winding is outward.
        triangles: vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ],
    }
}

/// The cube [-1, 1]³ translated by `offset`, two triangles per face, outward winding.
pub fn cube(offset: [f64; 3]) -> TriMesh {
    let mut positions = Vec::new();
    for i in 0..8u32 {
        let c = |bit: u32| if i & bit != 0 { 1.0 } else { -1.0 };
        positions.push([c(1) + offset[0], c(2) + offset[1], c(4) + offset[2]]);
    }
    // Vertex i has x = bit 0, y = bit 1, z = bit 2. Quads listed counter-clockwise
    // seen from outside.
    let quads = [
        [0, 2, 3, 1], // z = -1
        [4, 5, 7, 6], // z = +1
        [0, 1, 5, 4], // y = -1
        [2, 6, 7, 3], // y = +1
        [0, 4, 6, 2], // x = -1
        [1, 3, 7, 5], // x = +1
    ];
    let mut triangles = Vec::new();
    for [a, b, c, d] in quads {
        triangles.push([a, b, c]);
        triangles.push([a, c, d]);
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// A latitude-longitude sphere of radius `r` with `stacks` rings and `slices` segments,
/// one vertex per pole, outward winding.
pub fn uv_sphere(r: f64, stacks: u32, slices: u32) -> TriMesh {
    use std::f64::consts::PI;
    let mut positions = vec![[0.0, 0.0, r]];
    for s in 1..stacks {
        let th = PI * f64::from(s) / f64::from(stacks);
        for k in 0..slices {
            let ph = 2.0 * PI * f64::from(k) / f64::from(slices);
            positions.push([
                r * th.sin() * ph.cos(),
                r * th.sin() * ph.sin(),
                r * th.cos(),
            ]);
        }
    }
    positions.push([0.0, 0.0, -r]);
    let south = positions.len() as u32 - 1;
    let ring = |s: u32, k: u32| 1 + (s - 1) * slices + k % slices;
    let mut triangles = Vec::new();
    for k in 0..slices {
        triangles.push([0, ring(1, k), ring(1, k + 1)]);
        triangles.push([south, ring(stacks - 1, k + 1), ring(stacks - 1, k)]);
    }
    for s in 1..stacks - 1 {
        for k in 0..slices {
            let (a, b, c, d) = (
                ring(s, k),
                ring(s + 1, k),
                ring(s + 1, k + 1),
                ring(s, k + 1),
            );
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// The mesh with positions rounded to `f32`, as a GLB stores them.
pub fn f32_rounded(mesh: &TriMesh) -> TriMesh {
    TriMesh {
        positions: mesh
            .positions
            .iter()
            .map(|p| p.map(|x| f64::from(x as f32)))
            .collect(),
        triangles: mesh.triangles.clone(),
    }
}

/// Component-wise bounds.
pub fn bounds(v: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in v {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Checks the GLB container (header, 4-byte aligned JSON then BIN chunk, lengths
/// adding up) and returns the parsed JSON chunk.
pub fn glb_json(bytes: &[u8]) -> serde_json::Value {
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(u32_at(4), 2, "GLB version");
    assert_eq!(u32_at(8), bytes.len(), "GLB header length");
    let json_len = u32_at(12);
    assert_eq!(u32_at(16), 0x4E4F_534A, "first chunk is JSON");
    assert_eq!(json_len % 4, 0);
    let bin_at = 20 + json_len;
    let bin_len = u32_at(bin_at);
    assert_eq!(u32_at(bin_at + 4), 0x004E_4942, "second chunk is BIN");
    assert_eq!(bin_len % 4, 0);
    assert_eq!(bin_at + 8 + bin_len, bytes.len());
    serde_json::from_slice(&bytes[20..bin_at]).unwrap()
}
