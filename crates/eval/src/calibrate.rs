//! Scheme calibration: where on the mesh surface a dataset's annotations sit.

use std::collections::BTreeMap;

use cafm_camera::ImageFrame;
use cafm_fit::FitOptions;
use cafm_model::{LandmarkNoise, LandmarkScheme, MorphableModel};

use rayon::prelude::*;

use crate::lolo::{Engine, EvalOptions, LeftOut, Normaliser, RowEval, Sample, with_threads};
use crate::surface::{Quadratic, combine, dist2, mirror_map, vertex_spacing};
use crate::{EvalError, EvalReport};

/// Default move limit, in vertex spacings (median edge lengths of the mean mesh).
pub const DEFAULT_MAX_MOVE_SPACINGS: f64 = 4.0;

/// Default [`CalibrateOptions::significance`].
pub const DEFAULT_SIGNIFICANCE: f64 = 10.0;

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// Fitting options of the leave-one-out fits; `fit.lambda` (or the model's own λ) is
    /// the λ used when `lambdas` is empty.
    pub fit: FitOptions,
    /// The size training errors are divided by (each row's squared error is weighted by
    /// 1/normaliser², so large images do not dominate).
    pub normaliser: Normaliser,
    /// Mirror pairs (and midline points) move as mirror images: a landmark whose
    /// mirror image on the mean shape is another landmark moves with it; one that is its
    /// own mirror image stays symmetric.
    pub symmetric: bool,
    /// How far (model units, on the mean shape) a point may move from where the input
    /// scheme puts it: a candidate triangle has all three corners within this distance.
    /// `None`: [`DEFAULT_MAX_MOVE_SPACINGS`] vertex spacings.
    pub max_move: Option<f64>,
    /// Estimate per-landmark noise σⱼ from the leave-one-out residuals and weigh the fits
    /// by `1/σⱼ²`; kept only if it lowers the training error.
    pub noise: bool,
    /// Candidate λ values; the one with the lowest training leave-one-out error wins.
    /// Empty: only `fit.lambda`.
    pub lambdas: Vec<f64>,
    /// Most alternation sweeps per λ (each: one leave-one-out pass, then every point moved).
    pub max_sweeps: usize,
    /// A point moves only if its training cost falls by more than this many times what
    /// fitting two free parameters to pure noise removes on average (`cost / rows`). The
    /// leave-one-out error is nearly unchanged when *all* points drift together (the
    /// camera absorbs it), so without this test right points wander along with wrong ones.
    pub significance: f64,
    /// Worker threads (`None`: the current rayon pool).
    pub threads: Option<usize>,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            fit: FitOptions::default(),
            normaliser: Normaliser::Auto,
            symmetric: false,
            max_move: None,
            noise: false,
            lambdas: Vec::new(),
            max_sweeps: 10,
            significance: DEFAULT_SIGNIFICANCE,
            threads: None,
        }
    }
}

/// Per-landmark and overall mean leave-one-out error.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ErrorSummary {
    /// Mean over every evaluated (row, landmark).
    pub mean: f64,
    /// Mean per landmark, in scheme order (serialised as a map).
    #[serde(serialize_with = "ordered_means")]
    pub per_landmark: Vec<(String, f64)>,
}

fn ordered_means<S: serde::Serializer>(v: &[(String, f64)], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, x) in v {
        m.serialize_entry(k, x)?;
    }
    m.end()
}

impl ErrorSummary {
    /// The summary of a report.
    pub fn of(r: &EvalReport) -> Self {
        Self {
            mean: r.mean,
            per_landmark: r
                .per_landmark
                .iter()
                .map(|(n, s)| (n.clone(), s.mean))
                .collect(),
        }
    }
}

/// The outcome of one λ.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LambdaTrial {
    /// λ.
    pub lambda: f64,
    /// Training leave-one-out mean of the input scheme at this λ.
    pub before: f64,
    /// Training leave-one-out mean of the calibrated scheme at this λ.
    pub after: f64,
    /// The mean after each sweep (the first is the input scheme's).
    pub sweeps: Vec<f64>,
}

/// A calibrated scheme and how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The calibrated scheme (same name and landmark order as the input).
    pub scheme: LandmarkScheme,
    /// The estimated per-landmark noise, if `noise` was asked for and helped.
    pub noise: Option<LandmarkNoise>,
    /// The chosen λ.
    pub lambda: f64,
    /// Training error of the input scheme at the base λ (`fit.lambda`).
    pub before: ErrorSummary,
    /// Training error of the calibrated scheme at the chosen λ.
    pub after: ErrorSummary,
    /// Every λ tried.
    pub trials: Vec<LambdaTrial>,
    /// How far each landmark moved on the mean shape (model units).
    pub moved: Vec<f64>,
    /// The move limit used (model units).
    pub max_move: f64,
    /// The mean mesh's median edge length (model units).
    pub vertex_spacing: f64,
    /// Training rows and how many had at least one evaluated landmark.
    pub rows: usize,
    /// Rows with an evaluated landmark.
    pub evaluated_rows: usize,
}

/// One landmark's candidate: corners as weighted vertex lists.
type Corner = Vec<(u32, f64)>;

struct Prepared<'m> {
    model: &'m MorphableModel,
    mirror: Vec<u32>,
    spacing: f64,
    max_move: f64,
    /// Start position of each input landmark on the mean shape.
    origin: Vec<[f64; 3]>,
    /// Landmark mirror partner (`Some(j)` for a midline point), if `symmetric`.
    partner: Vec<Option<usize>>,
    /// Triangles whose corners all lie within `max_move` of each landmark's origin.
    patches: Vec<Vec<[u32; 3]>>,
}

fn prepare<'m>(
    model: &'m MorphableModel,
    scheme: &LandmarkScheme,
    options: &CalibrateOptions,
) -> Result<Prepared<'m>, EvalError> {
    let mean = model.mean();
    let spacing = vertex_spacing(mean, model.triangles());
    let max_move = options
        .max_move
        .unwrap_or(DEFAULT_MAX_MOVE_SPACINGS * spacing);
    if !(max_move.is_finite() && max_move > 0.0) {
        return Err(EvalError::Options {
            message: format!("the move limit must be finite and > 0, got {max_move}"),
        });
    }
    if model.triangles().is_empty() {
        return Err(EvalError::Options {
            message: "the model has no triangles: no surface to move points on".into(),
        });
    }
    if !(options.significance.is_finite() && options.significance >= 0.0) {
        return Err(EvalError::Options {
            message: format!(
                "significance must be finite and ≥ 0, got {}",
                options.significance
            ),
        });
    }
    if options.max_sweeps == 0 {
        return Err(EvalError::Options {
            message: "max_sweeps must be at least 1".into(),
        });
    }
    if let Some(l) = options
        .lambdas
        .iter()
        .find(|l| !(l.is_finite() && **l > 0.0))
    {
        return Err(EvalError::Options {
            message: format!("λ candidates must be finite and > 0, got {l}"),
        });
    }
    let (mirror, _) = if options.symmetric {
        mirror_map(mean)
    } else {
        (Vec::new(), 0.0)
    };
    let origin: Vec<[f64; 3]> = scheme
        .landmarks
        .iter()
        .map(|l| combine(&l.weights, mean))
        .collect();
    let partner = if options.symmetric {
        let near = |p: [f64; 3]| {
            origin
                .iter()
                .enumerate()
                .map(|(i, o)| (i, dist2(o, &p)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, d)| (i, d.sqrt()))
        };
        (0..origin.len())
            .map(|j| {
                let o = origin[j];
                let (i, d) = near([-o[0], o[1], o[2]])?;
                // Partners must be each other's nearest mirror and within the move limit.
                let back = near([-origin[i][0], origin[i][1], origin[i][2]])?;
                (back.0 == j && d <= max_move).then_some(i)
            })
            .collect()
    } else {
        vec![None; origin.len()]
    };
    let m2 = max_move * max_move;
    let patches = origin
        .iter()
        .map(|o| {
            model
                .triangles()
                .iter()
                .filter(|t| t.iter().all(|&v| dist2(&mean[v as usize], o) <= m2))
                .copied()
                .collect()
        })
        .collect();
    Ok(Prepared {
        model,
        mirror,
        spacing,
        max_move,
        origin,
        partner,
        patches,
    })
}

/// What one landmark's update sees: for each training row where it was predicted, the
/// annotation (y-up frame), the row weight 1/normaliser², and the fit without it.
struct Observations<'a> {
    rows: Vec<([f64; 2], f64, &'a LeftOut)>,
}

fn observations<'a>(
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

fn corner_proj(corner: &Corner, proj: &BTreeMap<u32, [f64; 2]>) -> [f64; 2] {
    let mut q = [0.0; 2];
    for &(v, w) in corner {
        let p = proj[&v];
        q[0] += w * p[0];
        q[1] += w * p[1];
    }
    q
}

/// Merges `Σ bᵢ·cornerᵢ` into one weight list (sorted by vertex, zeros dropped, summing
/// to 1).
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
    let mut out: Vec<(u32, f64)> = m.into_iter().filter(|(_, w)| *w > 0.0).collect();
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
enum Role {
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
fn update_group(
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
struct Move {
    defs: Vec<Vec<(u32, f64)>>,
    /// Relative decrease of the group's training cost.
    gain: f64,
    /// Whether the decrease passes the significance test.
    significant: bool,
}

/// The groups of landmarks that move together.
fn groups(prep: &Prepared<'_>, n: usize) -> Vec<Vec<(usize, Role)>> {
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

fn summary_mean(rows: &[(RowEval, Vec<Option<LeftOut>>)]) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for (r, _) in rows {
        for e in r.errors.iter().flatten() {
            s += e;
            n += 1;
        }
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Per-landmark σⱼ = RMS of landmark j's normalised leave-one-out errors, scaled so that
/// the mean of `1/σⱼ²` is 1 (λ keeps its meaning).
fn estimate_noise(rows: &[(RowEval, Vec<Option<LeftOut>>)], n: usize) -> Option<LandmarkNoise> {
    let mut s2 = vec![0.0; n];
    let mut c = vec![0usize; n];
    for (r, _) in rows {
        for (j, e) in r.errors.iter().enumerate() {
            if let Some(e) = e {
                s2[j] += e * e;
                c[j] += 1;
            }
        }
    }
    if c.contains(&0) {
        return None;
    }
    let sigma: Vec<f64> = s2
        .iter()
        .zip(&c)
        .map(|(s, &k)| (s / k as f64).sqrt())
        .collect();
    if sigma.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return None;
    }
    let mean_w = sigma.iter().map(|s| 1.0 / (s * s)).sum::<f64>() / n as f64;
    let scale = mean_w.sqrt();
    Some(LandmarkNoise {
        sigma: sigma.iter().map(|s| s * scale).collect(),
    })
}

struct Run {
    scheme: LandmarkScheme,
    noise: Option<LandmarkNoise>,
    mean: f64,
    sweeps: Vec<f64>,
}

/// Alternation at one λ: leave-one-out pass, move every point, until the training mean
/// stops falling; then (with `noise`) weigh by the estimated noise and alternate again.
fn run_lambda(
    prep: &Prepared<'_>,
    start: &LandmarkScheme,
    start_noise: Option<LandmarkNoise>,
    samples: &[Sample],
    options: &CalibrateOptions,
    lambda: f64,
) -> Result<Run, EvalError> {
    let eval_opts = |noise: Option<LandmarkNoise>| EvalOptions {
        fit: FitOptions {
            lambda: Some(lambda),
            ..options.fit
        },
        normaliser: options.normaliser.clone(),
        noise,
        threads: None,
    };
    let n = start.len();
    let groups = groups(prep, n);
    let mut scheme = start.clone();
    let mut noise = start_noise;
    let mut sweeps = Vec::new();
    let mut best: Option<(LandmarkScheme, Option<LandmarkNoise>, f64)> = None;
    for round in 0..3 {
        let opts = eval_opts(noise.clone());
        let mut stale = 0;
        for _ in 0..options.max_sweeps * groups.len() {
            // One leave-one-out pass of the current scheme: its training error, and the
            // fits every move is computed from.
            let pass = Engine::new(prep.model, &scheme, &opts)?.rows(samples, true);
            let mean = summary_mean(&pass);
            sweeps.push(mean);
            if best.as_ref().is_none_or(|b| mean < b.2 * (1.0 - 1e-9)) {
                best = Some((scheme.clone(), noise.clone(), mean));
                stale = 0;
            } else {
                stale += 1;
                if stale == 3 {
                    break;
                }
            }
            // Greedy: only the group whose move helps most (relatively) moves, then
            // everything is refitted. The leave-one-out error hardly changes when all
            // points drift together (the camera absorbs it), and wrong points spoil the
            // fits that predict right ones; moving one point at a time, wrong ones first,
            // keeps right points where they are.
            let obs: Vec<Observations<'_>> =
                (0..n).map(|j| observations(j, samples, &pass)).collect();
            let moves: Vec<Move> = groups
                .par_iter()
                .map(|g| update_group(prep, &scheme, g, &obs, options.significance))
                .collect();
            let Some((g, m)) = groups
                .iter()
                .zip(moves)
                .filter(|(_, m)| m.significant)
                .max_by(|a, b| a.1.gain.total_cmp(&b.1.gain))
            else {
                break;
            };
            for (&(j, _), w) in g.iter().zip(m.defs) {
                scheme.landmarks[j].weights = w;
            }
        }
        if !options.noise || round == 2 {
            break;
        }
        // The points have settled for this noise: estimate it from the best scheme's
        // residuals and alternate again with it.
        let Some((bs, _, _)) = best.clone() else {
            break;
        };
        let b_pass = Engine::new(prep.model, &bs, &opts)?.rows(samples, false);
        match estimate_noise(&b_pass, n) {
            Some(nz) if Some(&nz) != noise.as_ref() => {
                scheme = bs;
                noise = Some(nz);
            }
            _ => break,
        }
    }
    let (scheme, noise, mean) = best.unwrap_or((start.clone(), None, f64::NAN));
    Ok(Run {
        scheme,
        noise,
        mean,
        sweeps,
    })
}

/// Calibrates `scheme` to the annotations of `samples`: for each landmark, the point on
/// the mean mesh's surface (a triangle and barycentric weights, so a weighted vertex
/// combination) that best predicts the annotations when the landmark is left out.
///
/// Alternates, as FLAME learned its landmark embedding: (1) fit every row without
/// landmark j (eq. 8, the other landmarks with the current scheme), for every j — one
/// leave-one-out pass; (2) move each landmark's point to minimise
/// `Σ_rows |f·Pr·R·X_p(α) + t − u|² / normaliser²` over the triangles within the move
/// limit (for one triangle X_p is linear in the barycentrics, so this is a 2-variable
/// least-squares problem on the triangle, solved exactly); the current definition stays
/// a candidate. Repeat until the training leave-one-out mean stops falling, keeping the
/// best scheme. With `symmetric`, mirror partners share one triangle (mirrored); with
/// `noise`, per-landmark σ from the residuals weigh later fits; over `lambdas`, the λ
/// with the lowest training error wins.
pub fn calibrate(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    samples: &[Sample],
    options: &CalibrateOptions,
) -> Result<Calibration, EvalError> {
    with_threads(options.threads, || {
        calibrate_inner(model, scheme, noise, samples, options)
    })?
}

fn calibrate_inner(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    samples: &[Sample],
    options: &CalibrateOptions,
) -> Result<Calibration, EvalError> {
    let prep = prepare(model, scheme, options)?;
    let base = EvalOptions {
        fit: options.fit,
        normaliser: options.normaliser.clone(),
        noise: noise.cloned(),
        threads: None,
    };
    let before = crate::evaluate_samples(model, scheme, samples, &base)?;
    let lambdas = if options.lambdas.is_empty() {
        vec![options.fit.resolved_lambda(model)]
    } else {
        options.lambdas.clone()
    };
    let mut trials = Vec::new();
    let mut best: Option<(Run, f64)> = None;
    for &lambda in &lambdas {
        let run = run_lambda(&prep, scheme, noise.cloned(), samples, options, lambda)?;
        trials.push(LambdaTrial {
            lambda,
            before: run.sweeps[0],
            after: run.mean,
            sweeps: run.sweeps.clone(),
        });
        if best.as_ref().is_none_or(|(b, _)| run.mean < b.mean) {
            best = Some((run, lambda));
        }
    }
    let Some((run, lambda)) = best else {
        return Err(EvalError::Options {
            message: "no λ to try".into(),
        });
    };
    let after_opts = EvalOptions {
        fit: FitOptions {
            lambda: Some(lambda),
            ..options.fit
        },
        noise: run.noise.clone(),
        ..base.clone()
    };
    let after = crate::evaluate_samples(model, &run.scheme, samples, &after_opts)?;
    let mean = model.mean();
    let moved = run
        .scheme
        .landmarks
        .iter()
        .zip(&prep.origin)
        .map(|(l, o)| dist2(&combine(&l.weights, mean), o).sqrt())
        .collect();
    Ok(Calibration {
        scheme: run.scheme,
        noise: run.noise,
        lambda,
        before: ErrorSummary::of(&before),
        after: ErrorSummary::of(&after),
        trials,
        moved,
        max_move: prep.max_move,
        vertex_spacing: prep.spacing,
        rows: samples.len(),
        evaluated_rows: before.evaluated_rows,
    })
}

/// Scheme file text (JSON, the format of [`LandmarkScheme`]) for `scheme` with optional
/// per-landmark noise and a `calibration` record; one landmark per line, floats in
/// shortest round-trip form, so the file reads back to the same values.
pub fn scheme_json(
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    calibration: Option<&serde_json::Value>,
) -> String {
    let mut s = format!(
        "{{\n  \"name\": {},\n  \"landmarks\": [\n",
        serde_json::Value::from(scheme.name.as_str())
    );
    for (j, l) in scheme.landmarks.iter().enumerate() {
        let body = match l.weights.as_slice() {
            [(v, w)] if *w == 1.0 => format!("\"vertex\": {v}"),
            ws => {
                let pairs: Vec<String> = ws.iter().map(|(v, w)| format!("[{v}, {w:?}]")).collect();
                format!("\"weights\": [{}]", pairs.join(", "))
            }
        };
        let noise = noise.map_or(String::new(), |n| format!(", \"noise\": {:?}", n.sigma[j]));
        s += &format!(
            "    {{ \"name\": {}, {body}{noise} }}{}\n",
            serde_json::Value::from(l.name.as_str()),
            if j + 1 < scheme.len() { "," } else { "" }
        );
    }
    s += "  ]";
    if let Some(c) = calibration {
        let text = serde_json::to_string_pretty(c).unwrap_or_else(|_| "null".into());
        s += &format!(",\n  \"calibration\": {}", text.replace('\n', "\n  "));
    }
    s += "\n}\n";
    s
}

impl Calibration {
    /// The `calibration` record of the output file: training set, its size, the options,
    /// the training leave-one-out error before and after, every λ tried, the moves.
    pub fn record(&self, training: &str, options: &CalibrateOptions) -> serde_json::Value {
        let moved: serde_json::Map<String, serde_json::Value> = self
            .scheme
            .landmarks
            .iter()
            .zip(&self.moved)
            .map(|(l, m)| (l.name.clone(), serde_json::Value::from(*m)))
            .collect();
        serde_json::json!({
            "training_set": training,
            "start_scheme": self.scheme.name,
            "rows": self.rows,
            "evaluated_rows": self.evaluated_rows,
            "options": {
                "method": options.fit.method.name(),
                "lambda": self.lambda,
                "lambdas_tried": self.trials.iter().map(|t| t.lambda).collect::<Vec<_>>(),
                "symmetric": options.symmetric,
                "max_move": self.max_move,
                "vertex_spacing": self.vertex_spacing,
                "noise": options.noise,
                "max_sweeps": options.max_sweeps,
                "significance": options.significance,
                "normaliser": format!("{:?}", options.normaliser),
            },
            "lolo_before": self.before,
            "lolo_after": self.after,
            "trials": self.trials,
            "moved": moved,
        })
    }
}

/// The result of [`cross_validate`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CrossValidation {
    /// Number of folds.
    pub folds: usize,
    /// Held-out error of the input scheme (base λ), pooled over the folds.
    pub before: ErrorSummary,
    /// Held-out error of each fold's calibrated scheme (its λ and noise), pooled.
    pub after: ErrorSummary,
    /// λ chosen in each fold.
    pub lambdas: Vec<f64>,
}

fn pooled(reports: &[EvalReport]) -> ErrorSummary {
    let names = reports
        .first()
        .map(|r| r.landmarks.clone())
        .unwrap_or_default();
    let mut by = vec![(0.0, 0usize); names.len()];
    let (mut s, mut n) = (0.0, 0usize);
    for r in reports {
        for row in &r.per_row {
            for (j, e) in row.errors.iter().enumerate() {
                if let Some(e) = e {
                    by[j].0 += e;
                    by[j].1 += 1;
                    s += e;
                    n += 1;
                }
            }
        }
    }
    ErrorSummary {
        mean: s / n.max(1) as f64,
        per_landmark: names
            .into_iter()
            .zip(by)
            .map(|(name, (s, n))| (name, s / n.max(1) as f64))
            .collect(),
    }
}

/// K-fold cross-validation of [`calibrate`]: row i is held out in fold `i mod K`; each
/// fold calibrates on the other rows and evaluates the held-out rows with the input
/// scheme and with the calibrated one.
pub fn cross_validate(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    samples: &[Sample],
    folds: usize,
    options: &CalibrateOptions,
) -> Result<CrossValidation, EvalError> {
    if folds < 2 || folds > samples.len() {
        return Err(EvalError::Options {
            message: format!(
                "{folds} folds for {} rows: need 2 ≤ folds ≤ rows",
                samples.len()
            ),
        });
    }
    let mut before = Vec::new();
    let mut after = Vec::new();
    let mut lambdas = Vec::new();
    for f in 0..folds {
        let (mut train, mut test) = (Vec::new(), Vec::new());
        for (i, s) in samples.iter().enumerate() {
            if i % folds == f {
                test.push(s.clone());
            } else {
                train.push(s.clone());
            }
        }
        let cal = calibrate(model, scheme, noise, &train, options)?;
        let base = EvalOptions {
            fit: options.fit,
            normaliser: options.normaliser.clone(),
            noise: noise.cloned(),
            threads: options.threads,
        };
        before.push(crate::evaluate_samples(model, scheme, &test, &base)?);
        let opts = EvalOptions {
            fit: FitOptions {
                lambda: Some(cal.lambda),
                ..options.fit
            },
            noise: cal.noise.clone(),
            ..base
        };
        after.push(crate::evaluate_samples(model, &cal.scheme, &test, &opts)?);
        lambdas.push(cal.lambda);
    }
    Ok(CrossValidation {
        folds,
        before: pooled(&before),
        after: pooled(&after),
        lambdas,
    })
}
