//! Filling what no photo saw: the mirror texel, then pull-push, then chart dilation.

use cafm_render::RgbaImage;

use crate::error::TextureError;
use crate::layout::Layout;
use crate::mirror::NO_MIRROR;

/// Alpha of a texel seen in a photo.
pub const SEEN: u8 = 255;
/// Alpha of a texel given its mirror texel's seen colour.
pub const MIRRORED: u8 = 192;
/// Alpha of a chart texel filled by pull-push.
pub const FILLED: u8 = 128;
/// Alpha of a texel of the dilated margin around a chart.
pub const DILATED: u8 = 64;
/// Alpha of a texel with no information.
pub const EMPTY: u8 = 0;

/// Where the colours of a finished texture came from, in texels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TextureStats {
    /// Seen in a photo (alpha [`SEEN`](crate::SEEN)).
    pub seen: usize,
    /// Taken from the mirror texel ([`MIRRORED`](crate::MIRRORED)).
    pub mirrored: usize,
    /// Pull-push inside a chart ([`FILLED`](crate::FILLED)).
    pub filled: usize,
    /// The dilated margin ([`DILATED`](crate::DILATED)).
    pub dilated: usize,
    /// Inside the charts in all (seen + mirrored + filled).
    pub inside: usize,
}

/// A finished texture.
#[derive(Debug, Clone)]
pub struct Texture {
    /// RGBA texels, alpha as in the crate docs.
    pub image: RgbaImage,
    /// Where its colours came from.
    pub stats: TextureStats,
}

/// The colour of a head no photo saw.
const NEUTRAL: [f32; 3] = [128.0; 3];

/// The texture from the blended colour of each seen texel (`seen(i)`).
pub(crate) fn fill(
    layout: &Layout,
    seen: impl Fn(usize) -> Option<[f32; 3]>,
) -> Result<Texture, TextureError> {
    let size = layout.size() as usize;
    let n = size * size;
    let texels = layout.texels();
    let mirror = layout.mirror();
    let mut colour = vec![[0.0f32; 3]; n];
    let mut alpha = vec![EMPTY; n];
    let mut stats = TextureStats::default();
    for i in 0..n {
        if !texels.inside(i) {
            continue;
        }
        stats.inside += 1;
        if let Some(c) = seen(i) {
            colour[i] = c;
            alpha[i] = SEEN;
            stats.seen += 1;
        }
    }
    for i in 0..n {
        if texels.inside(i) && alpha[i] == EMPTY {
            let m = mirror[i];
            if m != NO_MIRROR && alpha[m as usize] == SEEN {
                colour[i] = colour[m as usize];
                alpha[i] = MIRRORED;
                stats.mirrored += 1;
            }
        }
    }
    let known: Vec<bool> = alpha.iter().map(|&a| a != EMPTY).collect();
    let any = known.iter().any(|&k| k);
    let smooth = if any {
        pull_push(size, &colour, &known)
    } else {
        vec![NEUTRAL; n]
    };
    for i in 0..n {
        if !known[i] {
            colour[i] = smooth[i];
            if any && texels.inside(i) {
                alpha[i] = FILLED;
                stats.filled += 1;
            }
        }
    }
    // Dilation: rings of texels outside the charts take the mean of their chart neighbours.
    let mut ring_alpha = alpha.clone();
    for _ in 0..layout.dilation() {
        let mut next = Vec::new();
        for y in 0..size {
            for x in 0..size {
                let i = y * size + x;
                if texels.inside(i) || ring_alpha[i] != EMPTY {
                    continue;
                }
                let (mut sum, mut count) = ([0.0f32; 3], 0);
                for (dx, dy) in [
                    (-1i64, 0i64),
                    (1, 0),
                    (0, -1),
                    (0, 1),
                    (-1, -1),
                    (1, -1),
                    (-1, 1),
                    (1, 1),
                ] {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= size as i64 || ny >= size as i64 {
                        continue;
                    }
                    let j = ny as usize * size + nx as usize;
                    if ring_alpha[j] != EMPTY {
                        for k in 0..3 {
                            sum[k] += colour[j][k];
                        }
                        count += 1;
                    }
                }
                if count > 0 {
                    next.push((i, sum.map(|s| s / count as f32)));
                }
            }
        }
        for (i, c) in next {
            colour[i] = c;
            ring_alpha[i] = DILATED;
            stats.dilated += 1;
        }
    }
    let mut image = RgbaImage::new(size as u32, size as u32, [0; 4])?;
    for (i, px) in image.pixels_mut().iter_mut().enumerate() {
        let c = colour[i].map(|v| (v + 0.5).clamp(0.0, 255.0) as u8);
        *px = [c[0], c[1], c[2], ring_alpha[i]];
    }
    Ok(Texture { image, stats })
}

/// Pull-push (Gortler et al. 1996, "The Lumigraph", §3.3.1): a pyramid of weighted means,
/// each level half the size, weights capped at 1; pushed back up, each texel keeps its own
/// colour in proportion to its weight and takes the rest from the coarser level, sampled
/// bilinearly. Returns a colour for every texel.
fn pull_push(size: usize, colour: &[[f32; 3]], known: &[bool]) -> Vec<[f32; 3]> {
    let mut levels: Vec<(usize, Vec<[f32; 3]>, Vec<f32>)> = vec![(
        size,
        colour.to_vec(),
        known.iter().map(|&k| if k { 1.0 } else { 0.0 }).collect(),
    )];
    while levels.last().map_or(0, |l| l.0) > 1 {
        let (s, c, w) = levels.last().expect("a level");
        let half = s.div_ceil(2);
        let mut nc = vec![[0.0f32; 3]; half * half];
        let mut nw = vec![0.0f32; half * half];
        for y in 0..*s {
            for x in 0..*s {
                let (i, j) = (y * s + x, (y / 2) * half + x / 2);
                for k in 0..3 {
                    nc[j][k] += w[i] * c[i][k];
                }
                nw[j] += w[i];
            }
        }
        for j in 0..half * half {
            if nw[j] > 0.0 {
                nc[j] = nc[j].map(|v| v / nw[j]);
            }
            nw[j] = nw[j].min(1.0);
        }
        levels.push((half, nc, nw));
    }
    // Push: from the coarsest level down.
    for l in (0..levels.len() - 1).rev() {
        let (upper, lower) = levels.split_at_mut(l + 1);
        let (s, c, w) = &mut upper[l];
        let (cs, cc, _) = &lower[0];
        for y in 0..*s {
            for x in 0..*s {
                let i = y * *s + x;
                if w[i] >= 1.0 {
                    continue;
                }
                let coarse = sample(
                    *cs,
                    cc,
                    (x as f32 + 0.5) / 2.0 - 0.5,
                    (y as f32 + 0.5) / 2.0 - 0.5,
                );
                for k in 0..3 {
                    c[i][k] = w[i] * c[i][k] + (1.0 - w[i]) * coarse[k];
                }
                w[i] = 1.0;
            }
        }
    }
    levels.swap_remove(0).1
}

/// Bilinear sample of a square level at texel-centre coordinates, clamped.
fn sample(s: usize, c: &[[f32; 3]], x: f32, y: f32) -> [f32; 3] {
    let m = (s - 1) as f32;
    let (x, y) = (x.clamp(0.0, m), y.clamp(0.0, m));
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(s - 1), (y0 + 1).min(s - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let mut out = [0.0; 3];
    for k in 0..3 {
        let top = c[y0 * s + x0][k] * (1.0 - fx) + c[y0 * s + x1][k] * fx;
        let bottom = c[y1 * s + x0][k] * (1.0 - fx) + c[y1 * s + x1][k] * fx;
        out[k] = top * (1.0 - fy) + bottom * fy;
    }
    out
}
