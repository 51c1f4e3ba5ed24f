//! The size of the face that errors are divided by, and its resolution against a scheme.

use cafm_model::LandmarkScheme;

use crate::error::{EvalError, OptionProblem};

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
            _ => Err(OptionProblem::Normaliser {
                text: text.to_string(),
            }
            .into()),
        }
    }

    pub(crate) fn resolve(&self, scheme: &LandmarkScheme) -> Result<Resolved, EvalError> {
        let find = |name: &str| {
            scheme
                .position(name)
                .ok_or_else(|| EvalError::UnknownLandmark {
                    scheme: scheme.name.clone(),
                    name: name.to_string(),
                    landmarks: scheme.landmarks.iter().map(|l| l.name.clone()).collect(),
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
    pub(crate) fn of(
        &self,
        points: &[Option<[f64; 2]>],
        scheme: &LandmarkScheme,
    ) -> Result<f64, String> {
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
