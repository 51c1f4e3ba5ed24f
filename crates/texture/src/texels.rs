//! Which surface point each texel shows: the atlas's triangles scanned in texture space.

use cafm_render::scan_triangle;
use cafm_uv::UvAtlas;

/// No triangle covers this texel.
const NONE: u32 = u32::MAX;

/// For every texel of a `size × size` texture (row-major from the top-left), the atlas
/// triangle whose texture-space interior holds the texel's centre and the barycentric
/// weights of that centre (the same top-left fill rule as the rasteriser, so a texel belongs
/// to at most one triangle), and the texels grouped by triangle, so that a photo's
/// per-triangle work (its corners' projection, normals, sampling density) is done once per
/// triangle rather than once per texel.
#[derive(Debug, Clone)]
pub struct TexelMap {
    size: u32,
    triangle: Vec<u32>,
    weights: Vec<[f32; 3]>,
    /// Texel indices ordered by triangle, row-major within one triangle.
    by_triangle: Vec<u32>,
    /// `by_triangle[starts[t]..starts[t + 1]]` are triangle `t`'s texels.
    starts: Vec<u32>,
}

impl TexelMap {
    /// Scans the atlas's triangles at this texture size.
    pub fn new(atlas: &UvAtlas, size: u32) -> TexelMap {
        let n = size as usize * size as usize;
        let mut triangle = vec![NONE; n];
        let mut weights = vec![[0.0f32; 3]; n];
        let s = f64::from(size);
        for (t, tri) in atlas.triangles.iter().enumerate() {
            let v = tri.map(|i| {
                let uv = atlas.uv[i as usize];
                [f64::from(uv[0]) * s, f64::from(uv[1]) * s]
            });
            scan_triangle(v, size, size, |x, y, b| {
                let i = y as usize * size as usize + x as usize;
                triangle[i] = t as u32;
                weights[i] = b.map(|w| w as f32);
            });
        }
        // Grouped by triangle from the final map (a later triangle overlapping an earlier
        // one in texture space owns the texels it covered last).
        let mut starts = vec![0u32; atlas.triangles.len() + 1];
        for &t in &triangle {
            if t != NONE {
                starts[t as usize + 1] += 1;
            }
        }
        for t in 0..atlas.triangles.len() {
            starts[t + 1] += starts[t];
        }
        let mut next = starts.clone();
        let mut by_triangle = vec![0u32; starts[atlas.triangles.len()] as usize];
        for (i, &t) in triangle.iter().enumerate() {
            if t != NONE {
                by_triangle[next[t as usize] as usize] = i as u32;
                next[t as usize] += 1;
            }
        }
        TexelMap {
            size,
            triangle,
            weights,
            by_triangle,
            starts,
        }
    }

    /// The texels of atlas triangle `t` (indices, row-major), each with its weights.
    #[inline]
    pub fn of_triangle(&self, t: usize) -> impl Iterator<Item = (usize, [f32; 3])> + '_ {
        let range = self.starts[t] as usize..self.starts[t + 1] as usize;
        self.by_triangle[range].iter().map(|&i| {
            let i = i as usize;
            (i, self.weights[i])
        })
    }

    /// The texture's side in texels.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// The triangle and barycentric weights of texel `index`, or `None` outside the charts.
    #[inline]
    pub fn get(&self, index: usize) -> Option<(usize, [f32; 3])> {
        let t = self.triangle[index];
        (t != NONE).then(|| (t as usize, self.weights[index]))
    }

    /// Whether texel `index` lies inside a chart.
    #[inline]
    pub fn inside(&self, index: usize) -> bool {
        self.triangle[index] != NONE
    }

    /// How many texels lie inside the charts.
    pub fn inside_count(&self) -> usize {
        self.by_triangle.len()
    }

    /// The point of texel `index` on a surface with these model-vertex values (positions,
    /// normals), interpolated with its weights.
    #[inline]
    pub fn interpolate(
        &self,
        atlas: &UvAtlas,
        index: usize,
        per_vertex: &[[f64; 3]],
    ) -> Option<[f64; 3]> {
        let (t, w) = self.get(index)?;
        let tri = atlas.triangles[t];
        let mut p = [0.0; 3];
        for k in 0..3 {
            let v = per_vertex[atlas.source[tri[k] as usize] as usize];
            for c in 0..3 {
                p[c] += f64::from(w[k]) * v[c];
            }
        }
        Some(p)
    }
}
