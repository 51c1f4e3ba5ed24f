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
    // Dilation: rings of texels outside the charts take the mean of their chart neighbours
    // (none when no photo saw the head: then nothing inside the charts is known either).
    let mut out_alpha = alpha;
    if any {
        let rings = layout.rings();
        for ring in 0..rings.count() {
            let next: Vec<(usize, [f32; 3])> = rings
                .ring(ring)
                .map(|(i, neighbours)| {
                    let mut sum = [0.0f32; 3];
                    for &j in neighbours {
                        for k in 0..3 {
                            sum[k] += colour[j as usize][k];
                        }
                    }
                    (i, sum.map(|s| s / neighbours.len() as f32))
                })
                .collect();
            for (i, c) in next {
                colour[i] = c;
                out_alpha[i] = DILATED;
                stats.dilated += 1;
            }
        }
    }
    let mut image = RgbaImage::new(size as u32, size as u32, [0; 4])?;
    for (i, px) in image.pixels_mut().iter_mut().enumerate() {
        let c = colour[i].map(|v| (v + 0.5).clamp(0.0, 255.0) as u8);
        *px = [c[0], c[1], c[2], out_alpha[i]];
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
                let i = y * s + x;
                // A texel of weight 0 adds exactly nothing (its colour is finite).
                if w[i] == 0.0 {
                    continue;
                }
                let j = (y / 2) * half + x / 2;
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
        // Where texel x of this level samples the coarser one: the same for every row (and,
        // for y, every column), so computed once per level.
        let taps: Vec<Tap> = (0..*s).map(|x| Tap::new(*cs, x)).collect();
        for (y, ty) in taps.iter().enumerate() {
            for (x, tx) in taps.iter().enumerate() {
                let i = y * *s + x;
                if w[i] >= 1.0 {
                    continue;
                }
                let coarse = sample(*cs, cc, tx, ty);
                for k in 0..3 {
                    c[i][k] = w[i] * c[i][k] + (1.0 - w[i]) * coarse[k];
                }
                w[i] = 1.0;
            }
        }
    }
    levels.swap_remove(0).1
}

/// One axis of a bilinear tap into a square level of side `s`: texel `i` of the finer level
/// reads the coarser one at `(i + ½)/2 − ½` (texel-centre coordinates), clamped.
struct Tap {
    lo: usize,
    hi: usize,
    frac: f32,
}

impl Tap {
    fn new(s: usize, i: usize) -> Tap {
        let m = (s - 1) as f32;
        let t = ((i as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, m);
        let lo = t.floor() as usize;
        Tap {
            lo,
            hi: (lo + 1).min(s - 1),
            frac: t - lo as f32,
        }
    }
}

/// Bilinear sample of a square level at the taps `x`, `y`.
#[inline]
fn sample(s: usize, c: &[[f32; 3]], x: &Tap, y: &Tap) -> [f32; 3] {
    let (fx, fy) = (x.frac, y.frac);
    let mut out = [0.0; 3];
    for k in 0..3 {
        let top = c[y.lo * s + x.lo][k] * (1.0 - fx) + c[y.lo * s + x.hi][k] * fx;
        let bottom = c[y.hi * s + x.lo][k] * (1.0 - fx) + c[y.hi * s + x.hi][k] * fx;
        out[k] = top * (1.0 - fy) + bottom * fy;
    }
    out
}
