//! What one batch carries from kernel to kernel: its settings ([`Settings`],
//! [`Tolerances`]), its scratch ([`LaneBufs`], the lane form of the scalar `Bufs`), and the
//! rows waiting for a lane ([`Start`]).

use crate::model_data::{NC, NP};
use crate::problem::zeroed;
use crate::solver::Outcome;

use super::f8::F8;

/// What a batch fits: the method's settings.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    pub exact: bool,
    pub iterations: usize,
    pub tol: Tolerances,
}

/// Stopping rules of `solver::newton`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tolerances {
    pub max_iter: usize,
    pub rel_tol: f64,
    pub grad_tol: f64,
}

/// One row's start for `solver::newton`: what Algorithm 1 left (the best iterate).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start {
    /// The row's index in the group.
    pub row: usize,
    pub best: Outcome,
}

/// Scratch of one batch, reused across batches (the lane form of `solver::Bufs`).
#[derive(Debug, Clone, Default)]
pub(crate) struct LaneBufs {
    pub x: Vec<[F8; 3]>,
    pub xt: Vec<[F8; 3]>,
    /// Dual coefficient state c (3n) per lane; the result of a fit.
    pub coef: Vec<F8>,
    pub coeft: Vec<F8>,
    pub chol: Vec<F8>,
    pub r: Vec<F8>,
    pub v: Vec<[F8; NP]>,
    pub z: Vec<F8>,
    pub e: Vec<F8>,
    /// One lane's landmark positions, for the scalar affine step.
    pub xs: Vec<[f64; 3]>,
    /// α (K) per lane, from the final coefficients.
    pub alpha: Vec<F8>,
    /// B·α (3N, all the scheme's landmarks) per lane, from `alpha`.
    pub bx: Vec<F8>,
    /// One lane's α.
    pub alpha1: Vec<f64>,
    /// Newton: the curvature vectors cⱼ and G₀·cⱼ ([`NC`] × 3n each).
    pub cn: Vec<F8>,
    pub gcn: Vec<F8>,
    /// The rows waiting for a lane.
    pub queue: Vec<Start>,
    sized: bool,
}

impl LaneBufs {
    /// Sizes the buffers for n landmarks. Every kernel writes what it later reads, so a
    /// batch of the same size as the last one needs no clearing (100 KB per batch).
    pub(super) fn resize(&mut self, n: usize) {
        if self.x.len() == n && self.sized {
            return;
        }
        self.sized = true;
        let (n2, n3) = (2 * n, 3 * n);
        zeroed(&mut self.x, n);
        zeroed(&mut self.xt, n);
        for (v, len) in [
            (&mut self.coef, n3),
            (&mut self.coeft, n3),
            (&mut self.chol, n2 * n2),
            (&mut self.r, n2),
            (&mut self.z, n2),
            (&mut self.e, n3),
            (&mut self.cn, NC * n3),
            (&mut self.gcn, NC * n3),
        ] {
            zeroed(v, len);
        }
        zeroed(&mut self.v, n2);
        zeroed(&mut self.xs, n);
    }

    /// Lane `l` of α (computed by [`fit_lanes`](super::paper::fit_lanes)), into `out`.
    pub fn alpha_lane(&self, l: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.alpha.iter().map(|c| c.0[l]));
    }

    /// Lane `l`'s B·α (see [`basis_alpha`](super::problem::basis_alpha)).
    pub fn basis_alpha_lane(&self, l: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.bx.iter().map(|c| c.0[l]));
    }
}
