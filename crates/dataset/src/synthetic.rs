//! Synthetic landmark rows with known truth, for tests, benchmarks and demos: α drawn from the
//! model, a random weak-perspective pose, landmarks projected (eq. 3), flipped to pixels
//! (`y_pixel = H − y`) and perturbed with Gaussian noise.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use cafm_camera::{EulerAngles, ImageFrame, Rotation, WeakPerspective};
use cafm_model::{LandmarkScheme, MorphableModel, Spread};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::error::DatasetError;
use crate::input::{CAFM15_PAIRS, InputFormat, csv_landmark_columns};
use crate::output::{push_field, push_num};

/// How [`synthetic_rows`] draws its rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticSpec {
    /// Number of rows.
    pub rows: usize,
    /// Seed of every random choice: the same seed gives the same rows.
    pub seed: u64,
    /// Standard deviation of the pixel noise added to each coordinate.
    pub noise_px: f64,
    /// Image height (and width) H in pixels.
    pub image_height: f64,
    /// How α is drawn ([`MorphableModel::sample`]).
    pub spread: Spread,
    /// Probability that a landmark is left out (missing); at least 5 stay present.
    pub missing_probability: f64,
}

impl Default for SyntheticSpec {
    /// 100 rows, seed 0, 0.5 px noise, 512 px images, isotropic α spread 1/√50, nothing missing.
    fn default() -> Self {
        Self {
            rows: 100,
            seed: 0,
            noise_px: 0.5,
            image_height: 512.0,
            spread: Spread::Isotropic(1.0 / 50f64.sqrt()),
            missing_probability: 0.0,
        }
    }
}

/// One synthetic row and the truth it was made from.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticRow {
    /// `synth_000000.jpg`, numbered from 0.
    pub image: String,
    /// The true coefficients.
    pub alpha: Vec<f64>,
    /// The true camera (y-up frame).
    pub camera: WeakPerspective,
    /// Image height H used for the pixel flip.
    pub image_height: f64,
    /// Observed landmark positions in pixels (y down), noise included; `None` = missing.
    pub pixels: Vec<Option<[f64; 2]>>,
}

/// An iterator of seeded synthetic rows for `scheme` on `model`: pitch and roll uniform in
/// ±15°, yaw in ±30°, the face's landmarks spanning 30–45 % of the image, centred within ±10 %.
pub fn synthetic_rows<'a>(
    model: &'a MorphableModel,
    scheme: &'a LandmarkScheme,
    spec: SyntheticSpec,
) -> Result<impl Iterator<Item = Result<SyntheticRow, DatasetError>> + 'a, DatasetError> {
    let mean = model.landmarks(scheme, &[])?;
    let centroid = mean
        .iter()
        .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
    let c = centroid.map(|v| v / mean.len().max(1) as f64);
    let extent = mean
        .iter()
        .map(|p| (p[0] - c[0]).abs().max((p[1] - c[1]).abs()))
        .fold(1e-9, f64::max);
    let noise =
        Normal::new(0.0, spec.noise_px.max(0.0)).map_err(|_| DatasetError::SyntheticNoise {
            noise_px: spec.noise_px,
        })?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let h = spec.image_height;
    Ok((0..spec.rows).map(move |i| {
        let alpha = model.sample(
            spec.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i as u64,
            spec.spread,
        );
        let angles = EulerAngles {
            pitch: rng.random_range(-15.0..15.0),
            yaw: rng.random_range(-30.0..30.0),
            roll: rng.random_range(-15.0..15.0),
        };
        let scale = rng.random_range(0.3..0.45) * h / (2.0 * extent);
        let rotation = Rotation::from_angles(angles);
        let rc = rotation.apply(c);
        let target = [
            rng.random_range(0.4..0.6) * h,
            rng.random_range(0.4..0.6) * h,
        ];
        let camera = WeakPerspective {
            scale,
            rotation,
            translation: [target[0] - scale * rc[0], target[1] - scale * rc[1]],
        };
        let frame = ImageFrame { height: Some(h) };
        let truth = model.landmarks(scheme, &alpha)?;
        let mut present = truth.len();
        let pixels = truth
            .iter()
            .map(|&x| {
                let p = frame.to_pixel(camera.project(x));
                let noisy = [p[0] + noise.sample(&mut rng), p[1] + noise.sample(&mut rng)];
                let drop = rng.random_bool(spec.missing_probability.clamp(0.0, 1.0));
                if drop && present > 5 {
                    present -= 1;
                    None
                } else {
                    Some(noisy)
                }
            })
            .collect();
        Ok(SyntheticRow {
            image: format!("synth_{i:06}.jpg"),
            alpha,
            camera,
            image_height: h,
            pixels,
        })
    }))
}

/// Writes rows as a `csv` (with an `image_height` column) or `cafm15` file (the scheme's m
/// landmarks as the last m of 15 pairs, the others and missing ones as `0,0`); returns the
/// number of rows written. `cat9` is not a single file and is refused.
pub fn write_synthetic(
    path: &Path,
    format: InputFormat,
    scheme: &LandmarkScheme,
    rows: impl IntoIterator<Item = Result<SyntheticRow, DatasetError>>,
) -> Result<u64, DatasetError> {
    let io = |e| DatasetError::io(path, e);
    let m = scheme.len();
    let mut header = String::from("image");
    match format {
        InputFormat::Csv => {
            for c in csv_landmark_columns(scheme) {
                header.push(',');
                header.push_str(&c);
            }
            header.push_str(",image_height");
        }
        InputFormat::Cafm15 if m <= CAFM15_PAIRS => {
            for p in 1..=CAFM15_PAIRS {
                let _ = write!(header, ",x{p},y{p}");
            }
        }
        _ => {
            return Err(DatasetError::SyntheticFormat {
                format,
                scheme: scheme.name.clone(),
            });
        }
    }
    // Atomic like every output: a failed or interrupted write leaves the old file.
    let mut w = cafm_atomic::AtomicFile::create(path)?;
    writeln!(w, "{header}").map_err(io)?;
    let mut count = 0;
    let mut line = String::new();
    for row in rows {
        let row = row?;
        line.clear();
        push_field(&mut line, &row.image);
        if format == InputFormat::Cafm15 {
            line.push_str(&",0,0".repeat(CAFM15_PAIRS - m));
        }
        for p in &row.pixels {
            match (p, format) {
                (Some(q), _) => {
                    line.push(',');
                    push_num(&mut line, q[0]);
                    line.push(',');
                    push_num(&mut line, q[1]);
                }
                (None, InputFormat::Csv) => line.push_str(",,"),
                (None, _) => line.push_str(",0,0"),
            }
        }
        if format == InputFormat::Csv {
            line.push(',');
            push_num(&mut line, row.image_height);
        }
        line.push('\n');
        w.write_all(line.as_bytes()).map_err(io)?;
        count += 1;
    }
    w.commit()?;
    Ok(count)
}
