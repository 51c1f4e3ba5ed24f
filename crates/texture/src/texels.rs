//! Which surface point each texel shows: the atlas's triangles scanned in texture space.

use cafm_render::scan_triangle;
use cafm_uv::UvAtlas;

/// No triangle covers this texel.
const NONE: u32 = u32::MAX;

/// For every texel of a `size × size` texture (row-major from the top-left), the atlas
/// triangle whose texture-space interior holds the texel's centre and the barycentric
/// weights of that centre (the same top-left fill rule as the rasteriser, so a texel belongs
/// to at most one triangle).
#[derive(Debug, Clone)]
pub struct TexelMap {
    size: u32,
    triangle: Vec<u32>,
    weights: Vec<[f32; 3]>,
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
        TexelMap {
            size,
            triangle,
            weights,
        }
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
        self.triangle.iter().filter(|&&t| t != NONE).count()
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
