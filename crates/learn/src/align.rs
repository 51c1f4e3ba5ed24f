//! Procrustes alignment (paper §2.1: the training shapes are aligned before PCA).

use std::fmt;
use std::str::FromStr;

use crate::error::BuildError;
use crate::linalg::svd3;

/// Which pose differences alignment removes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Alignment {
    /// Rotation, translation and scale (size is normalised, as in the paper).
    #[default]
    Similarity,
    /// Rotation and translation only (size differences stay in the model).
    Rigid,
    /// No alignment: the meshes are used as given.
    None,
}

impl fmt::Display for Alignment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Similarity => "similarity",
            Self::Rigid => "rigid",
            Self::None => "none",
        })
    }
}

impl FromStr for Alignment {
    type Err = BuildError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "similarity" => Ok(Self::Similarity),
            "rigid" => Ok(Self::Rigid),
            "none" => Ok(Self::None),
            _ => Err(BuildError::UnknownAlignment {
                text: s.to_string(),
            }),
        }
    }
}

/// A similarity transform `x ↦ s·R·x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Scale s (1 for rigid).
    pub scale: f64,
    /// Rotation R (row-major, det +1).
    pub rotation: [[f64; 3]; 3],
    /// Translation t.
    pub translation: [f64; 3],
}

impl Transform {
    /// The identity.
    pub const IDENTITY: Self = Self {
        scale: 1.0,
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// `s·R·x + t`.
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| {
            self.scale * (r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2]) + self.translation[i]
        })
    }

    /// Applies the transform to every point.
    pub fn apply_all(&self, points: &[[f64; 3]]) -> Vec<[f64; 3]> {
        points.iter().map(|&p| self.apply(p)).collect()
    }
}

fn centroid(points: &[[f64; 3]]) -> [f64; 3] {
    let n = points.len().max(1) as f64;
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k];
        }
    }
    c.map(|x| x / n)
}

/// Root of the summed squared distances to the centroid (the centroid size).
fn centroid_size(points: &[[f64; 3]]) -> f64 {
    let c = centroid(points);
    points
        .iter()
        .map(|p| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        .sqrt()
}

/// A Procrustes failure, naming the mesh.
fn alignment_failed(name: &str, reason: &'static str) -> BuildError {
    BuildError::Alignment {
        name: name.to_owned(),
        reason,
    }
}

/// The transform of the given kind that best maps `source` onto `target` in the
/// least-squares sense, `min Σ‖s·R·xᵢ + t − yᵢ‖²` (Umeyama 1991: the SVD of the
/// cross-covariance, with a sign fix so R is a rotation, never a reflection).
/// `source` and `target` must have the same length; `name` labels errors.
pub fn procrustes(
    source: &[[f64; 3]],
    target: &[[f64; 3]],
    kind: Alignment,
    name: &str,
) -> Result<Transform, BuildError> {
    if kind == Alignment::None {
        return Ok(Transform::IDENTITY);
    }
    let (cx, cy) = (centroid(source), centroid(target));
    let mut h = [[0.0; 3]; 3];
    let mut var_x = 0.0;
    for (x, y) in source.iter().zip(target) {
        let dx = [x[0] - cx[0], x[1] - cx[1], x[2] - cx[2]];
        let dy = [y[0] - cy[0], y[1] - cy[1], y[2] - cy[2]];
        for i in 0..3 {
            var_x += dx[i] * dx[i];
            for j in 0..3 {
                // H = Σ dy·dxᵀ, so that R = U·D·Vᵀ maps x onto y.
                h[i][j] += dy[i] * dx[j];
            }
        }
    }
    // Also catches NaN sums.
    if var_x.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(BuildError::Degenerate {
            name: name.to_owned(),
        });
    }
    // Coordinates whose squares overflow make H infinite and the SVD fail; say so with
    // the mesh's name instead of the SVD's.
    if !var_x.is_finite() || h.iter().flatten().any(|x| !x.is_finite()) {
        return Err(alignment_failed(
            name,
            "coordinates so large that their squares overflow",
        ));
    }
    let (u, s, v) = svd3(h).map_err(|_| {
        alignment_failed(
            name,
            "the 3×3 singular value decomposition did not converge",
        )
    })?;
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = if det(&u) * det(&v) < 0.0 { -1.0 } else { 1.0 };
    let diag = [1.0, 1.0, d];
    let rotation: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| u[i][k] * diag[k] * v[j][k]).sum())
    });
    let scale = match kind {
        Alignment::Similarity => (s[0] + s[1] + d * s[2]) / var_x,
        _ => 1.0,
    };
    let rc = Transform {
        scale,
        rotation,
        translation: [0.0; 3],
    }
    .apply(cx);
    let translation = std::array::from_fn(|i| cy[i] - rc[i]);
    Ok(Transform {
        scale,
        rotation,
        translation,
    })
}

/// Generalised Procrustes analysis (Gower 1975): aligns every shape to a common
/// reference, re-estimated as the mean of the aligned shapes until it stops changing.
///
/// The reference starts as the first shape, and each new mean is rigidly aligned
/// back to the previous reference, so the result keeps the first shape's orientation
/// and position of the centroid at the origin (for `Rigid` and `Similarity`). For
/// `Similarity` the reference is kept at the average centroid size of the inputs, so
/// the model stays in the input's units. `names` label errors. Returns the aligned
/// shapes (for `None`, copies of the inputs).
pub fn generalised_procrustes(
    shapes: &[Vec<[f64; 3]>],
    kind: Alignment,
    names: &[String],
) -> Result<Vec<Vec<[f64; 3]>>, BuildError> {
    if kind == Alignment::None || shapes.is_empty() {
        return Ok(shapes.to_vec());
    }
    let label = |i: usize| {
        names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("shape {i}"))
    };
    let target_size = shapes.iter().map(|s| centroid_size(s)).sum::<f64>() / shapes.len() as f64;
    let c0 = centroid(&shapes[0]);
    let mut reference: Vec<[f64; 3]> = shapes[0]
        .iter()
        .map(|p| [p[0] - c0[0], p[1] - c0[1], p[2] - c0[2]])
        .collect();
    if kind == Alignment::Similarity {
        let s0 = centroid_size(&reference);
        if s0.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(BuildError::Degenerate { name: label(0) });
        }
        reference
            .iter_mut()
            .for_each(|p| *p = p.map(|x| x * target_size / s0));
    }
    // GPA converges linearly and fast (a handful of iterations for shapes this
    // similar); the cap only guards against pathological input.
    for _ in 0..100 {
        let aligned = shapes
            .iter()
            .enumerate()
            .map(|(i, s)| procrustes(s, &reference, kind, &label(i)).map(|t| t.apply_all(s)))
            .collect::<Result<Vec<_>, _>>()?;
        let mut mean = mean_shape(&aligned);
        let pin = procrustes(&mean, &reference, Alignment::Rigid, "mean shape")?;
        mean = pin.apply_all(&mean);
        if kind == Alignment::Similarity {
            let c = centroid(&mean);
            let s = centroid_size(&mean);
            mean.iter_mut()
                .for_each(|p| *p = std::array::from_fn(|k| (p[k] - c[k]) * target_size / s));
        }
        let change = mean
            .iter()
            .zip(&reference)
            .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>())
            .sum::<f64>()
            .sqrt();
        reference = mean;
        // Converged when the reference moves by rounding error relative to its size.
        if change <= 1e-13 * target_size.max(f64::MIN_POSITIVE) * (shapes[0].len() as f64).sqrt() {
            break;
        }
    }
    // Final pass against the converged reference.
    shapes
        .iter()
        .enumerate()
        .map(|(i, s)| procrustes(s, &reference, kind, &label(i)).map(|t| t.apply_all(s)))
        .collect()
}

/// The vertex-wise mean of shapes with equal vertex counts.
pub(crate) fn mean_shape(shapes: &[Vec<[f64; 3]>]) -> Vec<[f64; 3]> {
    let n = shapes.first().map_or(0, Vec::len);
    let m = shapes.len().max(1) as f64;
    let mut mean = vec![[0.0; 3]; n];
    for s in shapes {
        for (acc, p) in mean.iter_mut().zip(s) {
            for k in 0..3 {
                acc[k] += p[k];
            }
        }
    }
    mean.iter_mut().for_each(|p| *p = p.map(|x| x / m));
    mean
}
