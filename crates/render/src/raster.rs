//! Scan conversion and the z-buffer. Geometry is floating point; edge functions are
//! evaluated exactly in integers on a 1/256-pixel grid, so the fill rule's ties are decided
//! the same way by both triangles of a shared edge.

use crate::error::RenderError;
use crate::image::{Image, Rgb};

/// Sub-pixel precision: vertices snap to 1/`SUB` of a pixel.
const SUB: i64 = 256;
/// Vertices farther than this from the origin (in pixels) make their triangle undrawn:
/// it keeps the exact integer edge functions inside `i64`.
const MAX_COORD: f64 = 1.0e6;

/// A mesh in screen coordinates: `vertices[i] = [x_pixel, y_pixel, depth]` (y down, depth
/// growing towards the viewer) and triangles counter-clockwise as seen from outside in the
/// y-up frame, as `cafm-mesh` stores them (so a front face is counter-clockwise as the
/// picture is seen).
#[derive(Debug, Clone, Copy)]
pub struct ScreenMesh<'a> {
    /// Per-vertex `[x, y, depth]` in pixels.
    pub vertices: &'a [[f64; 3]],
    /// Triangles as 0-based vertex indices.
    pub triangles: &'a [[u32; 3]],
}

/// How a mesh is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshStyle {
    /// Surface colour under full light.
    pub albedo: Rgb,
    /// Light that reaches every surface regardless of its normal, in [0, 1]: the shade is
    /// `albedo · (ambient + (1 − ambient)·max(0, n·l))` with `l` the head-on light (0, 0, 1).
    pub ambient: f64,
    /// Skip triangles that face away from the viewer. When they are drawn (an open mesh such
    /// as a face mask seen from the side) they are lit from their own side at 60 % of the
    /// albedo, so the inside of a mask is told from its outside.
    pub cull_back_faces: bool,
    /// Draw the visible triangles' edges in this colour.
    pub wireframe: Option<Rgb>,
}

impl Default for MeshStyle {
    /// A light grey surface, ambient 0.15, back faces culled, no wireframe.
    fn default() -> Self {
        MeshStyle {
            albedo: Rgb([225, 225, 225]),
            ambient: 0.15,
            cull_back_faces: true,
            wireframe: None,
        }
    }
}

/// A colour buffer with a depth buffer: what [`Layer::draw_mesh`] draws into, blended onto a
/// picture by [`Layer::composite_over`]. Pixels no triangle covered stay transparent.
#[derive(Debug, Clone)]
pub struct Layer {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) color: Vec<Rgb>,
    pub(crate) depth: Vec<f64>,
}

#[derive(Clone, Copy)]
struct Fixed {
    x: i64,
    y: i64,
}

#[inline]
fn edge(a: Fixed, b: Fixed, px: i64, py: i64) -> i64 {
    (b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x)
}

/// Top-left rule for the orientation with positive [`edge`] area (clockwise as the picture
/// is seen): a top edge runs exactly horizontally to the right, a left edge runs upwards.
#[inline]
fn is_top_left(a: Fixed, b: Fixed) -> bool {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    (dy == 0 && dx > 0) || dy < 0
}

fn snap(p: [f64; 2]) -> Option<Fixed> {
    if !(p[0].abs() <= MAX_COORD && p[1].abs() <= MAX_COORD) {
        return None;
    }
    Some(Fixed {
        x: (p[0] * SUB as f64).round() as i64,
        y: (p[1] * SUB as f64).round() as i64,
    })
}

/// Calls `visit(x, y, [w0, w1, w2])` for every pixel of a `width × height` image whose centre
/// `(x + ½, y + ½)` lies inside the triangle `v` (pixel coordinates), with the barycentric
/// weights of that centre. A centre exactly on an edge belongs to the triangle only when the
/// edge is a top or left edge, so a mesh covers each pixel of its interior exactly once.
/// Either orientation is scanned; degenerate (zero-area after snapping to 1/256 px) and
/// far-off (beyond 10⁶ px) triangles visit nothing. Returns +1 for a front face
/// (counter-clockwise as the picture is seen), −1 for a back face, 0 when nothing is drawn.
pub fn scan_triangle(
    v: [[f64; 2]; 3],
    width: u32,
    height: u32,
    mut visit: impl FnMut(u32, u32, [f64; 3]),
) -> i8 {
    let (Some(a), Some(b), Some(c)) = (snap(v[0]), snap(v[1]), snap(v[2])) else {
        return 0;
    };
    let area = edge(a, b, c.x, c.y);
    if area == 0 {
        return 0;
    }
    // Scan in the positive orientation; weights follow the caller's vertex order.
    let (p, q, r, order) = if area > 0 {
        (a, b, c, [0, 1, 2])
    } else {
        (a, c, b, [0, 2, 1])
    };
    let area_abs = area.abs();
    let bias = |s: Fixed, t: Fixed| if is_top_left(s, t) { 0 } else { -1 };
    let (b0, b1, b2) = (bias(q, r), bias(r, p), bias(p, q));
    let min_x = p.x.min(q.x).min(r.x);
    let max_x = p.x.max(q.x).max(r.x);
    let min_y = p.y.min(q.y).min(r.y);
    let max_y = p.y.max(q.y).max(r.y);
    // Pixel i's centre is at i·SUB + SUB/2; keep the centres inside the bounding box.
    let first = |m: i64| -(-(m - SUB / 2)).div_euclid(SUB);
    let last = |m: i64, n: u32| ((m - SUB / 2).div_euclid(SUB)).min(n as i64 - 1);
    let (x0, x1) = (first(min_x).max(0), last(max_x, width));
    let (y0, y1) = (first(min_y).max(0), last(max_y, height));
    if x0 > x1 || y0 > y1 {
        return -area.signum() as i8;
    }
    let inv = 1.0 / area_abs as f64;
    // Stepping one pixel right changes each edge function by −dy·SUB.
    let steps = [-(r.y - q.y) * SUB, -(p.y - r.y) * SUB, -(q.y - p.y) * SUB];
    let biases = [b0, b1, b2];
    let px0 = x0 * SUB + SUB / 2;
    for y in y0..=y1 {
        let py = y * SUB + SUB / 2;
        let e = [
            edge(q, r, px0, py),
            edge(r, p, px0, py),
            edge(p, q, px0, py),
        ];
        // The span of x where every biased edge function is ≥ 0, solved exactly in integers:
        // the same pixels a test at every x would find, without visiting the others.
        let (mut lo, mut hi) = (x0, x1);
        for k in 0..3 {
            let (v, st) = (e[k] + biases[k], steps[k]);
            if st > 0 {
                // v + st·i ≥ 0  ⇔  i ≥ ⌈−v / st⌉
                lo = lo.max(x0 + (-v).div_euclid(st) + ((-v).rem_euclid(st) != 0) as i64);
            } else if st < 0 {
                // v − |st|·i ≥ 0  ⇔  i ≤ ⌊v / |st|⌋
                hi = hi.min(x0 + v.div_euclid(-st));
            } else if v < 0 {
                hi = lo - 1;
            }
        }
        for x in lo..=hi {
            let i = x - x0;
            let w = [
                (e[0] + steps[0] * i) as f64 * inv,
                (e[1] + steps[1] * i) as f64 * inv,
                (e[2] + steps[2] * i) as f64 * inv,
            ];
            let mut out = [0.0; 3];
            for (k, &o) in order.iter().enumerate() {
                out[o] = w[k];
            }
            visit(x as u32, y as u32, out);
        }
    }
    -area.signum() as i8
}

/// The Lambert shade at barycentric weights `b` of a triangle with vertex normals `nv`:
/// `tint · (ambient + (1 − ambient)·max(0, flip·n_z/|n|))`.
pub(crate) fn shade(b: [f64; 3], nv: [[f64; 3]; 3], flip: f64, tint: f64, ambient: f64) -> f64 {
    let mut nn = [0.0; 3];
    for k in 0..3 {
        nn[k] = b[0] * nv[0][k] + b[1] * nv[1][k] + b[2] * nv[2][k];
    }
    let len = (nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]).sqrt();
    let cos = if len > 0.0 { flip * nn[2] / len } else { 0.0 };
    tint * (ambient + (1.0 - ambient) * cos.max(0.0))
}

/// Whether a triangle is drawn with this style, and how: `(flip, tint)`, `(1, 1)` for a
/// front face, `(−1, 0.6)` for a back face drawn from its own side; `None` for a degenerate
/// triangle or a culled back face (decided from the snapped area, so culling agrees with
/// the fill rule).
pub(crate) fn side(style: &MeshStyle, xy: [[f64; 2]; 3]) -> Option<(f64, f64)> {
    let facing = facing(xy);
    if facing == 0 || (style.cull_back_faces && facing < 0) {
        return None;
    }
    Some(if facing < 0 { (-1.0, 0.6) } else { (1.0, 1.0) })
}

/// Checks a mesh before it is drawn: coordinates finite, indices in range.
pub(crate) fn check_mesh(mesh: &ScreenMesh<'_>) -> Result<(), RenderError> {
    let n = mesh.vertices.len();
    if let Some((vertex, p)) = mesh
        .vertices
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
    {
        return Err(RenderError::NonFinite {
            vertex,
            position: *p,
        });
    }
    for (triangle, t) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= n) {
            return Err(RenderError::TriangleIndex {
                triangle,
                index,
                vertices: n,
            });
        }
    }
    Ok(())
}

/// +1 for a front face (counter-clockwise as the picture is seen, i.e. a negative [`edge`]
/// area in y-down pixels), −1 for a back face, 0 when degenerate or far off.
pub(crate) fn facing(xy: [[f64; 2]; 3]) -> i64 {
    match xy.map(snap) {
        [Some(a), Some(b), Some(c)] => -edge(a, b, c.x, c.y).signum(),
        _ => 0,
    }
}

/// Area-weighted vertex normals in the y-up frame `(x, −y_pixel, depth)`, outward for
/// counter-clockwise triangles.
pub(crate) fn vertex_normals(mesh: &ScreenMesh<'_>) -> Vec<[f64; 3]> {
    let up = |i: u32| {
        let v = mesh.vertices[i as usize];
        [v[0], -v[1], v[2]]
    };
    let mut n = vec![[0.0f64; 3]; mesh.vertices.len()];
    for t in mesh.triangles {
        let (a, b, c) = (up(t[0]), up(t[1]), up(t[2]));
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let f = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        for &i in t {
            for k in 0..3 {
                n[i as usize][k] += f[k];
            }
        }
    }
    n
}

impl Layer {
    /// An empty (fully transparent) layer.
    pub fn new(width: u32, height: u32) -> Layer {
        let n = width as usize * height as usize;
        Layer {
            width,
            height,
            color: vec![Rgb::BLACK; n],
            depth: vec![f64::NEG_INFINITY; n],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The colour and depth at a pixel, `None` where nothing was drawn (or outside).
    pub fn get(&self, x: u32, y: u32) -> Option<(Rgb, f64)> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y as usize * self.width as usize + x as usize;
        (self.depth[i] > f64::NEG_INFINITY).then(|| (self.color[i], self.depth[i]))
    }

    /// The bounding box `[x0, y0, x1, y1]` (inclusive) of the drawn pixels, if any.
    pub fn covered_box(&self) -> Option<[u32; 4]> {
        let mut b: Option<[u32; 4]> = None;
        for (i, d) in self.depth.iter().enumerate() {
            if *d > f64::NEG_INFINITY {
                let (x, y) = (
                    (i % self.width as usize) as u32,
                    (i / self.width as usize) as u32,
                );
                b = Some(match b {
                    None => [x, y, x, y],
                    Some([a, c, e, g]) => [a.min(x), c.min(y), e.max(x), g.max(y)],
                });
            }
        }
        b
    }

    /// Draws a mesh with the z-buffer: at every pixel the nearest (largest depth) surface
    /// wins; equal depths keep what was drawn first. The mesh is checked first (indices in
    /// range, coordinates finite) and nothing is drawn when it is invalid.
    pub fn draw_mesh(
        &mut self,
        mesh: &ScreenMesh<'_>,
        style: &MeshStyle,
    ) -> Result<(), RenderError> {
        check_mesh(mesh)?;
        let albedo = style.albedo.0.map(f64::from);
        // `as u8` saturates; shade·albedo ≥ 0, so + ½ rounds (f64::round is a libm call on
        // baseline x86-64).
        let drawn = self.fill_mesh(mesh, style, |_, _, shade| {
            Rgb(albedo.map(|a| (a * shade + 0.5) as u8))
        });
        if let Some(wire) = style.wireframe {
            self.draw_wireframe(&drawn, wire);
        }
        Ok(())
    }

    /// Fills `mesh`'s triangles through the z-buffer, culled and tinted as `style` says
    /// (the mesh is checked by the caller). `paint(triangle, barycentrics, shade)` gives a
    /// pixel's colour, `shade` being the Lambert term with `style.ambient`. Returns the drawn
    /// triangles when `style` asks for a wireframe, else nothing.
    pub(crate) fn fill_mesh(
        &mut self,
        mesh: &ScreenMesh<'_>,
        style: &MeshStyle,
        mut paint: impl FnMut(&[u32; 3], [f64; 3], f64) -> Rgb,
    ) -> Vec<[[f64; 3]; 3]> {
        let normals = vertex_normals(mesh);
        let (w, h) = (self.width, self.height);
        let ambient = style.ambient.clamp(0.0, 1.0);
        let mut drawn = Vec::new();
        for t in mesh.triangles {
            let v = t.map(|i| mesh.vertices[i as usize]);
            let xy = v.map(|p| [p[0], p[1]]);
            // Decided from the snapped area, so culling agrees with the fill rule.
            let Some((flip, tint)) = side(style, xy) else {
                continue;
            };
            let nv = t.map(|i| normals[i as usize]);
            let (color, depth) = (&mut self.color, &mut self.depth);
            scan_triangle(xy, w, h, |x, y, b| {
                let z = b[0] * v[0][2] + b[1] * v[1][2] + b[2] * v[2][2];
                let i = y as usize * w as usize + x as usize;
                if z > depth[i] {
                    depth[i] = z;
                    color[i] = paint(t, b, shade(b, nv, flip, tint, ambient));
                }
            });
            if style.wireframe.is_some() {
                drawn.push(v);
            }
        }
        drawn
    }

    /// Edges of the drawn triangles, where they are on the visible surface (within a small
    /// depth tolerance of the z-buffer).
    fn draw_wireframe(&mut self, triangles: &[[[f64; 3]; 3]], wire: Rgb) {
        let (zmin, zmax) = triangles
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[2]), hi.max(p[2]))
            });
        let tol = 0.01 * (zmax - zmin).max(1e-12);
        for v in triangles {
            for (a, b) in [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])] {
                let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
                for s in 0..=steps {
                    let t = s as f64 / steps as f64;
                    let p = [
                        a[0] + t * (b[0] - a[0]),
                        a[1] + t * (b[1] - a[1]),
                        a[2] + t * (b[2] - a[2]),
                    ];
                    let (x, y) = (p[0].floor(), p[1].floor());
                    if x < 0.0 || y < 0.0 || x >= self.width as f64 || y >= self.height as f64 {
                        continue;
                    }
                    let i = y as usize * self.width as usize + x as usize;
                    if self.depth[i] > f64::NEG_INFINITY && p[2] >= self.depth[i] - tol {
                        self.color[i] = wire;
                    }
                }
            }
        }
    }

    /// Blends the drawn pixels over `dst` (aligned at the top-left corner) with opacity
    /// `opacity` in [0, 1]; transparent pixels leave `dst` as it is.
    pub fn composite_over(&self, dst: &mut Image, opacity: f64) {
        let w = self.width.min(dst.width());
        let h = self.height.min(dst.height());
        for y in 0..h {
            for x in 0..w {
                let i = y as usize * self.width as usize + x as usize;
                if self.depth[i] > f64::NEG_INFINITY {
                    dst.blend(x as i64, y as i64, self.color[i], opacity);
                }
            }
        }
    }
}
