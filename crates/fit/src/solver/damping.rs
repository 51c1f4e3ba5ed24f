//! `Exact`'s damping: μ by Nielsen's gain-ratio rule with Marquardt's factors, the
//! stopping test on accepted steps, and the constants of the damped 6 × 6 pose step.

/// Damping at which `Exact` gives up on further trials: a step damped by μ·diag is shorter
/// than the undamped one by a factor of about μ, so at 1e16 it is below f64 resolution of
/// the parameters and no trial can change L.
pub(crate) const MAX_DAMPING: f64 = 1e16;
/// Added to each pivot of the 6 × 6 pose system so that a pose column that is identically
/// zero (e.g. a translation row with all weights zero) gives a zero step instead of a 0/0
/// pivot; far below any real curvature, so it changes no other step.
pub(crate) const PIVOT_FLOOR: f64 = 1e-300;
/// Largest ratio of successive relative decreases for which the linear-rate stop applies
/// (a steady, fast linear convergence; slower or erratic progress uses the plain test).
pub(crate) const MAX_RATE: f64 = 0.1;

/// The damping μ of [`newton`](super::exact::newton) and its stopping test on accepted
/// steps; the lanes keep one per lane.
///
/// Nielsen's gain-ratio rule on accepted steps, with Marquardt's factors: at most ÷10 after
/// a step the model predicted well (Nielsen: ÷3), ×10 after a rejection (Nielsen: ×2, ×4,
/// ×8, …). The rows that need damping at all are those whose first Newton steps from
/// Algorithm 1's iterate overshoot (L up 1.5–100×); with Nielsen's gentler factors such a
/// row takes several rejections to find a step and then several over-damped steps to shed
/// μ.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Damping {
    pub mu: f64,
    /// Relative decrease of the previous accepted step (for the linear-rate stop).
    prev_rel: f64,
}

impl Damping {
    pub fn new(mu0: f64) -> Self {
        Self {
            mu: mu0,
            prev_rel: f64::INFINITY,
        }
    }

    /// An accepted step from L = `l` to `lt`, the model having predicted `pred`: updates
    /// μ; true when the fit has converged.
    pub fn accept(&mut self, l: f64, lt: f64, pred: f64, rel_tol: f64) -> bool {
        let rho = if l > pred { (l - lt) / (l - pred) } else { 1.0 };
        let rel = (l - lt) / l;
        self.mu *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(0.1);
        // Near the minimum successive decreases shrink by a steady ratio ρ (Gauss–Newton:
        // linearly; Newton: faster, so this only errs on the safe side), and the whole
        // remaining decrease is about rel·ρ/(1−ρ). Stopping when that is below a third of
        // the tolerance (margin for the rate's drift) saves the step that would only
        // confirm it.
        let rate = rel / self.prev_rel;
        let settled = self.prev_rel.is_finite() && rate <= MAX_RATE;
        if rel <= rel_tol || (settled && 3.0 * rel * rate / (1.0 - rate) <= rel_tol) {
            return true;
        }
        self.prev_rel = rel;
        false
    }

    /// A rejected (or impossible) step: raises μ; false once no trial can change L.
    pub fn reject(&mut self) -> bool {
        self.mu *= 10.0;
        !(self.mu >= MAX_DAMPING || self.mu.is_nan())
    }
}

/// Initial damping of [`newton`](super::exact::newton): its steps are accurate from Algorithm 1's first iterate
/// on (ρ ≈ 1 on the released model), so μ only guards against an indefinite Hessian far
/// from the minimum.
pub(crate) const NEWTON_MU0: f64 = 1e-3;
