//! Algorithm 1 as published (`Method::Paper`, and `Exact`'s start): from α = 0, the
//! affine camera of the current shape (step (a)) and the ridge shape for that camera
//! (step (b)), a fixed number of times.

use crate::model_data::Pose;
use crate::problem::{Mode, Problem};

use super::outcome::Outcome;
use super::shape::{Bufs, shape_step};

/// Algorithm 1 from α = 0. Returns the last iterate (coefficients in `b.coef`) and the
/// best-objective iterate (coefficients in `b.coefb`).
///
/// A failure in a later iteration (the affine camera of a degenerate configuration, a
/// non-finite objective) ends the loop without losing what came before: the last iterate
/// is then the last good one, and the best is the best finite one. Only when the very first
/// iteration fails is the fit an error.
pub(crate) fn paper(
    p: &Problem,
    b: &mut Bufs,
    iterations: usize,
    rel_tol: f64,
) -> Result<(Outcome, Outcome), crate::error::FitError> {
    struct K<'a>(&'a Problem, &'a mut Bufs, usize, f64);
    impl crate::dispatch::SingleKernel for K<'_> {
        type Output = Result<(Outcome, Outcome), crate::error::FitError>;
        #[inline(always)]
        fn run<S: pulp::Simd>(self, simd: S) -> Self::Output {
            // The usual rows (cafm13, cat9) compiled with their landmark count as a constant
            // (same bits).
            match (self.0.n, self.0.mode) {
                (13, Mode::Dual) => paper_kernel::<13, S>(simd, self.0, self.1, self.2, self.3),
                (9, Mode::Dual) => paper_kernel::<9, S>(simd, self.0, self.1, self.2, self.3),
                _ => paper_kernel::<0, S>(simd, self.0, self.1, self.2, self.3),
            }
        }
    }
    crate::dispatch::widest(b.isa, K(p, b, iterations, rel_tol))
}

/// [`paper`]'s body, compiled into the dispatched copy.
#[inline(always)]
fn paper_kernel<const N: usize, S: pulp::Simd>(
    simd: S,
    p: &Problem,
    b: &mut Bufs,
    iterations: usize,
    rel_tol: f64,
) -> Result<(Outcome, Outcome), crate::error::FitError> {
    b.coef.fill(0.0);
    b.x.copy_from_slice(&p.m);
    let mut best: Option<Outcome> = None;
    let mut last: Option<Outcome> = None;
    let mut prev = f64::INFINITY;
    for it in 1..=iterations {
        // (a) affine camera from the current 3D landmarks, decomposed into f, R, t.
        let cam = match cafm_affine::estimate(&b.x, &p.u, Some(&p.w))
            .and_then(|a| a.to_weak_perspective())
        {
            Ok(cam) => cam,
            Err(e) if last.is_none() => return Err(e.into()),
            // b.coef still holds the last good iterate's coefficients.
            Err(_) => break,
        };
        let pose = Pose::from_camera(&cam);
        // (b) shape with that camera, kept aside so a non-finite step can be undone.
        b.coeft.copy_from_slice(&b.coef);
        shape_step::<N, S>(simd, p, b, &pose);
        let mut x = std::mem::take(&mut b.x);
        let l = p.objective_n::<N>(&pose, &b.coef, &mut x);
        b.x = x;
        if !l.is_finite() {
            b.coef.copy_from_slice(&b.coeft);
            match last {
                None => return Err(crate::error::FitError::NotFinite),
                Some(_) => break,
            }
        }
        let out = Outcome {
            pose,
            objective: l,
            iterations: it,
            converged: (prev - l).abs() <= rel_tol * l,
        };
        prev = l;
        if best.is_none_or(|bo| l < bo.objective) {
            best = Some(out);
            b.coefb.copy_from_slice(&b.coef);
        }
        last = Some(out);
    }
    match (last, best) {
        (Some(l), Some(bst)) => Ok((l, bst)),
        // Only reachable with iterations = 0, which validation rejects.
        _ => Err(crate::error::FitError::NotFinite),
    }
}
