//! The fitter: a model and scheme prepared once, fitted to many landmark sets.

use cafm_camera::WeakPerspective;
use cafm_model::{LandmarkNoise, LandmarkScheme, MorphableModel};

use crate::dispatch::InstructionSet;
use crate::error::{FitError, LandmarkProblem, OptionProblem};
use crate::landmarks::Landmarks;
use crate::loss::Loss;
use crate::model_data::ModelData;
use crate::options::validate_options;
use crate::options::{FitOptions, Method};
use crate::problem::{self, Problem};
use crate::result::{Convergence, FitResult};
use crate::solver::{self, Bufs};
use crate::{dispatch, linalg};

mod batch;
mod robust_batch;
mod starts;
pub use batch::BatchWorkspace;
pub use starts::{START_GAIN, START_TURN_DEGREES, turned_starts};

/// Precomputed fitting state for one model and scheme; cheap to share across threads
/// (`Send + Sync`, immutable during fits).
#[derive(Debug, Clone)]
pub struct Fitter {
    data: ModelData,
    scheme: String,
    options: FitOptions,
    /// The model's own λ, used when the options leave `lambda` unset.
    model_lambda: f64,
    /// `1/σⱼ²` of the scheme's per-landmark noise, multiplying every row's weights.
    noise_weights: Option<Vec<f64>>,
}

/// Reusable scratch memory for [`Fitter::fit_into`]: one per thread makes batch fitting
/// allocation-free after the first fit (except inside `cafm_affine::estimate`).
#[derive(Debug, Clone, Default)]
pub struct FitWorkspace {
    problem: Problem,
    bufs: Bufs,
    /// Row weights times the noise weights.
    weights: Vec<f64>,
    /// The candidate [`Fitter::fit_with_starts_into`] is not keeping.
    pub(super) spare: Option<Box<FitResult>>,
}

impl FitWorkspace {
    /// An empty workspace; it grows to the problem size on first use. Its fits run with
    /// the widest instruction set of this CPU ([`InstructionSet::detect`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// A workspace whose fits run with `isa` (for tests and benches: every set gives the
    /// same bits); `None` if this CPU lacks it.
    pub fn with_instruction_set(isa: InstructionSet) -> Option<Self> {
        let mut ws = Self::new();
        ws.bufs.isa = Some(isa);
        InstructionSet::available().contains(&isa).then_some(ws)
    }

    /// The instruction set this workspace's fits run with.
    pub fn instruction_set(&self) -> InstructionSet {
        self.bufs.isa.unwrap_or_else(InstructionSet::detect)
    }
}

/// Smallest number of present, positively weighted landmarks a fit accepts (the affine
/// camera of Algorithm 1 step (a) needs 4 non-coplanar points).
pub const MIN_LANDMARKS: usize = cafm_affine::MIN_POINTS;

impl Fitter {
    /// Prepares fitting `model` with `scheme` and `options`: extracts the scheme's landmark
    /// basis and precomputes `G₀ = B·diag(σ²)·Bᵀ` (3N × 3N) for the dual shape solve.
    pub fn new(
        model: &MorphableModel,
        scheme: &LandmarkScheme,
        options: FitOptions,
    ) -> Result<Self, FitError> {
        let model_lambda = FitOptions::model_lambda(model);
        validate_options(&options, options.lambda.unwrap_or(model_lambda))?;
        let lb = model.landmark_basis(scheme)?;
        let data = ModelData::new(lb);
        if let Some((component, &sigma)) = data
            .sigma
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            return Err(FitError::Options {
                problem: OptionProblem::ComponentSigma { component, sigma },
            });
        }
        Ok(Self {
            data,
            scheme: scheme.name.clone(),
            options,
            model_lambda,
            noise_weights: None,
        })
    }

    /// The fitter with per-landmark noise σⱼ (a scheme file's `noise`): every fit weighs
    /// landmark j by `wⱼ/σⱼ²`, `wⱼ` the row's own weight, so eq. 8's data term becomes
    /// `Σⱼ (wⱼ/σⱼ²)‖f·Pr·R·Xⱼ(α) + t2d − uⱼ‖²`. Errors: a σ count other than the
    /// scheme's landmark count, or a σ that is not finite and > 0.
    pub fn with_landmark_noise(mut self, noise: &LandmarkNoise) -> Result<Self, FitError> {
        if noise.sigma.len() != self.data.n {
            return Err(FitError::WeightCount {
                expected: self.data.n,
                got: noise.sigma.len(),
            });
        }
        if let Some((index, s)) = noise
            .sigma
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            return Err(FitError::BadLandmark {
                index,
                problem: LandmarkProblem::NoiseSigma { sigma: *s },
            });
        }
        self.noise_weights = Some(noise.weights());
        Ok(self)
    }

    /// The λ a fit with `options` uses: theirs, or the model's own when they leave it unset.
    pub fn lambda(&self, options: &FitOptions) -> f64 {
        options.lambda.unwrap_or(self.model_lambda)
    }

    /// The options given to [`Fitter::new`].
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// Number of landmarks of the scheme (the length [`Landmarks`] must have).
    pub fn landmark_count(&self) -> usize {
        self.data.n
    }

    /// Number of shape components K.
    pub fn component_count(&self) -> usize {
        self.data.k
    }

    pub(crate) fn model_data(&self) -> &ModelData {
        &self.data
    }

    /// A set's weights times the scheme's noise weights (what the fit uses).
    pub(crate) fn effective_weights(&self, landmarks: &Landmarks) -> Vec<f64> {
        match &self.noise_weights {
            Some(nw) => landmarks
                .weights
                .iter()
                .zip(nw)
                .map(|(w, n)| w * n)
                .collect(),
            None => landmarks.weights.clone(),
        }
    }

    /// Fits with the options given to [`Fitter::new`].
    pub fn fit(&self, landmarks: &Landmarks) -> Result<FitResult, FitError> {
        self.fit_with(landmarks, &self.options)
    }

    /// Fits with other options (same model and scheme).
    pub fn fit_with(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
    ) -> Result<FitResult, FitError> {
        let mut ws = FitWorkspace::new();
        let mut out = FitResult::empty();
        self.fit_into(landmarks, options, &mut ws, &mut out)?;
        Ok(out)
    }

    /// Fits into `out`, reusing its vectors and the scratch memory of `workspace`, for
    /// allocation-free batch fitting (one workspace per thread).
    pub fn fit_into(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        workspace: &mut FitWorkspace,
        out: &mut FitResult,
    ) -> Result<(), FitError> {
        self.fit_mode(landmarks, options, workspace, out, None, None, None)
    }

    /// The fit, in `mode` if given; `loo`: a robust loss's leave-one-out fits already made
    /// (see `robust::fit`), else computed there; `start`: `Exact`'s Newton steps from that
    /// camera instead of Algorithm 1's start.
    #[allow(clippy::too_many_arguments, reason = "the fit's parts, each used once")]
    pub(crate) fn fit_mode(
        &self,
        landmarks: &Landmarks,
        options: &FitOptions,
        ws: &mut FitWorkspace,
        out: &mut FitResult,
        mode: Option<problem::Mode>,
        loo: Option<&[crate::robust::Candidate]>,
        start: Option<&WeakPerspective>,
    ) -> Result<(), FitError> {
        let lambda = self.lambda(options);
        validate_options(options, lambda)?;
        self.validate_landmarks(landmarks)?;
        let FitWorkspace {
            problem: p,
            bufs: b,
            weights: noisy,
            spare: _,
        } = ws;
        let weights: &[f64] = match &self.noise_weights {
            Some(nw) => {
                noisy.clear();
                noisy.extend(landmarks.weights.iter().zip(nw).map(|(w, n)| w * n));
                noisy
            }
            None => &landmarks.weights,
        };
        p.setup(&self.data, &landmarks.points, weights, lambda, mode);
        b.resize(p);
        let outcome = match start {
            Some(camera) => solver::newton(
                p,
                b,
                &solver::Outcome {
                    pose: crate::model_data::Pose::from_camera(camera),
                    objective: f64::INFINITY,
                    iterations: 0,
                    converged: false,
                },
                true,
                options.max_refinement_iterations,
                options.relative_tolerance,
                options.gradient_tolerance,
            ),
            None => {
                let a1 = match options.method {
                    Method::Paper => options.iterations,
                    Method::Exact => options.start_iterations,
                };
                let (last, best) = solver::paper(p, b, a1, options.relative_tolerance)?;
                match options.method {
                    Method::Paper => last,
                    Method::Exact => solver::exact_after(p, b, (last, best), a1, options),
                }
            }
        };
        let outcome = if options.method == Method::Exact && !options.loss.is_squared() {
            crate::robust::fit(
                &self.data,
                p,
                b,
                &landmarks.points,
                weights,
                options,
                lambda,
                outcome,
                loo,
                &mut out.alpha,
            )
        } else {
            p.alpha(&self.data, &b.coef, &mut out.alpha);
            outcome
        };
        self.finish(landmarks, weights, options, &outcome, out, b.isa, None)
    }

    /// Fills residuals, RMSE and the objective of `out` from its α and the outcome's camera.
    ///
    /// `isa`: the instruction set of the landmark loop (None: the widest), which gives
    /// the same bits in every set. `basis_alpha`: B·α (3N) when the caller has it (the
    /// lanes compute it for eight rows at once, the same sums), else computed here.
    #[allow(clippy::too_many_arguments, reason = "the fit's parts, each used once")]
    pub(crate) fn finish(
        &self,
        landmarks: &Landmarks,
        weights: &[f64],
        options: &FitOptions,
        o: &solver::Outcome,
        out: &mut FitResult,
        isa: Option<InstructionSet>,
        basis_alpha: Option<&[f64]>,
    ) -> Result<(), FitError> {
        let camera = o.pose.camera();
        out.residuals.clear();
        out.robust_weights.clear();
        let Residuals {
            data,
            sq,
            count,
            robust,
        } = dispatch::widest(
            isa,
            ResidualKernel {
                data: &self.data,
                landmarks,
                weights,
                loss: options.loss,
                camera: &camera,
                basis_alpha,
                out,
            },
        );
        let prior: f64 = out
            .alpha
            .iter()
            .zip(&self.data.sigma)
            .map(|(a, s)| (a / s) * (a / s))
            .sum();
        let lambda = self.lambda(options);
        out.objective = data + lambda * prior;
        out.loss_objective = if options.loss.is_squared() {
            out.objective
        } else {
            robust + lambda * prior
        };
        out.lambda = lambda;
        out.rmse = (sq / count.max(1) as f64).sqrt();
        out.camera = camera;
        out.angles = camera.rotation.to_angles();
        out.iterations = o.iterations;
        out.convergence = match (options.method, o.converged) {
            (Method::Paper, _) => Convergence::FixedIterations,
            (_, true) => Convergence::Converged,
            (_, false) => Convergence::NotConverged,
        };
        out.method = options.method;
        let finite = out.objective.is_finite()
            && out.alpha.iter().all(|a| a.is_finite())
            && camera.scale.is_finite()
            && camera.translation.iter().all(|t| t.is_finite());
        if finite {
            Ok(())
        } else {
            Err(FitError::NotFinite)
        }
    }

    fn validate_landmarks(&self, l: &Landmarks) -> Result<(), FitError> {
        let expected = self.data.n;
        if l.points.len() != expected {
            return Err(FitError::LandmarkCount {
                scheme: self.scheme.clone(),
                expected,
                got: l.points.len(),
            });
        }
        if l.weights.len() != expected {
            return Err(FitError::WeightCount {
                expected,
                got: l.weights.len(),
            });
        }
        let mut usable = 0;
        for (index, (p, &w)) in l.points.iter().zip(&l.weights).enumerate() {
            if !w.is_finite() || w < 0.0 {
                return Err(FitError::BadLandmark {
                    index,
                    problem: LandmarkProblem::Weight { weight: w },
                });
            }
            if let Some(p) = p {
                // One test per coordinate, each with its exit: as one test of both (`&&`),
                // the compiler tests the second coordinate before leaving on the first.
                if !p[0].is_finite() {
                    return Err(bad_coordinates(l, index));
                }
                if !p[1].is_finite() {
                    return Err(bad_coordinates(l, index));
                }
                if w > 0.0 {
                    usable += 1;
                }
            }
        }
        if usable < MIN_LANDMARKS {
            return Err(FitError::TooFewLandmarks {
                got: usable,
                needed: MIN_LANDMARKS,
            });
        }
        Ok(())
    }
}

/// The error of landmark `index`'s point in `l`, built (and its coordinates read) out of
/// the way of [`Fitter::validate_landmarks`]'s loop, which runs for every row.
#[cold]
#[inline(never)]
fn bad_coordinates(l: &Landmarks, index: usize) -> FitError {
    let [x, y] = l
        .points
        .get(index)
        .copied()
        .flatten()
        .unwrap_or([f64::NAN; 2]);
    FitError::BadLandmark {
        index,
        problem: LandmarkProblem::Coordinates { x, y },
    }
}

/// The sums [`Fitter::finish`] needs from the residuals.
struct Residuals {
    data: f64,
    sq: f64,
    count: usize,
    robust: f64,
}

/// [`Fitter::finish`]'s landmark loop (the model's landmarks at α: three K-long dot
/// products each, the bulk of `finish`), for [`dispatch::widest`].
struct ResidualKernel<'a> {
    data: &'a ModelData,
    landmarks: &'a Landmarks,
    weights: &'a [f64],
    loss: Loss,
    camera: &'a WeakPerspective,
    /// B·α, when the caller has it.
    basis_alpha: Option<&'a [f64]>,
    out: &'a mut FitResult,
}

impl dispatch::SingleKernel for ResidualKernel<'_> {
    type Output = Residuals;

    #[inline(always)]
    fn run<S: pulp::Simd>(self, simd: S) -> Residuals {
        let Self {
            data: model,
            landmarks,
            weights,
            loss,
            camera,
            basis_alpha,
            out,
        } = self;
        let k = model.k;
        let mut r = Residuals {
            data: 0.0,
            sq: 0.0,
            count: 0,
            robust: 0.0,
        };
        for (j, (p, &w)) in landmarks.points.iter().zip(weights).enumerate() {
            let Some(u) = p else {
                out.residuals.push(None);
                out.robust_weights.push(None);
                continue;
            };
            let mut x = model.mean[j];
            for (a, xa) in x.iter_mut().enumerate() {
                *xa += match basis_alpha {
                    Some(bx) => bx[3 * j + a],
                    None => linalg::dot_s(
                        simd,
                        &model.basis[(3 * j + a) * k..(3 * j + a + 1) * k],
                        &out.alpha,
                    ),
                };
            }
            let q = camera.project(x);
            let res = [q[0] - u[0], q[1] - u[1]];
            let d2 = res[0] * res[0] + res[1] * res[1];
            r.data += w * d2;
            r.robust += w * loss.rho(d2.sqrt());
            out.robust_weights.push(Some(loss.weight(d2.sqrt())));
            r.sq += d2;
            r.count += 1;
            out.residuals.push(Some(res));
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cafm_camera::{EulerAngles, WeakPerspective};
    use cafm_model::{Landmark, Provenance};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The dual (2n × 2n) and primal (K × K) shape solves are the same mathematics
    /// (Woodbury); forcing each on the same problem must give the same fit.
    #[test]
    fn dual_and_primal_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (nv, k) = (60, 30);
        let mean = (0..nv)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        let basis = (0..nv * 3 * k)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let sigma = (0..k).map(|_| rng.random_range(0.5..0.8)).collect();
        let prov = Provenance {
            description: "unit test".into(),
            path: None,
            sha256: None,
        };
        let model = MorphableModel::new(mean, basis, sigma, vec![], prov).unwrap();
        let scheme = LandmarkScheme {
            name: "t".into(),
            landmarks: (0..12)
                .map(|i| Landmark {
                    name: format!("l{i}"),
                    weights: vec![(5 * i as u32, 1.0)],
                })
                .collect(),
        };
        let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
        let alpha: Vec<f64> = (0..k).map(|_| rng.random_range(-0.2..0.2)).collect();
        let rot = cafm_camera::Rotation::from_angles(EulerAngles {
            pitch: 10.0,
            yaw: -35.0,
            roll: 5.0,
        });
        let cam = WeakPerspective {
            scale: 150.0,
            rotation: rot,
            translation: [200.0, 250.0],
        };
        let pts = model.landmarks(&scheme, &alpha).unwrap();
        let mut lm = Landmarks::new(
            pts.iter()
                .map(|&x| {
                    let p = cam.project(x);
                    Some([
                        p[0] + rng.random_range(-1.0..1.0),
                        p[1] + rng.random_range(-1.0..1.0),
                    ])
                })
                .collect(),
        );
        lm.points[3] = None;
        lm.weights[5] = 2.5;
        for method in [Method::Paper, Method::Exact] {
            let opts = FitOptions {
                method,
                ..FitOptions::default()
            };
            let mut res = Vec::new();
            for mode in [problem::Mode::Dual, problem::Mode::Primal] {
                let mut ws = FitWorkspace::new();
                let mut out = FitResult::empty();
                fitter
                    .fit_mode(&lm, &opts, &mut ws, &mut out, Some(mode), None, None)
                    .unwrap();
                assert_eq!(ws.problem.mode, mode);
                res.push(out);
            }
            let (d, p) = (&res[0], &res[1]);
            assert!((d.objective - p.objective).abs() <= 1e-9 * p.objective);
            let da = d
                .alpha
                .iter()
                .zip(&p.alpha)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(da < 1e-7, "{method:?}: α differs by {da:e}");
            assert!((d.camera.scale - p.camera.scale).abs() < 1e-7 * p.camera.scale);
        }
    }
}
