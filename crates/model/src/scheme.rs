//! Landmark schemes: named landmarks, each a convex combination of model vertices.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::Deserialize;

use crate::error::{LandmarkAt, ModelError, SchemeProblem};

/// One named landmark: a weighted combination `Σ w·vertex` (weights sum to 1).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Landmark {
    /// Name, unique within its scheme (e.g. `left_eye`).
    pub name: String,
    /// `(vertex index, weight)` pairs.
    pub weights: Vec<(u32, f64)>,
}

/// A named, ordered set of landmarks (data, not code): `cafm13`, `cat9`, or a user's file.
///
/// # File format (JSON or TOML)
///
/// A scheme file is JSON (`.json`) or TOML (`.toml`) with exactly two top-level fields:
///
/// ```toml
/// name = "my_scheme"
/// landmarks = [
///     { name = "nose", vertex = 575 },                         # one vertex, weight 1
///     { name = "left_eye", weights = [[1104, 0.5], [1094, 0.5]] }, # [vertex, weight] pairs
/// ]
/// ```
///
/// Vertex indices are 0-based. Each landmark has a non-empty unique `name` and either
/// `vertex` or `weights` (not both); weights are finite, non-negative, sum to 1 within
/// 1e-9, and name each vertex at most once. Optional: a per-landmark `noise` σⱼ (finite
/// and positive; given for every landmark or for none; see [`LandmarkNoise`], read by
/// [`LandmarkScheme::read_with_noise`]) and a top-level `calibration` record of any shape
/// (written by `calibrate-scheme`, not read). Other unknown fields are errors. The same in
/// JSON:
///
/// ```
/// let json = r#"{ "name": "my_scheme", "landmarks": [
///     { "name": "nose", "vertex": 575 },
///     { "name": "left_eye", "weights": [[1104, 0.5], [1094, 0.5]] } ] }"#;
/// let scheme = cafm_model::LandmarkScheme::from_json_str(json, 1256)?;
/// assert_eq!(scheme.landmarks[1].weights, vec![(1104, 0.5), (1094, 0.5)]);
/// # Ok::<(), cafm_model::ModelError>(())
/// ```
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LandmarkScheme {
    /// Scheme name.
    pub name: String,
    /// Landmarks in the order observations are given.
    pub landmarks: Vec<Landmark>,
}

/// Allowed sum-of-weights deviation from 1.
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-9;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScheme {
    name: String,
    landmarks: Vec<RawLandmark>,
    /// How a calibrated scheme was made (written by `calibrate-scheme`); kept for people,
    /// not read.
    #[serde(default)]
    #[allow(dead_code, reason = "parsed only to accept and skip the record")]
    calibration: Option<serde::de::IgnoredAny>,
    /// Left–right mirror pairs ([`Symmetry`]).
    #[serde(default)]
    pairs: Option<Vec<RawPair>>,
}

/// One `pairs` entry of a scheme file: two landmark names and the part they belong to.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPair {
    part: String,
    left: String,
    right: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLandmark {
    name: String,
    #[serde(default)]
    vertex: Option<i64>,
    #[serde(default)]
    weights: Option<Vec<(i64, f64)>>,
    #[serde(default)]
    noise: Option<f64>,
}

const CAFM13_JSON: &str = include_str!("schemes/cafm13.json");
const CAT9_JSON: &str = include_str!("schemes/cat9.json");
const CAT9_VERTEX_JSON: &str = include_str!("schemes/cat9-vertex.json");

/// A scheme file compiled into the crate, parsed on first use.
struct Embedded {
    json: &'static str,
    /// The file's name, for the (build-defect) panic message.
    file: &'static str,
    parsed: OnceLock<(LandmarkScheme, Option<LandmarkNoise>)>,
}

static CAFM13: Embedded = Embedded {
    json: CAFM13_JSON,
    file: "cafm13.json",
    parsed: OnceLock::new(),
};
static CAT9: Embedded = Embedded {
    json: CAT9_JSON,
    file: "cat9.json",
    parsed: OnceLock::new(),
};
static CAT9_VERTEX: Embedded = Embedded {
    json: CAT9_VERTEX_JSON,
    file: "cat9-vertex.json",
    parsed: OnceLock::new(),
};

/// Names of the built-in schemes, for [`LandmarkScheme::builtin`].
pub const BUILTIN_SCHEMES: [&str; 3] = ["cafm13", "cat9", "cat9-vertex"];

/// Per-landmark annotation noise σⱼ of a scheme (the optional `noise` field of a scheme
/// file): how far annotations of landmark j scatter around the model's point, relative to
/// the other landmarks. A fit weighs landmark j by `1/σⱼ²`, multiplying the row's own
/// weights, so eq. 8 becomes `Σⱼ (wⱼ/σⱼ²)‖…‖² + λ Σ (α/σ)²`. `calibrate-scheme` writes σ
/// normalised so that the mean of `1/σⱼ²` is 1, which keeps λ's meaning.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LandmarkNoise {
    /// σⱼ for every landmark of the scheme, in its order (finite, > 0).
    pub sigma: Vec<f64>,
}

impl LandmarkNoise {
    /// The fit weights `1/σⱼ²`.
    pub fn weights(&self) -> Vec<f64> {
        self.sigma.iter().map(|s| 1.0 / (s * s)).collect()
    }

    /// Checks there is one σ per landmark of `scheme`, each finite and > 0.
    pub fn validate(&self, scheme: &LandmarkScheme) -> Result<(), ModelError> {
        let err = |problem: SchemeProblem| ModelError::Scheme {
            scheme: scheme.name.clone(),
            path: None,
            problem,
        };
        if self.sigma.len() != scheme.len() {
            return Err(err(SchemeProblem::NoiseCount {
                noise: self.sigma.len(),
                landmarks: scheme.len(),
            }));
        }
        for (l, &sigma) in scheme.landmarks.iter().zip(&self.sigma) {
            if !(sigma.is_finite() && sigma > 0.0) {
                return Err(err(SchemeProblem::NonPositiveNoise {
                    name: l.name.clone(),
                    sigma,
                }));
            }
        }
        Ok(())
    }
}

impl LandmarkScheme {
    /// The 13 landmarks of the released CAFM fitting script, as 0-based vertex indices
    /// `589, 775, 780, 716, 73, 136, 120, 1104, 1094, 463, 453, 561, 581` (the reference
    /// subtracts 1, which moves three of them off the face; that is its bug).
    ///
    /// Order and names: `mouth`; the ear on the viewer's left (x < 0): `left_ear_outer`,
    /// `left_ear_tip`, `left_ear_inner`; the viewer's right ear: `right_ear_inner`,
    /// `right_ear_tip`, `right_ear_outer`; `left_eye_upper`, `left_eye_lower`,
    /// `right_eye_upper`, `right_eye_lower` (on the mean face the two points of an eye are
    /// joined by an edge and differ mostly in y: 0.19 up vs 0.05–0.07 across); `chin`;
    /// `bridge` (between the eyes). Left/right are as seen in an image of the face.
    pub fn cafm13() -> Self {
        // The embedded file is tested; failing here would be a build defect, not user input.
        Self::embedded(&CAFM13).0
    }

    /// The 9 landmarks of the CAT dataset (Zhang et al. 2008) in its order: `left_eye`,
    /// `right_eye`, `mouth`, `left_ear_1..3`, `right_ear_1..3` (ears listed left to right
    /// in the image), **calibrated** on the 224 annotations of the CAT sample used by the
    /// project's tests: each point is where on the mean surface (a triangle and
    /// barycentric weights) the annotations sit, learned from the vertex definition
    /// `cat9-vertex` by `cargo xtask calibrate-scheme --scheme cat9-vertex --symmetric`
    /// (mirror pairs mirrored, the mouth on the midline; release model, `Exact`, λ = 3000).
    /// The file's `calibration` record holds the leave-one-landmark-out errors on those
    /// annotations with the input and the calibrated definition. A test recalibrates when the data is configured and compares. The file holds only
    /// vertex indices and weights.
    ///
    /// `cat9-vertex` ([`LandmarkScheme::builtin`]) keeps the earlier definition: mouth and
    /// ears are the matching `cafm13` vertices, and each eye centre is the plain mean
    /// (equal weights) of the vertices of that eye's closed surface, the *eye patch*: the
    /// faces reached from the edge joining the eye's two `cafm13` vertices without
    /// crossing an edge whose dihedral angle on the mean face is ≥ 20° (34 vertices on the
    /// left eye, 35 on the right, fenced by the eyelid crease; the same patch results for
    /// thresholds 16°–22°).
    pub fn cat9() -> Self {
        Self::embedded(&CAT9).0
    }

    /// A built-in scheme, parsed once per process and cloned afterwards: callers such as
    /// the release loader and the landmark readers ask for one per model or per input, and
    /// parsing the JSON costs far more than a clone.
    fn embedded(e: &'static Embedded) -> (Self, Option<LandmarkNoise>) {
        e.parsed
            .get_or_init(
                || match Self::from_json_str_with_noise(e.json, usize::MAX) {
                    Ok(s) => s,
                    Err(err) => panic!("built-in landmark scheme {} is invalid: {err}", e.file),
                },
            )
            .clone()
    }

    /// The built-in scheme named `name` (one of [`BUILTIN_SCHEMES`]), with its noise if it
    /// has any.
    pub fn builtin_with_noise(name: &str) -> Option<(Self, Option<LandmarkNoise>)> {
        let e = match name {
            "cafm13" => &CAFM13,
            "cat9" => &CAT9,
            "cat9-vertex" => &CAT9_VERTEX,
            _ => return None,
        };
        Some(Self::embedded(e))
    }

    /// The built-in scheme named `name` (one of [`BUILTIN_SCHEMES`]).
    pub fn builtin(name: &str) -> Option<Self> {
        Self::builtin_with_noise(name).map(|(s, _)| s)
    }

    /// Reads a scheme from JSON or TOML (by extension) and validates it for `vertex_count`.
    /// The format is described on [`LandmarkScheme`]; a `noise` field is validated and
    /// dropped (use [`LandmarkScheme::read_with_noise`] to keep it).
    pub fn read(path: &Path, vertex_count: usize) -> Result<Self, ModelError> {
        Ok(Self::read_with_noise(path, vertex_count)?.0)
    }

    /// Like [`LandmarkScheme::read`], also returning the per-landmark noise when the file
    /// gives one.
    pub fn read_with_noise(
        path: &Path,
        vertex_count: usize,
    ) -> Result<(Self, Option<LandmarkNoise>), ModelError> {
        let file = Self::read_full(path, vertex_count)?;
        Ok((file.scheme, file.noise))
    }

    /// Parses a scheme from JSON text (the file format) and validates it for `vertex_count`.
    pub fn from_json_str(text: &str, vertex_count: usize) -> Result<Self, ModelError> {
        Ok(Self::from_json_str_with_noise(text, vertex_count)?.0)
    }

    /// Like [`LandmarkScheme::from_json_str`], also returning the per-landmark noise when
    /// the text gives one.
    pub fn from_json_str_with_noise(
        text: &str,
        vertex_count: usize,
    ) -> Result<(Self, Option<LandmarkNoise>), ModelError> {
        let file = Self::from_json_str_full(text, vertex_count)?;
        Ok((file.scheme, file.noise))
    }

    /// Parses a scheme from TOML text (the file format) and validates it for `vertex_count`.
    pub fn from_toml_str(text: &str, vertex_count: usize) -> Result<Self, ModelError> {
        let raw: RawScheme = toml::from_str(text).map_err(|e| parse_error(&e))?;
        Ok(Self::from_raw(raw, vertex_count, None)?.0)
    }

    /// The scheme file text (JSON, the format read by [`LandmarkScheme::read_with_noise`])
    /// for this scheme with optional per-landmark noise and a `calibration` record (any
    /// JSON, kept for people and skipped by the reader): one landmark per line, a
    /// single weight-1 vertex as `vertex`, floats in shortest round-trip form, so the file
    /// reads back to the same values.
    pub fn to_json(
        &self,
        noise: Option<&LandmarkNoise>,
        calibration: Option<&serde_json::Value>,
    ) -> String {
        let mut s = format!(
            "{{\n  \"name\": {},\n  \"landmarks\": [\n",
            serde_json::Value::from(self.name.as_str())
        );
        for (j, l) in self.landmarks.iter().enumerate() {
            let body = match l.weights.as_slice() {
                [(v, w)] if *w == 1.0 => format!("\"vertex\": {v}"),
                ws => {
                    let pairs: Vec<String> =
                        ws.iter().map(|(v, w)| format!("[{v}, {w:?}]")).collect();
                    format!("\"weights\": [{}]", pairs.join(", "))
                }
            };
            let noise = noise
                .and_then(|n| n.sigma.get(j))
                .map_or(String::new(), |s| format!(", \"noise\": {s:?}"));
            s += &format!(
                "    {{ \"name\": {}, {body}{noise} }}{}\n",
                serde_json::Value::from(l.name.as_str()),
                if j + 1 < self.len() { "," } else { "" }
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

    fn from_raw(
        raw: RawScheme,
        vertex_count: usize,
        path: Option<&Path>,
    ) -> Result<(Self, Option<LandmarkNoise>), ModelError> {
        let file = Self::from_raw_full(raw, vertex_count, path)?;
        Ok((file.scheme, file.noise))
    }

    /// Reads a scheme file with everything it gives: the scheme, its per-landmark noise
    /// and its symmetric pairs (the file's `pairs`, each `{ "part": …, "left": …,
    /// "right": … }` by landmark name; see [`Symmetry`]). A file without `pairs` reads as
    /// before, with `symmetry` None.
    pub fn read_full(path: &Path, vertex_count: usize) -> Result<SchemeFile, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let parse = |message: String| SchemeProblem::Parse { message };
        let raw: RawScheme = match ext.as_deref() {
            Some("json") => serde_json::from_str(&text).map_err(|e| parse(e.to_string())),
            Some("toml") => toml::from_str(&text).map_err(|e| parse(e.to_string())),
            _ => Err(SchemeProblem::Extension),
        }
        .map_err(|problem| ModelError::Scheme {
            scheme: stem,
            path: Some(path.to_path_buf()),
            problem,
        })?;
        Self::from_raw_full(raw, vertex_count, Some(path))
    }

    /// [`LandmarkScheme::read_full`] of JSON text.
    pub fn from_json_str_full(text: &str, vertex_count: usize) -> Result<SchemeFile, ModelError> {
        let raw: RawScheme = serde_json::from_str(text).map_err(|e| parse_error(&e))?;
        Self::from_raw_full(raw, vertex_count, None)
    }

    fn from_raw_full(
        raw: RawScheme,
        vertex_count: usize,
        path: Option<&Path>,
    ) -> Result<SchemeFile, ModelError> {
        let err = |problem: SchemeProblem| ModelError::Scheme {
            scheme: raw.name.clone(),
            path: path.map(Path::to_path_buf),
            problem,
        };
        let to_u32 = |j: usize, name: &str, vertex: i64| {
            u32::try_from(vertex).map_err(|_| {
                err(SchemeProblem::VertexIndex {
                    at: at(j, name),
                    vertex,
                    vertices: vertex_count,
                })
            })
        };
        let mut landmarks = Vec::with_capacity(raw.landmarks.len());
        for (j, l) in raw.landmarks.iter().enumerate() {
            let weights = match (&l.vertex, &l.weights) {
                (Some(v), None) => vec![(to_u32(j, &l.name, *v)?, 1.0)],
                (None, Some(w)) => w
                    .iter()
                    .map(|&(v, w)| Ok((to_u32(j, &l.name, v)?, w)))
                    .collect::<Result<_, ModelError>>()?,
                (Some(_), Some(_)) => {
                    return Err(err(SchemeProblem::VertexAndWeights { at: at(j, &l.name) }));
                }
                (None, None) => {
                    return Err(err(SchemeProblem::NoVertex { at: at(j, &l.name) }));
                }
            };
            landmarks.push(Landmark {
                name: l.name.clone(),
                weights,
            });
        }
        let with_noise = raw.landmarks.iter().filter(|l| l.noise.is_some()).count();
        if with_noise != 0 && with_noise != raw.landmarks.len() {
            let j = raw.landmarks.iter().position(|l| l.noise.is_none());
            let j = j.unwrap_or_default();
            return Err(err(SchemeProblem::PartialNoise {
                at: at(j, &raw.landmarks[j].name),
            }));
        }
        let scheme = LandmarkScheme {
            name: raw.name.clone(),
            landmarks,
        };
        let noise = (with_noise != 0).then(|| LandmarkNoise {
            sigma: raw
                .landmarks
                .iter()
                .map(|l| l.noise.unwrap_or(1.0))
                .collect(),
        });
        let relocate = |e: ModelError| match e {
            ModelError::Scheme {
                scheme, problem, ..
            } => ModelError::Scheme {
                scheme,
                path: path.map(PathBuf::from),
                problem,
            },
            other => other,
        };
        scheme.validate(vertex_count).map_err(relocate)?;
        if let Some(n) = &noise {
            n.validate(&scheme).map_err(relocate)?;
        }
        let symmetry = match &raw.pairs {
            Some(pairs) => {
                let named: Vec<(&str, &str, &str)> = pairs
                    .iter()
                    .map(|p| (p.part.as_str(), p.left.as_str(), p.right.as_str()))
                    .collect();
                Some(Symmetry::from_names(&scheme, &named).map_err(relocate)?)
            }
            None => None,
        };
        Ok(SchemeFile {
            scheme,
            noise,
            symmetry,
        })
    }

    /// Checks names are unique and non-empty, weights finite, non-negative and summing to 1
    /// (within [`WEIGHT_SUM_TOLERANCE`]), vertex indices `< vertex_count` and not repeated
    /// within a landmark.
    pub fn validate(&self, vertex_count: usize) -> Result<(), ModelError> {
        let err = |problem: SchemeProblem| ModelError::Scheme {
            scheme: self.name.clone(),
            path: None,
            problem,
        };
        if self.name.trim().is_empty() {
            return Err(err(SchemeProblem::EmptySchemeName));
        }
        let mut names = HashSet::new();
        for (j, l) in self.landmarks.iter().enumerate() {
            let at = || at(j, &l.name);
            if l.name.trim().is_empty() {
                return Err(err(SchemeProblem::EmptyName { at: at() }));
            }
            if !names.insert(l.name.as_str()) {
                return Err(err(SchemeProblem::DuplicateName { at: at() }));
            }
            if l.weights.is_empty() {
                return Err(err(SchemeProblem::EmptyWeights { at: at() }));
            }
            let mut seen = HashSet::new();
            let mut sum = 0.0;
            for &(vertex, weight) in &l.weights {
                if vertex as usize >= vertex_count {
                    return Err(err(SchemeProblem::VertexIndex {
                        at: at(),
                        vertex: i64::from(vertex),
                        vertices: vertex_count,
                    }));
                }
                if !seen.insert(vertex) {
                    return Err(err(SchemeProblem::RepeatedVertex { at: at(), vertex }));
                }
                if !weight.is_finite() {
                    return Err(err(SchemeProblem::NonFiniteWeight {
                        at: at(),
                        vertex,
                        weight,
                    }));
                }
                if weight < 0.0 {
                    return Err(err(SchemeProblem::NegativeWeight {
                        at: at(),
                        vertex,
                        weight,
                    }));
                }
                sum += weight;
            }
            if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
                return Err(err(SchemeProblem::WeightSum {
                    at: at(),
                    sum,
                    tolerance: WEIGHT_SUM_TOLERANCE,
                }));
            }
        }
        Ok(())
    }

    /// Index of the landmark named `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.landmarks.iter().position(|l| l.name == name)
    }
    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.landmarks.len()
    }
    /// True if the scheme has no landmarks.
    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }
}

/// Landmark `index` named `name`, as errors name it.
fn at(index: usize, name: &str) -> LandmarkAt {
    LandmarkAt {
        index,
        name: name.to_string(),
    }
}

/// A scheme text that does not parse (no name or file to tell yet).
fn parse_error(e: &dyn std::fmt::Display) -> ModelError {
    ModelError::Scheme {
        scheme: String::new(),
        path: None,
        problem: SchemeProblem::Parse {
            message: e.to_string(),
        },
    }
}

/// Everything a scheme file gives ([`LandmarkScheme::read_full`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SchemeFile {
    /// The landmarks.
    pub scheme: LandmarkScheme,
    /// Per-landmark noise, when the file gives `noise`.
    pub noise: Option<LandmarkNoise>,
    /// The symmetric pairs, when the file gives `pairs`.
    pub symmetry: Option<Symmetry>,
}

/// The name of the hypothesis that swaps every pair at once ([`Symmetry::hypotheses`]);
/// no part may take it.
pub const MIRROR: &str = "mirror";

/// The landmarks of one part of the face (`eyes`, `ears`) that mirror each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SymmetricPart {
    /// The part's name.
    pub name: String,
    /// `(left, right)` landmark indices: the left–right mirror maps one onto the other.
    pub pairs: Vec<(usize, usize)>,
}

/// A scheme's left–right symmetry: which landmarks mirror each other, grouped by part.
/// A label swap (an annotator exchanging the eyes, the ears, or mirroring the whole face)
/// is one of [`Symmetry::hypotheses`]. `cafm13`, `cat9` and `cat9-vertex` ship with theirs
/// ([`Symmetry::builtin`]); a scheme file lists them as
/// `"pairs": [{ "part": "eyes", "left": "left_eye", "right": "right_eye" }, …]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Symmetry {
    /// The parts, in the order first named.
    pub parts: Vec<SymmetricPart>,
}

/// The built-in schemes' pairs: (part, left, right) by landmark name.
const CAFM13_PAIRS: [(&str, &str, &str); 5] = [
    ("eyes", "left_eye_upper", "right_eye_upper"),
    ("eyes", "left_eye_lower", "right_eye_lower"),
    ("ears", "left_ear_outer", "right_ear_outer"),
    ("ears", "left_ear_tip", "right_ear_tip"),
    ("ears", "left_ear_inner", "right_ear_inner"),
];
/// CAT's ears are listed left to right in the image, so the mirror of `left_ear_1` (the
/// left ear's outer base) is `right_ear_3` (as the calibrated `cat9` weights are).
const CAT9_PAIRS: [(&str, &str, &str); 4] = [
    ("eyes", "left_eye", "right_eye"),
    ("ears", "left_ear_1", "right_ear_3"),
    ("ears", "left_ear_2", "right_ear_2"),
    ("ears", "left_ear_3", "right_ear_1"),
];

impl Symmetry {
    /// The pairs of a built-in scheme (by its name: `cafm13`, `cat9`, `cat9-vertex`), when
    /// `scheme` has the landmark names they need; None for other schemes.
    pub fn builtin(scheme: &LandmarkScheme) -> Option<Self> {
        let pairs: &[(&str, &str, &str)] = match scheme.name.as_str() {
            "cafm13" => &CAFM13_PAIRS,
            "cat9" | "cat9-vertex" => &CAT9_PAIRS,
            _ => return None,
        };
        Self::from_names(scheme, pairs).ok()
    }

    /// Pairs `(part, left, right)` by landmark name. Errors: a name the scheme lacks, a
    /// landmark in two pairs (or paired with itself), an empty part name or [`MIRROR`].
    pub fn from_names(
        scheme: &LandmarkScheme,
        pairs: &[(&str, &str, &str)],
    ) -> Result<Self, ModelError> {
        let err = |problem: SchemeProblem| ModelError::Scheme {
            scheme: scheme.name.clone(),
            path: None,
            problem,
        };
        let mut seen = HashSet::new();
        let mut parts: Vec<SymmetricPart> = Vec::new();
        for (pair, &(part, left, right)) in pairs.iter().enumerate() {
            if part.trim().is_empty() || part == MIRROR {
                return Err(err(SchemeProblem::PairPart {
                    pair,
                    part: part.to_owned(),
                }));
            }
            let mut index = |name: &str| {
                let i = scheme.position(name).ok_or_else(|| {
                    err(SchemeProblem::PairName {
                        pair,
                        part: part.to_owned(),
                        name: name.to_owned(),
                    })
                })?;
                if !seen.insert(i) {
                    return Err(err(SchemeProblem::PairRepeats {
                        pair,
                        part: part.to_owned(),
                        name: name.to_owned(),
                    }));
                }
                Ok(i)
            };
            let (l, r) = (index(left)?, index(right)?);
            match parts.iter_mut().find(|p| p.name == part) {
                Some(p) => p.pairs.push((l, r)),
                None => parts.push(SymmetricPart {
                    name: part.to_owned(),
                    pairs: vec![(l, r)],
                }),
            }
        }
        Ok(Self { parts })
    }

    /// The label-swap hypotheses for a scheme of `landmarks` landmarks: each part's pairs
    /// exchanged, then (with more than one part) every pair at once, named [`MIRROR`].
    /// Each is `(name, π)` with π a permutation: the swapped row's landmark i is the
    /// observed row's landmark `π[i]`.
    pub fn hypotheses(&self, landmarks: usize) -> Vec<(String, Vec<usize>)> {
        let swap = |parts: &[&SymmetricPart]| {
            let mut pi: Vec<usize> = (0..landmarks).collect();
            for part in parts {
                for &(l, r) in &part.pairs {
                    if l < landmarks && r < landmarks {
                        pi.swap(l, r);
                    }
                }
            }
            pi
        };
        let mut out: Vec<(String, Vec<usize>)> = self
            .parts
            .iter()
            .map(|p| (p.name.clone(), swap(&[p])))
            .collect();
        if self.parts.len() > 1 {
            let all: Vec<&SymmetricPart> = self.parts.iter().collect();
            out.push((MIRROR.to_owned(), swap(&all)));
        }
        out
    }
}
