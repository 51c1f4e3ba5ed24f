//! The per-fit problem: the present landmarks gathered into compact arrays, and the two
//! ways of representing the shape coefficients.
//!
//! Notation (eq. 8 over the n present landmarks): `Xᵢ = mᵢ + Bᵢα`, `sᵢ = √wᵢ`,
//! `Λ = λ·diag(1/σ²)`, `G₀ = B·diag(σ²)·Bᵀ` (3n × 3n, precomputed per fitter), so that
//! `B·Λ⁻¹·Bᵀ = G₀/λ`.
//!
//! - [`Mode::Dual`] (2n ≤ K, e.g. 13 landmarks and 49 components): every shape update of
//!   both methods has the form `α = diag(σ²)·Bᵀ·c` for a 3n-vector c (the stacked
//!   `f·sᵢ·R₁₂ᵀ·yᵢ/λ` of the dual solve), so the state is `c`, with `X = m + G₀·c` and
//!   `λΣ(αⱼ/σⱼ)² = λ·cᵀG₀c = λ·cᵀ(X − m)`; K is touched only once, for the final α.
//! - [`Mode::Primal`] (2n > K, many landmarks): the state is α itself.

// Index-heavy numeric kernels read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::model_data::{ModelData, Pose};

/// How the shape coefficients are represented and the shape block is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Mode {
    /// State `c ∈ R³ⁿ` with `α = diag(σ²)·Bᵀ·c`; 2n × 2n systems.
    #[default]
    Dual,
    /// State α ∈ Rᴷ; K × K systems.
    Primal,
}

/// Per-fit constant data (present landmarks only).
#[derive(Debug, Clone, Default)]
pub(crate) struct Problem {
    pub mode: Mode,
    /// Present landmarks with positive weight.
    pub n: usize,
    /// Components K.
    pub k: usize,
    pub lambda: f64,
    /// Scheme index of each present landmark.
    pub idx: Vec<usize>,
    pub u: Vec<[f64; 2]>,
    pub w: Vec<f64>,
    /// √wᵢ.
    pub sw: Vec<f64>,
    /// Mean positions mᵢ.
    pub m: Vec<[f64; 3]>,
    /// Dual: gathered G₀ (3n × 3n, row-major).
    pub g0: Vec<f64>,
    /// Primal: gathered basis rows (3n × K, row-major).
    pub bp: Vec<f64>,
    /// σ² per component.
    pub sigma2: Vec<f64>,
}

/// Clears and zero-fills to `len` (keeps the allocation).
pub(crate) fn zeroed<T: Clone + Default>(v: &mut Vec<T>, len: usize) {
    v.clear();
    v.resize(len, T::default());
}

/// The landmark count in kernels compiled for a constant one: `N`, or `n` where `N = 0`
/// (any count). The solver compiles its kernels for 13 and 9 landmarks in the dual mode
/// (cafm13 and cat9 with every point present, the usual rows) so that their loop bounds
/// are constants.
#[inline(always)]
pub(crate) fn dim<const N: usize>(n: usize) -> usize {
    if N == 0 { n } else { N }
}

impl Problem {
    /// Gathers the present landmarks (`Some` point and positive weight; validated by the caller).
    pub fn setup(
        &mut self,
        md: &ModelData,
        points: &[Option<[f64; 2]>],
        weights: &[f64],
        lambda: f64,
        mode: Option<Mode>,
    ) {
        self.idx.clear();
        self.u.clear();
        self.w.clear();
        self.sw.clear();
        self.m.clear();
        for (i, (p, &w)) in points.iter().zip(weights).enumerate() {
            if let Some(p) = p
                && w > 0.0
            {
                self.idx.push(i);
                self.u.push(*p);
                self.w.push(w);
                self.sw.push(w.sqrt());
                self.m.push(md.mean[i]);
            }
        }
        let n = self.idx.len();
        self.n = n;
        self.k = md.k;
        self.lambda = lambda;
        self.sigma2.clear();
        self.sigma2.extend_from_slice(&md.sigma2);
        self.mode = mode.unwrap_or(if md.g0.is_some() && 2 * n <= md.k {
            Mode::Dual
        } else {
            Mode::Primal
        });
        if self.mode == Mode::Dual && md.g0.is_none() {
            self.mode = Mode::Primal;
        }
        let n3 = 3 * n;
        match (self.mode, &md.g0) {
            (Mode::Dual, Some(g0)) => {
                let full = 3 * md.n;
                self.g0.clear();
                if n == md.n {
                    // Every landmark present (the usual row): G₀ itself, one copy instead
                    // of 3n² three-element ones.
                    self.g0.extend_from_slice(&g0[..full * full]);
                } else {
                    for &ia in &self.idx {
                        for pa in 0..3 {
                            let row = &g0[(3 * ia + pa) * full..(3 * ia + pa + 1) * full];
                            for &ib in &self.idx {
                                self.g0.extend_from_slice(&row[3 * ib..3 * ib + 3]);
                            }
                        }
                    }
                }
                debug_assert_eq!(self.g0.len(), n3 * n3);
            }
            _ => {
                let k = md.k;
                self.bp.clear();
                for &ia in &self.idx {
                    self.bp
                        .extend_from_slice(&md.basis[3 * ia * k..(3 * ia + 3) * k]);
                }
            }
        }
    }

    /// Length of the coefficient state.
    pub fn coef_len(&self) -> usize {
        match self.mode {
            Mode::Dual => 3 * self.n,
            Mode::Primal => self.k,
        }
    }

    /// Dimension of the shape-block system (2n dual, K primal).
    pub fn sys_len(&self) -> usize {
        match self.mode {
            Mode::Dual => 2 * self.n,
            Mode::Primal => self.k,
        }
    }

    /// Landmark positions `X = m + B·α` of the state `coef`.
    #[inline(always)]
    pub fn shape(&self, coef: &[f64], x: &mut [[f64; 3]]) {
        self.shape_n::<0>(coef, x)
    }

    /// [`Problem::shape`] with `N` landmarks as a constant (`0`: any count; see [`dim`]).
    #[inline(always)]
    pub fn shape_n<const N: usize>(&self, coef: &[f64], x: &mut [[f64; 3]]) {
        let n3 = 3 * dim::<N>(self.n);
        match self.mode {
            Mode::Dual => {
                // Flat views: entry `row` is landmark row / 3, axis row % 3.
                let (x, m) = (
                    &mut x.as_flattened_mut()[..n3],
                    &self.m.as_flattened()[..n3],
                );
                crate::linalg::sym_matvec::<1, 8, false>(&self.g0, n3, &coef[..n3], |_, row, v| {
                    x[row] = m[row] + v;
                });
            }
            Mode::Primal => {
                let k = self.k;
                for (i, xi) in x.iter_mut().enumerate().take(dim::<N>(self.n)) {
                    for (a, xa) in xi.iter_mut().enumerate() {
                        let row = &self.bp[(3 * i + a) * k..(3 * i + a + 1) * k];
                        *xa = self.m[i][a] + crate::linalg::dot(row, coef);
                    }
                }
            }
        }
    }

    /// The regulariser `λ Σ (αⱼ/σⱼ)²` of the state, given its shape `x`.
    ///
    /// `N`: the landmark count as a constant (`0`: any count; see [`dim`]).
    #[inline(always)]
    pub fn prior_n<const N: usize>(&self, coef: &[f64], x: &[[f64; 3]]) -> f64 {
        match self.mode {
            Mode::Dual => {
                let mut s = 0.0;
                for i in 0..dim::<N>(self.n) {
                    for a in 0..3 {
                        s += coef[3 * i + a] * (x[i][a] - self.m[i][a]);
                    }
                }
                self.lambda * s
            }
            Mode::Primal => {
                self.lambda
                    * coef
                        .iter()
                        .zip(&self.sigma2)
                        .map(|(a, s2)| a * a / s2)
                        .sum::<f64>()
            }
        }
    }

    /// The data term `Σ wᵢ‖f·R₁₂·Xᵢ + t − uᵢ‖²`.
    ///
    /// `N`: the landmark count as a constant (`0`: any count; see [`dim`]).
    #[inline(always)]
    pub fn data_n<const N: usize>(&self, pose: &Pose, x: &[[f64; 3]]) -> f64 {
        let r = &pose.r;
        let mut s = 0.0;
        for i in 0..dim::<N>(self.n) {
            let xi = x[i];
            let dx = pose.f * (r[0][0] * xi[0] + r[0][1] * xi[1] + r[0][2] * xi[2]) + pose.t[0]
                - self.u[i][0];
            let dy = pose.f * (r[1][0] * xi[0] + r[1][1] * xi[1] + r[1][2] * xi[2]) + pose.t[1]
                - self.u[i][1];
            s += self.w[i] * (dx * dx + dy * dy);
        }
        s
    }

    /// Eq. 8 at (pose, coef); writes the shape into `x`.
    ///
    /// `N`: the landmark count as a constant (`0`: any count; see [`dim`]).
    #[inline(always)]
    pub fn objective_n<const N: usize>(
        &self,
        pose: &Pose,
        coef: &[f64],
        x: &mut [[f64; 3]],
    ) -> f64 {
        self.shape_n::<N>(coef, x);
        self.data_n::<N>(pose, x) + self.prior_n::<N>(coef, x)
    }

    /// α (length K) from the state.
    pub fn alpha(&self, md: &ModelData, coef: &[f64], alpha: &mut Vec<f64>) {
        alpha.clear();
        match self.mode {
            Mode::Primal => alpha.extend_from_slice(coef),
            Mode::Dual => self.alpha_dual(&md.basis, |j| coef[j], alpha),
        }
    }

    /// The dual branch of [`Problem::alpha`], `α = diag(σ²)·Bᵀ·c`, with entry j of c
    /// given by `coef(j)` (also a lane of the lane kernels' state: the same sums, so the
    /// same bits).
    #[inline(always)]
    pub fn alpha_dual(&self, basis: &[f64], coef: impl Fn(usize) -> f64, alpha: &mut Vec<f64>) {
        alpha.clear();
        let k = self.k;
        alpha.resize(k, 0.0);
        // W entries of α at a time in registers, each summed over the landmark rows
        // in order (not loaded and stored once per row); the last k mod W alike, also
        // in registers. Each landmark's three basis rows are sliced once per pass.
        const W: usize = 16;
        let full = k - k % W;
        for k0 in (0..full).step_by(W) {
            let mut acc = [0.0f64; W];
            for (i, &ia) in self.idx.iter().enumerate() {
                let rows = &basis[3 * ia * k..][..3 * k];
                for a in 0..3 {
                    let c = coef(3 * i + a);
                    let row: &[f64; W] = rows[a * k + k0..][..W].try_into().expect("W columns");
                    for (x, b) in acc.iter_mut().zip(row) {
                        *x += b * c;
                    }
                }
            }
            alpha[k0..k0 + W].copy_from_slice(&acc);
        }
        if full < k {
            let mut acc = [0.0f64; W];
            let acc = &mut acc[..k - full];
            for (i, &ia) in self.idx.iter().enumerate() {
                let rows = &basis[3 * ia * k..][..3 * k];
                for a in 0..3 {
                    let c = coef(3 * i + a);
                    for (x, b) in acc.iter_mut().zip(&rows[a * k + full..(a + 1) * k]) {
                        *x += b * c;
                    }
                }
            }
            alpha[full..].copy_from_slice(acc);
        }
        for (al, s2) in alpha.iter_mut().zip(&self.sigma2) {
            *al *= s2;
        }
    }
}
