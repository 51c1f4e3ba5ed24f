//! Area-weighted vertex normals.

use crate::mesh::TriMesh;

/// Unit vertex normals, each the normalised sum of the (counter-clockwise) normals of
/// the triangles around the vertex weighted by triangle area.
///
/// The weighting falls out of summing raw cross products `(b−a)×(c−a)`, whose length is
/// twice the triangle's area. A vertex in no triangle of non-zero area (or whose sum is
/// not finite, from coordinates near `f64::MAX`) gets `(0, 0, 1)`. Triangles with an
/// out-of-range index are skipped; [`TriMesh::validate`] reports them.
pub fn vertex_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let p = &mesh.positions;
    let mut sum = vec![[0.0f64; 3]; p.len()];
    for tri in &mesh.triangles {
        let [a, b, c] = tri.map(|i| i as usize);
        let (Some(pa), Some(pb), Some(pc)) = (p.get(a), p.get(b), p.get(c)) else {
            continue;
        };
        let n = cross(sub(*pb, *pa), sub(*pc, *pa));
        for v in [a, b, c] {
            for k in 0..3 {
                sum[v][k] += n[k];
            }
        }
    }
    sum.into_iter()
        .map(|s| {
            let len = s.iter().map(|x| x * x).sum::<f64>().sqrt();
            if len > 0.0 && len.is_finite() {
                s.map(|x| x / len)
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_triangle_normal_follows_winding() {
        let mut mesh = TriMesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [0.0, 3.0, 0.0],
                [5.0, 5.0, 5.0],
            ],
            triangles: vec![[0, 1, 2]],
        };
        let n = vertex_normals(&mesh);
        assert_eq!(&n[..3], &[[0.0, 0.0, 1.0]; 3]);
        // Vertex 3 is in no triangle: the documented fallback.
        assert_eq!(n[3], [0.0, 0.0, 1.0]);
        mesh.triangles = vec![[0, 2, 1]];
        assert_eq!(vertex_normals(&mesh)[0], [0.0, 0.0, -1.0]);
    }

    #[test]
    fn area_weighting() {
        // Two triangles sharing vertex 0: one in the z=0 plane with area 50, one in the
        // x=0 plane with area 0.5. The sum of the raw normals is (1, 0, 100)·const.
        let mesh = TriMesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [10.0, 0.0, 0.0],
                [0.0, 10.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 1.0, 0.0],
            ],
            triangles: vec![[0, 1, 2], [0, 3, 4]],
        };
        let n = vertex_normals(&mesh)[0];
        let len = (1.0f64 + 100.0 * 100.0).sqrt();
        let want = [-1.0 / len, 0.0, 100.0 / len];
        for k in 0..3 {
            assert!(
                (n[k] - want[k]).abs() <= 4.0 * f64::EPSILON,
                "{n:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn degenerate_and_out_of_range_triangles_do_not_panic() {
        let mesh = TriMesh {
            positions: vec![[1.0, 1.0, 1.0]; 3],
            triangles: vec![[0, 1, 2], [0, 1, 7]],
        };
        assert_eq!(vertex_normals(&mesh), vec![[0.0, 0.0, 1.0]; 3]);
    }
}
