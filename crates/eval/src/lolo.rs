//! Leave-one-landmark-out evaluation: fit all points of a row but one, predict the one
//! left out, divide the distance by a size of the face.

use std::path::PathBuf;

use cafm_camera::{ImageFrame, WeakPerspective};
use cafm_dataset::{DatasetError, InputRow};
use cafm_fit::{FitOptions, FitResult, FitWorkspace, Fitter, Landmarks};
use cafm_model::{LandmarkBasis, LandmarkNoise, LandmarkScheme, MorphableModel};
use rayon::prelude::*;
use serde::ser::{SerializeMap, Serializer};

use crate::EvalError;

/// Rows fitted per parallel batch while streaming an input.
const CHUNK_ROWS: usize = 1024;

/// The size of the face each error is divided by.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Normaliser {
    /// The inter-ocular distance (`left_eye`–`right_eye`) when the scheme has both, else
    /// [`Normaliser::BoundingBox`].
    #[default]
    Auto,
    /// The distance between the annotations of two named landmarks.
    Pair(String, String),
    /// The diagonal of the bounding box of the row's annotated landmarks.
    BoundingBox,
}

/// A [`Normaliser`] resolved against a scheme.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Resolved {
    Pair(usize, usize),
    BoundingBox,
}

impl Normaliser {
    /// Parses `--normalise`: `A,B` (two landmark names), `bbox`, or `auto`.
    pub fn parse(text: &str) -> Result<Self, EvalError> {
        let t = text.trim();
        match t {
            "auto" => return Ok(Self::Auto),
            "bbox" => return Ok(Self::BoundingBox),
            _ => {}
        }
        match t.split(',').map(str::trim).collect::<Vec<_>>()[..] {
            [a, b] if !a.is_empty() && !b.is_empty() && a != b => {
                Ok(Self::Pair(a.to_string(), b.to_string()))
            }
            _ => Err(EvalError::Options {
                message: format!(
                    "--normalise {text:?}: expected two different landmark names `A,B`, `bbox` or `auto`"
                ),
            }),
        }
    }

    pub(crate) fn resolve(&self, scheme: &LandmarkScheme) -> Result<Resolved, EvalError> {
        let find = |name: &str| {
            scheme.position(name).ok_or_else(|| {
                let names: Vec<&str> = scheme.landmarks.iter().map(|l| l.name.as_str()).collect();
                EvalError::Normaliser {
                    scheme: scheme.name.clone(),
                    message: format!(
                        "no landmark named {name:?} (its landmarks: {})",
                        names.join(", ")
                    ),
                }
            })
        };
        match self {
            Self::Auto => match (scheme.position("left_eye"), scheme.position("right_eye")) {
                (Some(a), Some(b)) => Ok(Resolved::Pair(a, b)),
                _ => Ok(Resolved::BoundingBox),
            },
            Self::Pair(a, b) => Ok(Resolved::Pair(find(a)?, find(b)?)),
            Self::BoundingBox => Ok(Resolved::BoundingBox),
        }
    }
}

impl Resolved {
    pub(crate) fn describe(&self, scheme: &LandmarkScheme) -> String {
        match *self {
            Self::Pair(a, b) => format!(
                "distance {}–{}",
                scheme.landmarks[a].name, scheme.landmarks[b].name
            ),
            Self::BoundingBox => "bounding-box diagonal of the annotated landmarks".to_string(),
        }
    }

    /// The normaliser of one row, in pixels, or why there is none.
    fn of(&self, points: &[Option<[f64; 2]>], scheme: &LandmarkScheme) -> Result<f64, String> {
        let d = match *self {
            Self::Pair(a, b) => match (points[a], points[b]) {
                (Some(p), Some(q)) => (p[0] - q[0]).hypot(p[1] - q[1]),
                _ => {
                    return Err(format!(
                        "normaliser landmark {} missing",
                        if points[a].is_none() {
                            &scheme.landmarks[a].name
                        } else {
                            &scheme.landmarks[b].name
                        }
                    ));
                }
            },
            Self::BoundingBox => {
                let mut lo = [f64::INFINITY; 2];
                let mut hi = [f64::NEG_INFINITY; 2];
                for p in points.iter().flatten() {
                    for c in 0..2 {
                        lo[c] = lo[c].min(p[c]);
                        hi[c] = hi[c].max(p[c]);
                    }
                }
                (hi[0] - lo[0]).hypot(hi[1] - lo[1])
            }
        };
        if d.is_finite() && d > 0.0 {
            Ok(d)
        } else {
            Err(format!("normaliser is {d} px, expected > 0"))
        }
    }
}

/// One annotated image, in pixels (origin top-left, y down), as a reader yields it.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Image name.
    pub image: String,
    /// The file the row came from.
    pub file: PathBuf,
    /// 1-based line in that file.
    pub line: u64,
    /// Image height, if known (for the y-up frame; errors do not depend on it).
    pub height: Option<f64>,
    /// One entry per scheme landmark (`None` = missing), or why the row is malformed.
    pub points: Result<Vec<Option<[f64; 2]>>, String>,
}

impl From<InputRow> for Sample {
    fn from(r: InputRow) -> Self {
        Self {
            image: r.image,
            file: r.file.to_path_buf(),
            line: r.line,
            height: r.height,
            points: r.points.map_err(|f| f.to_string()),
        }
    }
}

/// Reads every row of a landmark reader (`cafm_dataset::LandmarkReader`) into memory.
/// Malformed rows are kept with their reason; a read error of the input is fatal.
pub fn read_samples(
    reader: impl Iterator<Item = Result<InputRow, DatasetError>>,
) -> Result<Vec<Sample>, EvalError> {
    reader
        .map(|r| r.map(Sample::from).map_err(EvalError::from))
        .collect()
}

/// Options of an evaluation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvalOptions {
    /// Fitting options (method, λ, …) of every leave-one-out fit.
    pub fit: FitOptions,
    /// The size errors are divided by.
    pub normaliser: Normaliser,
    /// Per-landmark noise: landmark j gets fit weight `1/σⱼ²` (see [`LandmarkNoise`]).
    pub noise: Option<LandmarkNoise>,
    /// Worker threads (`None`: the current rayon pool).
    pub threads: Option<usize>,
}

/// A landmark that is annotated but could not be predicted.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NotEvaluated {
    /// Landmark name.
    pub landmark: String,
    /// Why (the fit without it failed, …).
    pub reason: String,
}

/// The leave-one-out result of one row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RowEval {
    /// Image name.
    pub image: String,
    /// The file the row came from.
    pub file: PathBuf,
    /// 1-based line in that file.
    pub line: u64,
    /// The row's normaliser in pixels (`None` when it could not be computed).
    pub normaliser_px: Option<f64>,
    /// Why no landmark of the row was evaluated (malformed row, normaliser missing, …).
    pub reason: Option<String>,
    /// Per scheme landmark: the leave-one-out error divided by the normaliser (`None`:
    /// not annotated or not evaluated).
    pub errors: Vec<Option<f64>>,
    /// Per scheme landmark: the predicted position in pixels (y down).
    pub predicted: Vec<Option<[f64; 2]>>,
    /// Annotated landmarks whose prediction failed, with the reason.
    pub not_evaluated: Vec<NotEvaluated>,
}

/// Mean, median and 90th percentile of a set of errors.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Number of errors.
    pub count: usize,
    /// Mean (NaN when empty).
    pub mean: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// 90th percentile, nearest rank (the ⌈0.9·n⌉-th smallest).
    pub p90: f64,
}

impl Stats {
    /// The statistics of `values` (any order).
    pub fn of(values: &[f64]) -> Self {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return Self {
                count: 0,
                mean: f64::NAN,
                median: f64::NAN,
                p90: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let rank = (0.9 * n as f64).ceil() as usize;
        Self {
            count: n,
            mean,
            median,
            p90: v[rank.clamp(1, n) - 1],
        }
    }
}

/// The result of [`evaluate`]: statistics per landmark and overall, and every row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    /// Scheme name.
    pub scheme: String,
    /// Rows read.
    pub rows: usize,
    /// Rows with at least one evaluated landmark.
    pub evaluated_rows: usize,
    /// Landmark names, in scheme order (the order of every per-row list).
    pub landmarks: Vec<String>,
    /// What errors are divided by.
    pub normaliser: String,
    /// Method and λ of the leave-one-out fits.
    pub method: String,
    /// λ of eq. 8.
    pub lambda: f64,
    /// Number of evaluated (row, landmark) errors.
    pub evaluated: usize,
    /// Number of annotated (row, landmark) pairs that were not evaluated.
    pub not_evaluated: usize,
    /// Mean over every evaluated error.
    pub mean: f64,
    /// Median over every evaluated error.
    pub median: f64,
    /// 90th percentile (nearest rank) over every evaluated error.
    pub p90: f64,
    /// Statistics per landmark, in scheme order (serialised as a map name → stats).
    #[serde(serialize_with = "ordered_map")]
    pub per_landmark: Vec<(String, Stats)>,
    /// Every row, in input order.
    pub per_row: Vec<RowEval>,
}

fn ordered_map<S: Serializer>(v: &[(String, Stats)], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, st) in v {
        m.serialize_entry(k, st)?;
    }
    m.end()
}

/// One annotation whose leave-one-out error exceeds K × that landmark's median.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Flag {
    /// Image name.
    pub image: String,
    /// Landmark name.
    pub landmark: String,
    /// Normalised leave-one-out error.
    pub error: f64,
    /// Predicted position in pixels (y down).
    pub predicted: [f64; 2],
}

impl EvalReport {
    /// Annotations whose error exceeds `k` × their landmark's median: candidates for
    /// mislabelled points and swapped ears, worst first.
    pub fn flagged(&self, k: f64) -> Vec<Flag> {
        let mut out = Vec::new();
        for row in &self.per_row {
            for (j, (e, p)) in row.errors.iter().zip(&row.predicted).enumerate() {
                if let (Some(e), Some(p)) = (e, p)
                    && *e > k * self.per_landmark[j].1.median
                {
                    out.push(Flag {
                        image: row.image.clone(),
                        landmark: self.landmarks[j].clone(),
                        error: *e,
                        predicted: *p,
                    });
                }
            }
        }
        out.sort_by(|a, b| b.error.total_cmp(&a.error));
        out
    }

    /// The flags as CSV text: `image,landmark,error,predicted_x,predicted_y` (RFC 4180
    /// quoting for names with commas, quotes or line breaks; shortest round-trip floats).
    pub fn flags_csv(flags: &[Flag]) -> String {
        fn field(s: &str) -> String {
            if s.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        }
        let mut out = String::from("image,landmark,error,predicted_x,predicted_y\n");
        for f in flags {
            out += &format!(
                "{},{},{:?},{:?},{:?}\n",
                field(&f.image),
                field(&f.landmark),
                f.error,
                f.predicted[0],
                f.predicted[1]
            );
        }
        out
    }

    /// A plain-text table: one line per landmark (n, mean, median, p90) and the overall.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>6} {:>8} {:>8} {:>8}\n",
            "landmark", "n", "mean", "median", "p90"
        );
        let line = |name: &str, st: &Stats| {
            format!(
                "{:<16} {:>6} {:>8.4} {:>8.4} {:>8.4}\n",
                name, st.count, st.mean, st.median, st.p90
            )
        };
        for (name, st) in &self.per_landmark {
            s += &line(name, st);
        }
        s += &line(
            "overall",
            &Stats {
                count: self.evaluated,
                mean: self.mean,
                median: self.median,
                p90: self.p90,
            },
        );
        s
    }
}

/// The camera and shape of one leave-one-out fit (kept for calibration).
#[derive(Debug, Clone)]
pub(crate) struct LeftOut {
    pub camera: WeakPerspective,
    pub alpha: Vec<f64>,
}

/// Everything a leave-one-out pass needs, prepared once per scheme.
pub(crate) struct Engine<'a> {
    pub scheme: &'a LandmarkScheme,
    fitter: Fitter,
    basis: LandmarkBasis,
    pub norm: Resolved,
    weights: Vec<f64>,
    options: FitOptions,
}

impl<'a> Engine<'a> {
    pub fn new(
        model: &MorphableModel,
        scheme: &'a LandmarkScheme,
        options: &EvalOptions,
    ) -> Result<Self, EvalError> {
        let norm = options.normaliser.resolve(scheme)?;
        let mut fitter = Fitter::new(model, scheme, options.fit)?;
        if let Some(n) = &options.noise {
            n.validate(scheme)?;
            fitter = fitter.with_landmark_noise(n)?;
        }
        let basis = model.landmark_basis(scheme)?;
        let weights = vec![1.0; scheme.len()];
        Ok(Self {
            scheme,
            fitter,
            basis,
            norm,
            weights,
            options: options.fit,
        })
    }

    /// Position of landmark j on `S(α)` (eq. 2 restricted to the landmark).
    fn landmark(&self, j: usize, alpha: &[f64]) -> [f64; 3] {
        let k = self.basis.components;
        let mut x = self.basis.mean[j];
        for (c, xc) in x.iter_mut().enumerate() {
            let row = &self.basis.basis[(3 * j + c) * k..(3 * j + c + 1) * k];
            *xc += row.iter().zip(alpha).map(|(b, a)| b * a).sum::<f64>();
        }
        x
    }

    /// The leave-one-out pass over one row (only the landmarks in `only`, if given); with
    /// `keep`, also each fit's camera and α.
    pub fn row(
        &self,
        s: &Sample,
        ws: &mut FitWorkspace,
        out: &mut FitResult,
        keep: bool,
        only: Option<&[usize]>,
    ) -> (RowEval, Vec<Option<LeftOut>>) {
        let n = self.scheme.len();
        let mut row = RowEval {
            image: s.image.clone(),
            file: s.file.clone(),
            line: s.line,
            normaliser_px: None,
            reason: None,
            errors: vec![None; n],
            predicted: vec![None; n],
            not_evaluated: Vec::new(),
        };
        let mut kept = vec![None; n];
        let points = match &s.points {
            Ok(p) if p.len() == n => p,
            Ok(p) => {
                row.reason = Some(format!("{} landmarks given, the scheme has {n}", p.len()));
                return (row, kept);
            }
            Err(reason) => {
                row.reason = Some(reason.clone());
                return (row, kept);
            }
        };
        let norm = match self.norm.of(points, self.scheme) {
            Ok(d) => d,
            Err(reason) => {
                row.reason = Some(reason);
                return (row, kept);
            }
        };
        row.normaliser_px = Some(norm);
        let frame = ImageFrame { height: s.height };
        let up: Vec<Option<[f64; 2]>> = points
            .iter()
            .map(|p| p.map(|p| frame.from_pixel(p)))
            .collect();
        let mut lm = Landmarks {
            points: up.clone(),
            weights: self.weights.clone(),
        };
        for j in 0..n {
            let Some(u) = up[j] else { continue };
            if only.is_some_and(|o| !o.contains(&j)) {
                continue;
            }
            lm.points[j] = None;
            match self.fitter.fit_into(&lm, &self.options, ws, out) {
                Ok(()) => {
                    let q = out.camera.project(self.landmark(j, &out.alpha));
                    row.errors[j] = Some((q[0] - u[0]).hypot(q[1] - u[1]) / norm);
                    row.predicted[j] = Some(frame.to_pixel(q));
                    if keep {
                        kept[j] = Some(LeftOut {
                            camera: out.camera,
                            alpha: out.alpha.clone(),
                        });
                    }
                }
                Err(e) => row.not_evaluated.push(NotEvaluated {
                    landmark: self.scheme.landmarks[j].name.clone(),
                    reason: format!("fit without it failed: {e}"),
                }),
            }
            lm.points[j] = Some(u);
        }
        if row.errors.iter().all(Option::is_none) && row.reason.is_none() {
            row.reason = Some(match row.not_evaluated.first() {
                Some(f) => format!("no landmark could be predicted ({})", f.reason),
                None => "no landmark annotated".to_string(),
            });
        }
        (row, kept)
    }

    /// The pass over many rows, in parallel, results in input order.
    pub fn rows(&self, samples: &[Sample], keep: bool) -> Vec<(RowEval, Vec<Option<LeftOut>>)> {
        self.rows_only(samples, keep, None)
    }

    /// [`Engine::rows`] for the landmarks in `only`.
    pub fn rows_only(
        &self,
        samples: &[Sample],
        keep: bool,
        only: Option<&[usize]>,
    ) -> Vec<(RowEval, Vec<Option<LeftOut>>)> {
        samples
            .par_iter()
            .map_init(
                || (FitWorkspace::new(), FitResult::empty()),
                |(ws, out), s| self.row(s, ws, out, keep, only),
            )
            .collect()
    }

    pub fn report(&self, per_row: Vec<RowEval>) -> EvalReport {
        let n = self.scheme.len();
        let mut all = Vec::new();
        let mut by = vec![Vec::new(); n];
        let mut not_evaluated = 0;
        let mut evaluated_rows = 0;
        for r in &per_row {
            not_evaluated += r.not_evaluated.len();
            if r.errors.iter().any(Option::is_some) {
                evaluated_rows += 1;
            }
            for (j, e) in r.errors.iter().enumerate() {
                if let Some(e) = e {
                    all.push(*e);
                    by[j].push(*e);
                }
            }
        }
        let overall = Stats::of(&all);
        EvalReport {
            scheme: self.scheme.name.clone(),
            rows: per_row.len(),
            evaluated_rows,
            landmarks: self
                .scheme
                .landmarks
                .iter()
                .map(|l| l.name.clone())
                .collect(),
            normaliser: self.norm.describe(self.scheme),
            method: self.options.method.to_string(),
            lambda: self.fitter.lambda(&self.options),
            evaluated: all.len(),
            not_evaluated,
            mean: overall.mean,
            median: overall.median,
            p90: overall.p90,
            per_landmark: self
                .scheme
                .landmarks
                .iter()
                .zip(&by)
                .map(|(l, v)| (l.name.clone(), Stats::of(v)))
                .collect(),
            per_row,
        }
    }
}

pub(crate) fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> Result<T, EvalError> {
    match threads {
        None => Ok(f()),
        Some(0) => Err(EvalError::Options {
            message: "threads must be at least 1".into(),
        }),
        Some(t) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| EvalError::Options {
                    message: format!("cannot start {t} threads: {e}"),
                })?;
            Ok(pool.install(f))
        }
    }
}

/// Leave-one-landmark-out over every row of `rows` (streamed: read and fitted in batches
/// of 1024 rows, each batch in parallel) and every annotated landmark.
///
/// For landmark j of a row, eq. 8 is fitted to the row's other annotated landmarks, the
/// fitted `S(α)` and camera predict j (eq. 3), and the error is the distance to j's
/// annotation divided by the row's normaliser. Rows that cannot be evaluated (malformed,
/// normaliser landmark missing, too few points for the camera without j) stay in
/// [`EvalReport::per_row`] with their reason. Errors: a normaliser the scheme cannot
/// give, an unreadable input, or a model/scheme the fitter rejects; nothing evaluated at
/// all is [`EvalError::NothingEvaluated`].
pub fn evaluate(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    rows: impl Iterator<Item = Result<InputRow, DatasetError>>,
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let engine = Engine::new(model, scheme, options)?;
    let mut per_row = Vec::new();
    let mut rows = rows.peekable();
    while rows.peek().is_some() {
        let chunk = read_samples(rows.by_ref().take(CHUNK_ROWS))?;
        let done = with_threads(options.threads, || engine.rows(&chunk, false))?;
        per_row.extend(done.into_iter().map(|(r, _)| r));
    }
    finish(&engine, per_row)
}

/// [`evaluate`] on rows already in memory.
pub fn evaluate_samples(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    samples: &[Sample],
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let engine = Engine::new(model, scheme, options)?;
    let done = with_threads(options.threads, || engine.rows(samples, false))?;
    finish(&engine, done.into_iter().map(|(r, _)| r).collect())
}

fn finish(engine: &Engine<'_>, per_row: Vec<RowEval>) -> Result<EvalReport, EvalError> {
    let report = engine.report(per_row);
    if report.evaluated == 0 {
        let first = report
            .per_row
            .iter()
            .find_map(|r| r.reason.clone().map(|why| format!("{}: {why}", r.image)));
        return Err(EvalError::NothingEvaluated {
            message: match first {
                Some(m) => format!("{} rows; first: {m}", report.rows),
                None => "the input has no rows".to_string(),
            },
        });
    }
    Ok(report)
}
