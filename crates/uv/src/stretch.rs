//! How far the layout is from an isometry: the texture stretch metric of Sander, Snyder,
//! Gortler and Hoppe, "Texture mapping progressive meshes" (SIGGRAPH 2001), eqs. 2–3.

use crate::atlas::UvAtlas;

/// Stretch of a layout against the 3D surface, after one global scale that makes the total
/// UV area equal the total surface area (so 1 means no stretch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stretch {
    /// Area-weighted L² stretch, `sqrt(Σ A·(Γ² + γ²)/2 / Σ A)` (Sander eq. 3), ≥ 1.
    pub l2: f64,
    /// Worst triangle's L∞ stretch `Γ` (its largest singular value).
    pub linf: f64,
    /// Share of the surface area on triangles whose UV area differs from their 3D area by
    /// more than a factor 2, either way.
    pub distorted_area: f64,
}

impl UvAtlas {
    /// The stretch of this layout on a surface with these model-vertex positions (the mean
    /// shape it was made from, or any shape of the model). Degenerate triangles (zero area in
    /// 3D or in UV) are left out.
    pub fn stretch(&self, positions: &[[f64; 3]]) -> Stretch {
        let mut tris = Vec::with_capacity(self.triangles.len());
        let (mut area3, mut area2) = (0.0, 0.0);
        for t in &self.triangles {
            let p = t.map(|i| positions[self.source[i as usize] as usize]);
            let q = t.map(|i| self.uv[i as usize].map(f64::from));
            let a2 = 0.5
                * ((q[1][0] - q[0][0]) * (q[2][1] - q[0][1])
                    - (q[2][0] - q[0][0]) * (q[1][1] - q[0][1]));
            let e1 = sub(p[1], p[0]);
            let e2 = sub(p[2], p[0]);
            let a3 = 0.5 * norm(cross(e1, e2));
            if a2.abs() <= 0.0 || a3 <= 0.0 {
                continue;
            }
            area3 += a3;
            area2 += a2.abs();
            tris.push((p, q, a2, a3));
        }
        if tris.is_empty() {
            return Stretch {
                l2: f64::NAN,
                linf: f64::NAN,
                distorted_area: f64::NAN,
            };
        }
        // Scale UV lengths so the areas agree overall.
        let k = (area2 / area3).sqrt();
        let (mut sum, mut linf, mut bad) = (0.0, 0.0f64, 0.0);
        for (p, q, a2, a3) in tris {
            // Sander eq. 2: S_s = ∂q/∂s, S_t = ∂q/∂t with q the 3D point, (s, t) the UV.
            let (s1, s2, s3) = (q[0][0], q[1][0], q[2][0]);
            let (t1, t2, t3) = (q[0][1], q[1][1], q[2][1]);
            let d = 2.0 * a2;
            let mut ss = [0.0; 3];
            let mut st = [0.0; 3];
            for c in 0..3 {
                ss[c] = (p[0][c] * (t2 - t3) + p[1][c] * (t3 - t1) + p[2][c] * (t1 - t2)) / d;
                st[c] = (p[0][c] * (s3 - s2) + p[1][c] * (s1 - s3) + p[2][c] * (s2 - s1)) / d;
            }
            let (a, b, c) = (dot(ss, ss), dot(ss, st), dot(st, st));
            let root = ((a - c) * (a - c) + 4.0 * b * b).sqrt();
            let big = (0.5 * (a + c + root)).sqrt() * k;
            let small = (0.5 * (a + c - root)).max(0.0).sqrt() * k;
            sum += a3 * (big * big + small * small) / 2.0;
            linf = linf.max(big);
            let ratio = a2.abs() / (k * k * a3);
            if !(0.5..=2.0).contains(&ratio) {
                bad += a3;
            }
        }
        Stretch {
            l2: (sum / area3).sqrt(),
            linf,
            distorted_area: bad / area3,
        }
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
