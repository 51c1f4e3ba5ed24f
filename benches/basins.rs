//! An independent minimiser of eq. 8, to check that cafm's plain `Exact` fits sit in the
//! lowest basin (issue 28): Levenberg–Marquardt over the full `(ω, log f, t, α)` with an
//! analytic Jacobian, written from the objective alone (none of cafm-fit's solvers, no
//! eliminated α), started from a yaw × pitch × roll grid and from any camera and α given.
//!
//! The objective is `E = Σᵢ wᵢ·|f·R₁₂·(mᵢ + Bᵢα) + t − uᵢ|² + λ·Σⱼ (αⱼ/σⱼ)²` (eq. 8,
//! squared loss), landmarks that are `None` left out. The rotation is updated on the
//! right, `R ← R·exp([ω]×)`, so every rotation is reachable from every start.

// Index-heavy dense kernels read clearer with explicit indices.
#![allow(clippy::needless_range_loop)]

use cafm::camera::{Rotation, WeakPerspective};
use cafm::fit::{FitResult, Landmarks};
use cafm::model::LandmarkBasis;

/// One point of the search: camera and shape coefficients.
#[derive(Debug, Clone)]
pub struct State {
    /// Rotation (row-major; rows 0 and 1 project).
    pub r: [[f64; 3]; 3],
    /// Scale f (> 0).
    pub f: f64,
    /// Translation t.
    pub t: [f64; 2],
    /// Shape coefficients α.
    pub alpha: Vec<f64>,
}

impl State {
    /// The camera and α of a cafm fit.
    pub fn of_fit(fit: &FitResult) -> Self {
        Self {
            r: fit.camera.rotation.rows(),
            f: fit.camera.scale,
            t: fit.camera.translation,
            alpha: fit.alpha.clone(),
        }
    }

    /// The camera as cafm's type (for projecting meshes); None if R is not a rotation.
    pub fn camera(&self) -> Option<WeakPerspective> {
        Some(WeakPerspective {
            scale: self.f,
            rotation: Rotation::from_rows(self.r).ok()?,
            translation: self.t,
        })
    }
}

/// Eq. 8 on one row of landmarks.
#[derive(Debug, Clone)]
pub struct Problem<'a> {
    basis: &'a LandmarkBasis,
    lambda: f64,
    /// (landmark index, point, weight) of the landmarks present with weight > 0.
    obs: Vec<(usize, [f64; 2], f64)>,
}

/// What [`Problem::minimise`] found.
#[derive(Debug, Clone)]
pub struct Minimum {
    /// Where it stopped.
    pub state: State,
    /// E there.
    pub objective: f64,
    /// The Gauss–Newton decrement `gᵀ(JᵀJ)⁻¹g / E` there (0 at a stationary point).
    pub decrement: f64,
    /// LM iterations taken.
    pub iterations: usize,
}

impl<'a> Problem<'a> {
    /// The problem of `landmarks` on `basis` at `lambda`.
    pub fn new(basis: &'a LandmarkBasis, landmarks: &Landmarks, lambda: f64) -> Self {
        let obs = landmarks
            .points
            .iter()
            .zip(&landmarks.weights)
            .enumerate()
            .filter_map(|(i, (p, &w))| p.filter(|_| w > 0.0).map(|p| (i, p, w)))
            .collect();
        Self { basis, lambda, obs }
    }

    fn k(&self) -> usize {
        self.basis.components
    }

    /// Landmark i of the shape `α`.
    fn point(&self, i: usize, alpha: &[f64]) -> [f64; 3] {
        let k = self.k();
        let mut x = self.basis.mean[i];
        for c in 0..3 {
            let row = &self.basis.basis[(3 * i + c) * k..(3 * i + c + 1) * k];
            x[c] += row.iter().zip(alpha).map(|(b, a)| b * a).sum::<f64>();
        }
        x
    }

    /// E at `s`.
    pub fn objective(&self, s: &State) -> f64 {
        let mut e = 0.0;
        for &(i, u, w) in &self.obs {
            let x = self.point(i, &s.alpha);
            for c in 0..2 {
                let d = s.f * dot3(s.r[c], x) + s.t[c] - u[c];
                e += w * d * d;
            }
        }
        e + self.prior(&s.alpha)
    }

    fn prior(&self, alpha: &[f64]) -> f64 {
        let p: f64 = alpha
            .iter()
            .zip(&self.basis.sigma)
            .map(|(a, s)| (a / s) * (a / s))
            .sum();
        self.lambda * p
    }

    /// Residuals (2n data rows scaled by √w, then K prior rows) and their Jacobian
    /// (row-major, 6 + K columns: ω, log f, t, α).
    fn linearise(&self, s: &State, r: &mut Vec<f64>, j: &mut Vec<f64>) {
        let k = self.k();
        let d = 6 + k;
        let rows = 2 * self.obs.len() + k;
        r.clear();
        r.resize(rows, 0.0);
        j.clear();
        j.resize(rows * d, 0.0);
        for (o, &(i, u, w)) in self.obs.iter().enumerate() {
            let sw = w.sqrt();
            let x = self.point(i, &s.alpha);
            for c in 0..2 {
                let row = 2 * o + c;
                let rx = dot3(s.r[c], x);
                r[row] = sw * (s.f * rx + s.t[c] - u[c]);
                let jr = &mut j[row * d..(row + 1) * d];
                // R_c·exp([ω]×)·x ≈ R_c·(x + ω × x), and R_c·(ω × x) = ω·(x × R_c).
                let g = cross(x, s.r[c]);
                for q in 0..3 {
                    jr[q] = sw * s.f * g[q];
                }
                jr[3] = sw * s.f * rx;
                jr[4 + c] = sw;
                for a in 0..k {
                    let mut v = 0.0;
                    for m in 0..3 {
                        v += s.r[c][m] * self.basis.basis[(3 * i + m) * k + a];
                    }
                    jr[6 + a] = sw * s.f * v;
                }
            }
        }
        let base = 2 * self.obs.len();
        let sl = self.lambda.sqrt();
        for a in 0..k {
            let q = sl / self.basis.sigma[a];
            r[base + a] = q * s.alpha[a];
            j[(base + a) * d + 6 + a] = q;
        }
    }

    /// `(JᵀJ, Jᵀr)` at `s`.
    fn normal(&self, s: &State) -> (Vec<f64>, Vec<f64>) {
        let (mut r, mut j) = (Vec::new(), Vec::new());
        self.linearise(s, &mut r, &mut j);
        let d = 6 + self.k();
        let mut h = vec![0.0; d * d];
        let mut g = vec![0.0; d];
        for (row, &ri) in r.iter().enumerate() {
            let jr = &j[row * d..(row + 1) * d];
            for p in 0..d {
                if jr[p] == 0.0 {
                    continue;
                }
                g[p] += jr[p] * ri;
                for q in 0..d {
                    h[p * d + q] += jr[p] * jr[q];
                }
            }
        }
        (h, g)
    }

    /// The Gauss–Newton decrement `gᵀ(JᵀJ)⁻¹g / E` at `s` (g = Jᵀr, half E's gradient).
    pub fn decrement(&self, s: &State) -> f64 {
        let (h, g) = self.normal(s);
        let mut x = g.clone();
        if !cholesky_solve(&h, &mut x) {
            return f64::INFINITY;
        }
        let dec: f64 = g.iter().zip(&x).map(|(a, b)| a * b).sum();
        dec / self.objective(s).max(f64::MIN_POSITIVE)
    }

    /// `s` moved by `delta` (ω, log f, t, α).
    fn step(s: &State, delta: &[f64]) -> State {
        let e = expm(&[delta[0], delta[1], delta[2]]);
        let mut r = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                r[a][b] = (0..3).map(|m| s.r[a][m] * e[m][b]).sum();
            }
        }
        State {
            r,
            f: s.f * delta[3].exp(),
            t: [s.t[0] + delta[4], s.t[1] + delta[5]],
            alpha: s
                .alpha
                .iter()
                .zip(&delta[6..])
                .map(|(a, d)| a + d)
                .collect(),
        }
    }

    /// Levenberg–Marquardt from `start` until a step lowers E by less than 1e-15 relative
    /// and the decrement is below 1e-20 (or 2000 iterations, or the damping saturates).
    pub fn minimise(&self, start: State) -> Minimum {
        let d = 6 + self.k();
        let mut s = start;
        let mut e = self.objective(&s);
        let mut mu = 1e-3;
        let mut iterations = 0;
        let (mut h, mut g) = self.normal(&s);
        while iterations < 2000 && mu < 1e16 {
            iterations += 1;
            let mut a = h.clone();
            for q in 0..d {
                a[q * d + q] += mu * h[q * d + q].max(1e-12);
            }
            let mut delta: Vec<f64> = g.iter().map(|v| -v).collect();
            if !cholesky_solve(&a, &mut delta) {
                mu *= 10.0;
                continue;
            }
            let next = Self::step(&s, &delta);
            let en = self.objective(&next);
            if en < e {
                let rel = (e - en) / e;
                s = next;
                e = en;
                mu = (mu / 5.0).max(1e-12);
                (h, g) = self.normal(&s);
                if rel < 1e-15 && self.decrement(&s) < 1e-20 {
                    break;
                }
            } else {
                mu *= 10.0;
            }
        }
        Minimum {
            decrement: self.decrement(&s),
            state: s,
            objective: e,
            iterations,
        }
    }

    /// A start with α = 0 and the rotation `rz(roll)·rx(pitch)·ry(yaw)` (degrees), f and t
    /// by linear least squares of the mean landmarks' projection onto the points.
    pub fn grid_start(&self, yaw: f64, pitch: f64, roll: f64) -> State {
        let r = mul(
            rot(2, roll.to_radians()),
            mul(rot(0, pitch.to_radians()), rot(1, yaw.to_radians())),
        );
        // u ≈ f·p + t: normal equations of (f, tx, ty).
        let mut m = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        for &(i, u, w) in &self.obs {
            let x = self.basis.mean[i];
            for c in 0..2 {
                let row = [
                    dot3(r[c], x),
                    f64::from(u8::from(c == 0)),
                    f64::from(u8::from(c == 1)),
                ];
                for p in 0..3 {
                    b[p] += w * row[p] * u[c];
                    for q in 0..3 {
                        m[p][q] += w * row[p] * row[q];
                    }
                }
            }
        }
        let flat: Vec<f64> = m.iter().flatten().copied().collect();
        let mut x = b.to_vec();
        let (f, t) = if cholesky_solve(&flat, &mut x) && x[0].abs() > 0.0 {
            (x[0].abs(), [x[1], x[2]])
        } else {
            (1.0, [0.0, 0.0])
        };
        State {
            r,
            f,
            t,
            alpha: vec![0.0; self.k()],
        }
    }
}

/// The grid of [`Problem::grid_start`] angles the checks use: yaw −60…60° by 30°, pitch
/// −30, 0, 30°, roll −90, 0, 90° (45 starts).
pub fn grid() -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for yaw in [-60.0, -30.0, 0.0, 30.0, 60.0] {
        for pitch in [-30.0, 0.0, 30.0] {
            for roll in [-90.0, 0.0, 90.0] {
                out.push([yaw, pitch, roll]);
            }
        }
    }
    out
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|m| a[i][m] * b[m][j]).sum();
        }
    }
    c
}

/// The rotation by `angle` about axis `axis` (0 = x, 1 = y, 2 = z).
fn rot(axis: usize, angle: f64) -> [[f64; 3]; 3] {
    let (s, c) = angle.sin_cos();
    let (p, q) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut r = [[0.0; 3]; 3];
    r[axis][axis] = 1.0;
    r[p][p] = c;
    r[q][q] = c;
    r[p][q] = -s;
    r[q][p] = s;
    r
}

/// `exp([ω]×)` by Rodrigues' formula.
fn expm(w: &[f64; 3]) -> [[f64; 3]; 3] {
    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let (a, b) = if th < 1e-8 {
        (1.0 - th * th / 6.0, 0.5 - th * th / 24.0)
    } else {
        (th.sin() / th, (1.0 - th.cos()) / (th * th))
    };
    let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    let k2 = mul(k, k);
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = f64::from(u8::from(i == j)) + a * k[i][j] + b * k2[i][j];
        }
    }
    r
}

/// Solves `A·x = b` in place for a symmetric positive definite `A` (row-major, n × n);
/// false when the Cholesky factorisation breaks down.
fn cholesky_solve(a: &[f64], x: &mut [f64]) -> bool {
    let n = x.len();
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for m in 0..j {
                s -= l[i * n + m] * l[j * n + m];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return false;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    for i in 0..n {
        let s = x[i] - (0..i).map(|m| l[i * n + m] * x[m]).sum::<f64>();
        x[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let s = x[i] - (i + 1..n).map(|m| l[m * n + i] * x[m]).sum::<f64>();
        x[i] = s / l[i * n + i];
    }
    true
}

/// How one row's `Exact` fit compares with the multi-start minimum.
#[derive(Debug, Clone)]
pub struct Check {
    /// E of cafm's `Exact` fit, recomputed here.
    pub exact: f64,
    /// `FitResult::objective` as cafm reported it.
    pub reported: f64,
    /// The lowest E over every start's minimum.
    pub lowest: f64,
    /// Its state.
    pub best: State,
    /// `(exact − lowest) / lowest`.
    pub gap: f64,
    /// The decrement at cafm's fit.
    pub decrement: f64,
    /// How many starts ended more than 1e-9 relative below cafm's fit.
    pub below: usize,
}

/// Minimises `problem` from each of `starts` and from the grid ([`grid`]), and compares
/// the lowest minimum with `exact` (cafm's fit of the same problem).
pub fn check(
    problem: &Problem,
    exact: &FitResult,
    starts: Vec<State>,
    angles: &[[f64; 3]],
) -> Check {
    let ours = State::of_fit(exact);
    let e = problem.objective(&ours);
    let mut all = starts;
    all.extend(angles.iter().map(|a| problem.grid_start(a[0], a[1], a[2])));
    let mut best: Option<Minimum> = None;
    let mut below = 0;
    for s in all {
        let m = problem.minimise(s);
        if m.objective < e * (1.0 - 1e-9) {
            below += 1;
        }
        if best.as_ref().is_none_or(|b| m.objective < b.objective) {
            best = Some(m);
        }
    }
    let best = best.unwrap_or_else(|| problem.minimise(ours.clone()));
    Check {
        exact: e,
        reported: exact.objective,
        lowest: best.objective,
        gap: (e - best.objective) / best.objective,
        decrement: problem.decrement(&ours),
        best: best.state,
        below,
    }
}
