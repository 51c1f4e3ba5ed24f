//! One move of the surface search: for a landmark (or a mirror pair), the point on the
//! triangles within reach that best predicts its annotations from the leave-one-out
//! fits, found exactly per triangle as a 2-variable least-squares problem.

use std::collections::BTreeMap;

use cafm_camera::ImageFrame;
use cafm_model::{LandmarkScheme, MorphableModel};

use super::prepare::Prepared;
use crate::lolo::{LeftOut, RowEval, Sample};
use crate::surface::Quadratic;

/// One landmark's candidate: corners as weighted vertex lists.
type Corner = Vec<(u32, f64)>;

/// What one landmark's update sees: for each training row where it was predicted, the
/// annotation (y-up frame), the row weight 1/normaliser², and the fit without it.
pub(super) struct Observations<'a> {
    rows: Vec<([f64; 2], f64, &'a LeftOut)>,
}

pub(super) fn observations<'a>(
    j: usize,
    samples: &[Sample],
    pass: &'a [(RowEval, Vec<Option<LeftOut>>)],
) -> Observations<'a> {
    let mut rows = Vec::new();
    for (s, (r, kept)) in samples.iter().zip(pass) {
        let (Some(fit), Some(norm), Ok(points)) = (&kept[j], r.normaliser_px, &s.points) else {
            continue;
        };
        let Some(u) = points[j] else { continue };
        let u = ImageFrame { height: s.height }.from_pixel(u);
        rows.push((u, 1.0 / (norm * norm), fit));
    }
    Observations { rows }
}

/// Projects weighted vertex combinations for every row of `obs`; vertices are evaluated
/// on `S(α)` (eq. 2) of each row's fit and projected by its camera (eq. 3).
struct Projector<'m> {
    model: &'m MorphableModel,
}

impl Projector<'_> {
    fn vertex(&self, v: u32, alpha: &[f64]) -> [f64; 3] {
        let mut p = self.model.mean()[v as usize];
        for (k, a) in alpha.iter().enumerate() {
            let comp = self.model.component(k);
            for (c, pc) in p.iter_mut().enumerate() {
                *pc += a * comp[3 * v as usize + c];
            }
        }
        p
    }

    /// `proj[row][v]` for every vertex in `vertices`.
    fn table(&self, obs: &Observations<'_>, vertices: &[u32]) -> Vec<BTreeMap<u32, [f64; 2]>> {
        obs.rows
            .iter()
            .map(|(_, _, fit)| {
                vertices
                    .iter()
                    .map(|&v| (v, fit.camera.project(self.vertex(v, &fit.alpha))))
                    .collect()
            })
            .collect()
    }
}

/// A barycentric weight this small is rounding, not a vertex of the point ([`merge`]).
const NEGLIGIBLE_WEIGHT: f64 = 1e-12;

fn corner_proj(corner: &Corner, proj: &BTreeMap<u32, [f64; 2]>) -> [f64; 2] {
    let mut q = [0.0; 2];
    for &(v, w) in corner {
        let p = proj[&v];
        q[0] += w * p[0];
        q[1] += w * p[1];
    }
    q
}

/// Merges `Σ bᵢ·cornerᵢ` into one weight list (sorted by vertex, summing to 1). Weights
/// below [`NEGLIGIBLE_WEIGHT`] are dropped: what rounding leaves on a third vertex when the
/// point sits on an edge, which would otherwise name whichever of the edge's two triangles
/// the search ended in.
fn merge(corners: &[Corner; 3], b: [f64; 3]) -> Vec<(u32, f64)> {
    let mut m: BTreeMap<u32, f64> = BTreeMap::new();
    for (c, &bi) in corners.iter().zip(&b) {
        if bi == 0.0 {
            continue;
        }
        for &(v, w) in c {
            *m.entry(v).or_default() += bi * w;
        }
    }
    let mut out: Vec<(u32, f64)> = m
        .into_iter()
        .filter(|(_, w)| *w > NEGLIGIBLE_WEIGHT)
        .collect();
    // Exact sum 1 up to rounding: put the rounding remainder on the largest weight.
    let sum: f64 = out.iter().map(|x| x.1).sum();
    if let Some(big) = out.iter_mut().max_by(|a, b| a.1.total_cmp(&b.1)) {
        big.1 += 1.0 - sum;
    }
    out
}

/// One landmark's role in a candidate: its observations and how a triangle's corners
/// become its corners.
#[derive(Clone, Copy)]
pub(super) enum Role {
    /// The triangle itself.
    Plain,
    /// The mirror image of the triangle (vertex map applied).
    Mirror,
    /// The average of the triangle and its mirror image (a symmetric midline point).
    Midline,
}

fn corners(t: [u32; 3], role: Role, mirror: &[u32]) -> [Corner; 3] {
    t.map(|v| match role {
        Role::Plain => vec![(v, 1.0)],
        Role::Mirror => vec![(mirror[v as usize], 1.0)],
        Role::Midline => {
            let m = mirror[v as usize];
            if m == v {
                vec![(v, 1.0)]
            } else {
                vec![(v, 0.5), (m, 0.5)]
            }
        }
    })
}

/// The cost `Σ w·|proj(weights) − u|²` of a fixed weight list.
fn fixed_cost(
    weights: &[(u32, f64)],
    obs: &Observations<'_>,
    table: &[BTreeMap<u32, [f64; 2]>],
) -> f64 {
    let corner: Corner = weights.to_vec();
    obs.rows
        .iter()
        .zip(table)
        .map(|((u, w, _), proj)| {
            let q = corner_proj(&corner, proj);
            w * ((q[0] - u[0]).powi(2) + (q[1] - u[1]).powi(2))
        })
        .sum()
}

/// New definitions for the landmarks in `group` (one landmark, or a mirror pair moved
/// together), from the leave-one-out fits of the current scheme.
pub(super) fn update_group(
    prep: &Prepared<'_>,
    scheme: &LandmarkScheme,
    group: &[(usize, Role)],
    obs: &[Observations<'_>],
    significance: f64,
) -> Move {
    let lead = group[0].0;
    let patch = &prep.patches[lead];
    // Every vertex any candidate of any member needs.
    let mut need: Vec<u32> = Vec::new();
    for &(j, role) in group {
        for t in patch {
            for c in corners(*t, role, &prep.mirror) {
                need.extend(c.iter().map(|x| x.0));
            }
        }
        need.extend(scheme.landmarks[j].weights.iter().map(|x| x.0));
    }
    need.sort_unstable();
    need.dedup();
    let projector = Projector { model: prep.model };
    let tables: Vec<_> = group
        .iter()
        .map(|&(j, _)| projector.table(&obs[j], &need))
        .collect();
    // The current definition is a candidate too: a point stays unless a move helps.
    let current: f64 = group
        .iter()
        .zip(&tables)
        .map(|(&(j, _), tab)| fixed_cost(&scheme.landmarks[j].weights, &obs[j], tab))
        .sum();
    let count: usize = group.iter().map(|&(j, _)| obs[j].rows.len()).sum();
    let mut best_cost = current;
    let mut best: Vec<Vec<(u32, f64)>> = group
        .iter()
        .map(|&(j, _)| scheme.landmarks[j].weights.clone())
        .collect();
    for t in patch {
        let mut quad = Quadratic::default();
        let member_corners: Vec<[Corner; 3]> = group
            .iter()
            .map(|&(_, role)| corners(*t, role, &prep.mirror))
            .collect();
        for ((&(j, _), tab), cs) in group.iter().zip(&tables).zip(&member_corners) {
            for ((u, w, _), proj) in obs[j].rows.iter().zip(tab) {
                let q = [
                    corner_proj(&cs[0], proj),
                    corner_proj(&cs[1], proj),
                    corner_proj(&cs[2], proj),
                ];
                quad.add(q, *u, *w);
            }
        }
        let (cost, s, tt) = quad.minimise();
        // Strictly better by more than rounding, so ties keep the current point.
        if cost < best_cost * (1.0 - 1e-12) {
            best_cost = cost;
            let b = [1.0 - s - tt, s, tt];
            best = member_corners.iter().map(|cs| merge(cs, b)).collect();
        }
    }
    let gain = current - best_cost;
    Move {
        defs: best,
        gain: gain / current.max(f64::MIN_POSITIVE),
        significant: gain > significance * current / count.max(1) as f64,
    }
}

/// The best move of one group and whether it is worth making.
pub(super) struct Move {
    /// The new weights of each member.
    pub(super) defs: Vec<Vec<(u32, f64)>>,
    /// Relative decrease of the group's training cost.
    pub(super) gain: f64,
    /// Whether the decrease passes the significance test.
    pub(super) significant: bool,
}

/// The groups of landmarks that move together.
pub(super) fn groups(prep: &Prepared<'_>, n: usize) -> Vec<Vec<(usize, Role)>> {
    let mut out = Vec::new();
    for j in 0..n {
        match prep.partner[j] {
            None => out.push(vec![(j, Role::Plain)]),
            Some(i) if i == j => out.push(vec![(j, Role::Midline)]),
            Some(i) if i > j => out.push(vec![(j, Role::Plain), (i, Role::Mirror)]),
            Some(_) => {}
        }
    }
    out
}
