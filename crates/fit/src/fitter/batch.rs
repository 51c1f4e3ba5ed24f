//! Many fits at once: [`Fitter::fit_many`] groups the rows by landmark mask and fits each
//! group eight rows at a time, one row per SIMD lane ([`crate::lanes`]), with results
//! bit-identical to [`Fitter::fit_into`] row by row.

use super::{FitWorkspace, Fitter};
use crate::dispatch::InstructionSet;
use crate::error::FitError;
use crate::landmarks::Landmarks;
use crate::lanes::{self, LANES, LaneBufs, LaneProblem, Settings, Tolerances};
use crate::options::validate_options;
use crate::options::{FitOptions, Method};
use crate::problem::{Mode, Problem};
use crate::result::FitResult;

/// Reusable scratch memory of [`Fitter::fit_many_into`] (one per thread), and the
/// instruction set its lane kernels run with.
#[derive(Debug, Clone)]
pub struct BatchWorkspace {
    isa: InstructionSet,
    pub(super) scalar: FitWorkspace,
    problem: Problem,
    lanes: LaneProblem,
    bufs: LaneBufs,
    /// Row indices of the lane-batched rows, sorted by mask.
    order: Vec<usize>,
    /// Each row's mask of present landmarks, `words` u64s per row.
    masks: Vec<u64>,
}

impl Default for BatchWorkspace {
    fn default() -> Self {
        Self::new()
    }
}

impl BatchWorkspace {
    /// A workspace using the widest instruction set of this CPU
    /// ([`InstructionSet::detect`]).
    pub fn new() -> Self {
        Self {
            isa: InstructionSet::detect(),
            scalar: FitWorkspace::new(),
            problem: Problem::default(),
            lanes: LaneProblem::default(),
            bufs: LaneBufs::default(),
            order: Vec::new(),
            masks: Vec::new(),
        }
    }

    /// A workspace forced to `isa` (for tests and benches); `None` if this CPU lacks it.
    pub fn with_instruction_set(isa: InstructionSet) -> Option<Self> {
        Some(Self {
            isa,
            scalar: FitWorkspace::with_instruction_set(isa)?,
            ..Self::new()
        })
    }

    /// The instruction set the lane kernels run with.
    pub fn instruction_set(&self) -> InstructionSet {
        self.isa
    }
}

impl Fitter {
    /// Fits every row with `options`; element i is what [`Fitter::fit_with`] returns for
    /// `rows[i]`, bit for bit, computed eight rows at a time in SIMD lanes (rows with the
    /// same landmark mask share a batch).
    pub fn fit_many(
        &self,
        rows: &[Landmarks],
        options: &FitOptions,
    ) -> Vec<Result<FitResult, FitError>> {
        let mut out = Vec::new();
        self.fit_many_into(rows, options, &mut BatchWorkspace::new(), &mut out);
        out
    }

    /// [`Fitter::fit_many`] into `out` (resized to `rows.len()`; the vectors of its `Ok`
    /// results are reused), with the scratch memory of `workspace`.
    ///
    /// Rows the lanes do not cover (invalid rows, which get their error, and rows with so
    /// many landmarks that the primal K × K solve applies) are fitted one by one. With a
    /// redescending loss (Cauchy, Geman–McClure) the rows' leave-one-out starts run
    /// through the lanes and the rest of each robust fit row by row; Huber fits are row
    /// by row.
    pub fn fit_many_into(
        &self,
        rows: &[Landmarks],
        options: &FitOptions,
        workspace: &mut BatchWorkspace,
        out: &mut Vec<Result<FitResult, FitError>>,
    ) {
        out.truncate(rows.len());
        while out.len() < rows.len() {
            out.push(Ok(FitResult::empty()));
        }
        let take = |slot: &mut Result<FitResult, FitError>| match std::mem::replace(
            slot,
            Err(FitError::NotFinite),
        ) {
            Ok(r) => r,
            Err(_) => FitResult::empty(),
        };
        let lambda = self.lambda(options);
        let ws = workspace;
        // With per-landmark noise weights the solver sees `w·noise` (as `fit_mode` does);
        // validation and the reported residuals use the rows as given.
        let scaled: Vec<Landmarks>;
        let solver_rows: &[Landmarks] = match &self.noise_weights {
            Some(nw) => {
                scaled = rows
                    .iter()
                    .map(|lm| Landmarks {
                        points: lm.points.clone(),
                        weights: lm.weights.iter().zip(nw).map(|(w, n)| w * n).collect(),
                    })
                    .collect();
                &scaled
            }
            None => rows,
        };
        if options.method == Method::Exact
            && options.loss.redescends()
            && validate_options(options, lambda).is_ok()
        {
            self.fit_many_redescending(rows, solver_rows, options, ws, out);
            return;
        }
        let n_all = self.data.n;
        let words = n_all.div_ceil(64).max(1);
        ws.order.clear();
        ws.masks.clear();
        ws.masks.resize(words * rows.len(), 0);
        // Huber (Exact) runs its own reweighting loop: the single-row path (it has no
        // leave-one-out starts to batch). Cauchy and Geman–McClure are
        // `fit_many_redescending`, above.
        let options_ok = validate_options(options, lambda).is_ok()
            && (options.loss.is_squared() || options.method != Method::Exact);
        for (r, lm) in rows.iter().enumerate() {
            let dual = options_ok && self.data.g0.is_some() && self.validate_landmarks(lm).is_ok();
            let mask = &mut ws.masks[r * words..(r + 1) * words];
            let mut n = 0;
            let sw = &solver_rows[r].weights;
            for (i, (p, &w)) in lm.points.iter().zip(sw).enumerate() {
                if p.is_some() && w > 0.0 {
                    mask[i / 64] |= 1 << (i % 64);
                    n += 1;
                }
            }
            if dual && 2 * n <= self.data.k {
                ws.order.push(r);
            } else {
                // Errors and primal-mode rows: the single-row path.
                let mut res = take(&mut out[r]);
                out[r] = self
                    .fit_into(lm, options, &mut ws.scalar, &mut res)
                    .map(|()| res);
            }
        }
        let masks = std::mem::take(&mut ws.masks);
        let key = |r: usize| &masks[r * words..(r + 1) * words];
        ws.order
            .sort_by(|&a, &b| key(a).cmp(key(b)).then(a.cmp(&b)));
        let settings = Settings {
            exact: options.method == Method::Exact,
            iterations: match options.method {
                Method::Paper => options.iterations,
                Method::Exact => options.start_iterations,
            },
            tol: Tolerances {
                max_iter: options.max_refinement_iterations,
                rel_tol: options.relative_tolerance,
                grad_tol: options.gradient_tolerance,
            },
        };
        let order = std::mem::take(&mut ws.order);
        let mut group_rows: Vec<&Landmarks> = Vec::new();
        // Row r's residuals and summary from its outcome, α already in `res`.
        let isa = Some(ws.isa);
        let finish =
            |r: usize, o: &crate::solver::Outcome, res: &mut FitResult, bx: Option<&[f64]>| {
                self.finish(&rows[r], &solver_rows[r].weights, options, o, res, isa, bx)
            };
        let mut bx = Vec::new();
        for group in order.chunk_by(|&a, &b| key(a) == key(b)) {
            let first = &solver_rows[group[0]];
            ws.problem
                .setup(&self.data, &first.points, &first.weights, lambda, None);
            debug_assert_eq!(ws.problem.mode, Mode::Dual);
            if settings.exact {
                // Newton's iteration counts vary: a lane that finishes takes
                // the group's next row.
                group_rows.clear();
                group_rows.extend(group.iter().map(|&r| &solver_rows[r]));
                let mut emit = |i: usize, outcome: Result<_, FitError>, alpha: &[f64]| {
                    let r = group[i];
                    let mut res = take(&mut out[r]);
                    out[r] = outcome.and_then(|o| {
                        res.alpha.clear();
                        res.alpha.extend_from_slice(alpha);
                        finish(r, &o, &mut res, None).map(|()| res)
                    });
                };
                lanes::exact_group(
                    ws.isa,
                    &ws.problem,
                    &self.data.basis,
                    &group_rows,
                    &mut ws.lanes,
                    &mut ws.bufs,
                    settings,
                    &mut emit,
                );
                continue;
            }
            for chunk in group.chunks(LANES) {
                // Short chunks repeat their first row in the idle lanes.
                let lane_rows: [&Landmarks; LANES] = std::array::from_fn(|l| {
                    &solver_rows[chunk[if l < chunk.len() { l } else { 0 }]]
                });
                ws.lanes.setup(&ws.problem, lane_rows);
                let outcomes = lanes::fit_lanes(
                    ws.isa,
                    &ws.problem,
                    &self.data.basis,
                    &ws.lanes,
                    &mut ws.bufs,
                    settings,
                );
                for ((l, &r), outcome) in chunk.iter().enumerate().zip(outcomes) {
                    let mut res = take(&mut out[r]);
                    out[r] = outcome.and_then(|o| {
                        ws.bufs.alpha_lane(l, &mut res.alpha);
                        ws.bufs.basis_alpha_lane(l, &mut bx);
                        finish(r, &o, &mut res, Some(&bx)).map(|()| res)
                    });
                }
            }
        }
        ws.order = order;
        ws.masks = masks;
    }
}
