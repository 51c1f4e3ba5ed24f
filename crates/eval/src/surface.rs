//! Geometry of the mean surface that calibration needs: the mirror map, the vertex
//! spacing, and the least-squares point of a triangle.

/// For every vertex, the vertex nearest to its mirror image `(−x, y, z)` on the mean
/// shape (the model frame's x is the face's left–right axis), and the largest such
/// distance (how symmetric the mesh is).
pub fn mirror_map(mean: &[[f64; 3]]) -> (Vec<u32>, f64) {
    let mut worst = 0.0f64;
    let map = mean
        .iter()
        .map(|p| {
            let m = [-p[0], p[1], p[2]];
            let (best, d2) = mean
                .iter()
                .enumerate()
                .map(|(i, q)| (i, dist2(&m, q)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, 0.0));
            worst = worst.max(d2.sqrt());
            best as u32
        })
        .collect();
    (map, worst)
}

/// Median edge length of the mesh on the mean shape: the "vertex spacing".
pub fn vertex_spacing(mean: &[[f64; 3]], triangles: &[[u32; 3]]) -> f64 {
    let mut e: Vec<f64> = triangles
        .iter()
        .flat_map(|t| {
            [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
                .map(|(a, b)| dist2(&mean[a as usize], &mean[b as usize]).sqrt())
        })
        .collect();
    if e.is_empty() {
        return 0.0;
    }
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

pub(crate) fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|c| (a[c] - b[c]) * (a[c] - b[c])).sum()
}

/// A weighted vertex combination's position on a shape.
pub(crate) fn combine(weights: &[(u32, f64)], pos: &[[f64; 3]]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for &(v, w) in weights {
        for c in 0..3 {
            out[c] += w * pos[v as usize][c];
        }
    }
    out
}

/// The quadratic `c − 2gᵀx + xᵀHx` in the barycentric coordinates `x = (s, t)` of a
/// triangle (`b = (1−s−t, s, t)`), accumulated from weighted 2D residuals
/// `Q₀ + [Q₁−Q₀, Q₂−Q₀]·x − u`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Quadratic {
    h: [[f64; 2]; 2],
    g: [f64; 2],
    c: f64,
}

impl Quadratic {
    /// Adds `w·|Q₀ + D·x − u|²` for corner projections `q` and annotation `u`.
    pub fn add(&mut self, q: [[f64; 2]; 3], u: [f64; 2], w: f64) {
        let d = [
            [q[1][0] - q[0][0], q[2][0] - q[0][0]],
            [q[1][1] - q[0][1], q[2][1] - q[0][1]],
        ];
        let r = [u[0] - q[0][0], u[1] - q[0][1]];
        for a in 0..2 {
            for b in 0..2 {
                self.h[a][b] += w * (d[0][a] * d[0][b] + d[1][a] * d[1][b]);
            }
            self.g[a] += w * (d[0][a] * r[0] + d[1][a] * r[1]);
        }
        self.c += w * (r[0] * r[0] + r[1] * r[1]);
    }

    fn value(&self, x: [f64; 2]) -> f64 {
        let hx = [
            self.h[0][0] * x[0] + self.h[0][1] * x[1],
            self.h[1][0] * x[0] + self.h[1][1] * x[1],
        ];
        self.c - 2.0 * (self.g[0] * x[0] + self.g[1] * x[1]) + x[0] * hx[0] + x[1] * hx[1]
    }

    /// The minimum over the triangle `s, t ≥ 0, s + t ≤ 1`: the interior stationary point
    /// if it lies inside, else the best point of the three edges. Returns `(cost, s, t)`.
    pub fn minimise(&self) -> (f64, f64, f64) {
        let mut best = (f64::INFINITY, 0.0, 0.0);
        let mut try_point = |s: f64, t: f64| {
            if s >= -1e-12 && t >= -1e-12 && s + t <= 1.0 + 1e-12 {
                let (s, t) = (s.max(0.0), t.max(0.0));
                let sum = s + t;
                let (s, t) = if sum > 1.0 {
                    (s / sum, t / sum)
                } else {
                    (s, t)
                };
                let v = self.value([s, t]);
                if v < best.0 {
                    best = (v, s, t);
                }
            }
        };
        let det = self.h[0][0] * self.h[1][1] - self.h[0][1] * self.h[1][0];
        if det > 1e-14 * (self.h[0][0] * self.h[1][1]).abs().max(f64::MIN_POSITIVE) {
            let s = (self.h[1][1] * self.g[0] - self.h[0][1] * self.g[1]) / det;
            let t = (self.h[0][0] * self.g[1] - self.h[1][0] * self.g[0]) / det;
            try_point(s, t);
        }
        // Edges: x = p + τ·e, τ ∈ [0, 1].
        for (p, e) in [
            ([0.0, 0.0], [1.0, 0.0]),
            ([0.0, 0.0], [0.0, 1.0]),
            ([1.0, 0.0], [-1.0, 1.0]),
        ] {
            let he = [
                self.h[0][0] * e[0] + self.h[0][1] * e[1],
                self.h[1][0] * e[0] + self.h[1][1] * e[1],
            ];
            let ehe = e[0] * he[0] + e[1] * he[1];
            // d/dτ = 2(eᵀH(p + τe) − gᵀe) = 0
            let hp = [
                self.h[0][0] * p[0] + self.h[0][1] * p[1],
                self.h[1][0] * p[0] + self.h[1][1] * p[1],
            ];
            let num = self.g[0] * e[0] + self.g[1] * e[1] - (e[0] * hp[0] + e[1] * hp[1]);
            let tau = if ehe > 0.0 {
                (num / ehe).clamp(0.0, 1.0)
            } else {
                0.0
            };
            try_point(p[0] + tau * e[0], p[1] + tau * e[1]);
            try_point(p[0], p[1]);
            try_point(p[0] + e[0], p[1] + e[1]);
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The triangle minimum against a dense grid search of the same quadratic.
    #[test]
    fn minimise_matches_grid_search() {
        let cases: [[[f64; 2]; 3]; 3] = [
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            [[0.0, 0.0], [2.0, 0.5], [0.3, 1.0]],
            [[1.0, 1.0], [1.0, 2.0], [3.0, 1.0]],
        ];
        for q in cases {
            for u in [[0.2, 0.3], [5.0, -1.0], [-3.0, 4.0], [0.9, 0.9]] {
                let mut quad = Quadratic::default();
                quad.add(q, u, 1.0);
                let (v, s, t) = quad.minimise();
                assert!(s >= 0.0 && t >= 0.0 && s + t <= 1.0 + 1e-12);
                let mut grid = f64::INFINITY;
                let m = 400;
                for i in 0..=m {
                    for k in 0..=(m - i) {
                        grid = grid.min(quad.value([i as f64 / m as f64, k as f64 / m as f64]));
                    }
                }
                assert!(v <= grid + 1e-12, "{v} > grid {grid}");
                assert!(v >= grid - 1e-3 * (1.0 + grid), "{v} far below grid {grid}");
            }
        }
    }
}
