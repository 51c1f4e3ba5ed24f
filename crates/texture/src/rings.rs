//! The dilation's rings around the charts: fixed by the atlas, made once per layout.

/// The dilation's rings, fixed by the atlas alone (every chart texel has a colour once any
/// texel was seen): ring `r` holds the texels outside the charts that are not in an earlier
/// ring and touch (8-neighbourhood) a chart texel or an earlier ring's texel, each with
/// those neighbours, in row-major order.
#[derive(Debug, Clone, Default)]
pub(crate) struct Rings {
    /// Per ring, the range of `texels` it holds.
    rings: Vec<std::ops::Range<usize>>,
    /// Ring texels, ring after ring.
    texels: Vec<u32>,
    /// `neighbours[starts[k]..starts[k + 1]]` are ring texel `k`'s known neighbours.
    starts: Vec<u32>,
    neighbours: Vec<u32>,
}

/// The 8-neighbourhood, in the order the dilation sums it.
const NEIGHBOURS: [(i64, i64); 8] = [
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (1, -1),
    (-1, 1),
    (1, 1),
];

impl Rings {
    /// `count` rings around the chart texels (`inside(i)`) of a `size × size` texture.
    pub(crate) fn new(size: usize, count: u32, inside: impl Fn(usize) -> bool) -> Rings {
        let mut known: Vec<bool> = (0..size * size).map(inside).collect();
        let mut out = Rings {
            starts: vec![0],
            ..Rings::default()
        };
        for _ in 0..count {
            let first = out.texels.len();
            for y in 0..size {
                for x in 0..size {
                    let i = y * size + x;
                    if known[i] {
                        continue;
                    }
                    let before = out.neighbours.len();
                    for (dx, dy) in NEIGHBOURS {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= size as i64 || ny >= size as i64 {
                            continue;
                        }
                        let j = ny as usize * size + nx as usize;
                        if known[j] {
                            out.neighbours.push(j as u32);
                        }
                    }
                    if out.neighbours.len() > before {
                        out.texels.push(i as u32);
                        out.starts.push(out.neighbours.len() as u32);
                    }
                }
            }
            for &i in &out.texels[first..] {
                known[i as usize] = true;
            }
            out.rings.push(first..out.texels.len());
        }
        out
    }

    /// How many rings.
    pub(crate) fn count(&self) -> usize {
        self.rings.len()
    }

    /// Ring `r`'s texels, each with its known neighbours.
    pub(crate) fn ring(&self, r: usize) -> impl Iterator<Item = (usize, &[u32])> + '_ {
        self.rings[r].clone().map(|k| {
            let range = self.starts[k] as usize..self.starts[k + 1] as usize;
            (self.texels[k] as usize, &self.neighbours[range])
        })
    }
}
