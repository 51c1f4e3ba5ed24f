//! Each texel's left–right mirror on the mean shape: the texel whose surface point is
//! nearest the point's reflection in the plane `x = x̄` (x̄ the mean x of the vertices; the
//! model frame has x to the viewer's right), with a normal that mirrors the texel's own.

use cafm_uv::UvAtlas;

use crate::texels::TexelMap;

/// No mirror texel.
pub(crate) const NO_MIRROR: u32 = u32::MAX;

/// For every texel the index of its mirror texel, [`NO_MIRROR`] outside the charts or where
/// no texel lies within two texel spacings of the reflected point with a normal within 60°
/// of the reflected normal (the mean shape is not symmetric there).
pub(crate) fn mirror_texels(atlas: &UvAtlas, texels: &TexelMap, mean: &[[f64; 3]]) -> Vec<u32> {
    let n = texels.size() as usize * texels.size() as usize;
    let mesh = cafm_trimesh::TriMesh {
        positions: mean.to_vec(),
        triangles: atlas
            .triangles
            .iter()
            .map(|t| t.map(|i| atlas.source[i as usize]))
            .collect(),
    };
    let normals: Vec<[f64; 3]> = cafm_trimesh::vertex_normals(&mesh)
        .into_iter()
        .map(unit)
        .collect();
    let mut points = Vec::new();
    for i in 0..n {
        if let (Some(p), Some(q)) = (
            texels.interpolate(atlas, i, mean),
            texels.interpolate(atlas, i, &normals),
        ) {
            points.push((i as u32, p, unit(q)));
        }
    }
    let mut out = vec![NO_MIRROR; n];
    if points.is_empty() {
        return out;
    }
    let area: f64 = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mean[i as usize]);
            0.5 * len(cross(sub(b, a), sub(c, a)))
        })
        .sum();
    // Texel spacing on the surface: the surface shared among its texels.
    let h = (area / points.len() as f64).sqrt().max(1e-12);
    let cell = 2.0 * h;
    let x_mid = mean.iter().map(|p| p[0]).sum::<f64>() / mean.len() as f64;
    let key = |p: [f64; 3]| p.map(|c| (c / cell).floor() as i64);
    let mut grid: Vec<([i64; 3], usize)> = points
        .iter()
        .enumerate()
        .map(|(k, (_, p, _))| (key(*p), k))
        .collect();
    grid.sort_unstable();
    for &(texel, p, normal) in &points {
        let r = [2.0 * x_mid - p[0], p[1], p[2]];
        let rn = [-normal[0], normal[1], normal[2]];
        let c = key(r);
        let mut best: Option<(f64, u32)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let k = [c[0] + dx, c[1] + dy, c[2] + dz];
                    let start = grid.partition_point(|(g, _)| *g < k);
                    for &(g, idx) in &grid[start..] {
                        if g != k {
                            break;
                        }
                        let (t, q, qn) = points[idx];
                        let d = len(sub(q, r));
                        if d <= cell
                            && dot(qn, rn) >= 0.5
                            && best.is_none_or(|(bd, bt)| (d, t) < (bd, bt))
                        {
                            best = Some((d, t));
                        }
                    }
                }
            }
        }
        if let Some((_, t)) = best {
            out[texel as usize] = t;
        }
    }
    out
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[i] - b[i])
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[(i + 1) % 3] * b[(i + 2) % 3] - a[(i + 2) % 3] * b[(i + 1) % 3])
}

fn len(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let l = len(a);
    if l > 0.0 { a.map(|c| c / l) } else { a }
}
