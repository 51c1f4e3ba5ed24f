//! What a run is asked to do: the optional outputs, the scheme choice and the options, and
//! the progress it reports.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use cafm_fit::FitOptions;
use cafm_mesh::MeshFormat;

use crate::error::DatasetError;
use crate::input::InputFormat;

/// The optional outputs of a run; `params.csv` and `summary.json` are always written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// `projected.npy`: every vertex of the fitted shape in image pixels.
    pub projected: bool,
    /// `fitted_landmarks.csv`: every scheme landmark's fitted position in pixels.
    pub landmarks: bool,
    /// The reference's arrays (`Scaler.npy`, …, `transformed_Shape.npy`).
    pub cafm: bool,
    /// One mesh per fitted row in `meshes/`, in this format.
    pub meshes: Option<MeshFormat>,
    /// `vertex_sigma.npy` (rows, n): each vertex's RMS posterior sd (model units, Laplace,
    /// 1 px landmark noise), and sd columns of f and the angles in `params.csv`.
    pub uncertainty: bool,
    /// `overlays/NAME.png` per fitted row and `overlays/contact_sheet.png` (feature `overlays`).
    pub overlays: bool,
    /// `textures/NAME.png` per fitted row, and textured meshes (feature `texture`).
    pub texture: bool,
}

impl Default for Outputs {
    /// `params,cafm`.
    fn default() -> Self {
        Self {
            projected: false,
            landmarks: false,
            cafm: true,
            meshes: None,
            uncertainty: false,
            overlays: false,
            texture: false,
        }
    }
}

impl Outputs {
    /// Only `params.csv` and `summary.json`.
    pub const PARAMS_ONLY: Outputs = Outputs {
        projected: false,
        landmarks: false,
        cafm: false,
        meshes: None,
        uncertainty: false,
        overlays: false,
        texture: false,
    };

    pub(crate) fn needs_shape(&self) -> bool {
        self.projected || self.cafm || self.meshes.is_some() || self.overlays || self.texture
    }
}

impl FromStr for Outputs {
    type Err = DatasetError;
    /// A comma list of `params`, `projected`, `landmarks`, `cafm`, `uncertainty`, `meshes-obj`,
    /// `meshes-ply`, `meshes-glb`, `overlays`, `texture` (`params` is implied).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut o = Outputs::PARAMS_ONLY;
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let mesh = |f| {
                if o.meshes.is_some_and(|m| m != f) {
                    Err(DatasetError::TwoMeshOutputs)
                } else {
                    Ok(Some(f))
                }
            };
            match item {
                "params" => {}
                "projected" => o.projected = true,
                "landmarks" => o.landmarks = true,
                "cafm" => o.cafm = true,
                "uncertainty" => o.uncertainty = true,
                "meshes-obj" => o.meshes = mesh(MeshFormat::Obj)?,
                "meshes-ply" => o.meshes = mesh(MeshFormat::PlyBinary)?,
                "meshes-glb" => o.meshes = mesh(MeshFormat::Glb)?,
                "overlays" if cfg!(feature = "overlays") => o.overlays = true,
                "overlays" => return Err(DatasetError::OverlaysNotBuilt),
                "texture" if cfg!(feature = "texture") => o.texture = true,
                "texture" => return Err(DatasetError::TextureNotBuilt),
                _ => {
                    return Err(DatasetError::UnknownOutput {
                        name: item.to_string(),
                    });
                }
            }
        }
        Ok(o)
    }
}

impl fmt::Display for Outputs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("params")?;
        for (on, name) in [
            (self.projected, "projected"),
            (self.landmarks, "landmarks"),
            (self.cafm, "cafm"),
            (self.uncertainty, "uncertainty"),
        ] {
            if on {
                write!(f, ",{name}")?;
            }
        }
        match self.meshes {
            Some(MeshFormat::Obj) => f.write_str(",meshes-obj"),
            Some(MeshFormat::Glb) => f.write_str(",meshes-glb"),
            Some(_) => f.write_str(",meshes-ply"),
            None => Ok(()),
        }?;
        if self.overlays {
            f.write_str(",overlays")?;
        }
        if self.texture {
            f.write_str(",texture")?;
        }
        Ok(())
    }
}

pub(crate) fn mesh_extension(format: MeshFormat) -> &'static str {
    match format {
        MeshFormat::Obj => "obj",
        MeshFormat::Glb => "glb",
        _ => "ply",
    }
}

/// Which landmark scheme to fit with.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum SchemeChoice {
    /// The input format's default (`cafm13` for cafm15, `cat9` for cat9, the header's for csv).
    #[default]
    Default,
    /// A scheme the model carries, by name.
    Named(String),
    /// A scheme file (JSON or TOML, see `LandmarkScheme::read`).
    File(PathBuf),
}

impl SchemeChoice {
    /// `cafm13`/`cat9`/any bare name is a model scheme; anything with a path separator or a
    /// `.json`/`.toml` extension is a file.
    pub fn parse(s: &str) -> Self {
        let p = Path::new(s);
        let is_file =
            s.contains(['/', '\\']) || p.extension().is_some_and(|e| e == "json" || e == "toml");
        if is_file {
            Self::File(p.to_path_buf())
        } else {
            Self::Named(s.to_string())
        }
    }
}

/// Everything a run needs besides the model.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The landmark file or folder.
    pub landmarks: PathBuf,
    /// Its format; `None` detects it ([`InputFormat::detect`]).
    pub format: Option<InputFormat>,
    /// The scheme.
    pub scheme: SchemeChoice,
    /// The output folder (created if needed).
    pub out: PathBuf,
    /// Fitting options (method, λ, iterations).
    pub fit: FitOptions,
    /// Worker threads; `None` uses every core. More than the input's rows, or than 4 per
    /// core of the machine, are not started ([`crate::Job::threads_asked`] says so).
    pub threads: Option<usize>,
    /// Optional outputs.
    pub outputs: Outputs,
    /// Fallback image height in pixels for the y flip.
    pub image_height: Option<f64>,
    /// The folder of photos for `overlays` of `csv` and `cafm15` input (joined with the
    /// `image` column); `cat9` photos are found beside their `.jpg.cat` files.
    pub images: Option<PathBuf>,
    /// A column of a `csv` input: rows sharing this column's value are fitted
    /// with one shape and a camera each (eq. 8 summed over them, λ once); see the crate docs.
    /// Needs `Method::Exact` and the squared loss.
    pub group_by: Option<String>,
    /// The side of each texture of the `texture` output, in texels (512 to 8192; default
    /// 1024).
    pub texture_size: u32,
    /// With a robust `fit.loss` (Huber, Cauchy, Geman–McClure): replace its scale by one
    /// chosen from the data. A first pass fits every row with the squared loss, the noise σ̂ is estimated
    /// from their residuals ([`cafm_fit::Fitter::estimate_noise`]: the MAD of the
    /// studentised residuals) and the run uses the scale 3σ̂ (5σ̂ for Geman–McClure)
    /// ([`cafm_fit::NoiseEstimate::loss_scale`]); `summary.json` records it. The input is
    /// read twice, so it must be a file or a folder (not a pipe); at most
    /// [`crate::NOISE_MAX_ROWS`] rows enter the estimate. Ignored for the squared loss.
    pub auto_loss_scale: bool,
    /// Check each fitted row for swapped labels: refit it under each mirror hypothesis of
    /// the scheme's symmetric pairs (eyes swapped, ears swapped, the whole face mirrored,
    /// [`cafm_fit::Fitter::check_swaps`]) and list in `swaps.csv` the rows whose best
    /// swapped fit has an objective below [`cafm_fit::SWAP_RATIO`] times their own. A row's
    /// fit is never replaced. The pairs come from the scheme file (`pairs`) or, for
    /// `cafm13` and `cat9`, the built-in ones.
    pub check_swaps: bool,
    /// The picture format of each row's overlay drawn on its photo (`overlays` output);
    /// rows drawn on a blank canvas and the contact sheet are always PNG.
    pub overlay_format: OverlayFormat,
}

/// The file format of an overlay drawn on a photo ([`RunOptions::overlay_format`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OverlayFormat {
    /// Lossless PNG (`overlays/NAME.png`).
    #[default]
    Png,
    /// JPEG at a fixed quality ([`crate::OVERLAY_JPEG_QUALITY`]; `overlays/NAME.jpg`), the
    /// format of the photos themselves and several times smaller than PNG for them.
    Jpeg,
}

impl OverlayFormat {
    /// The accepted names, in order: `png`, `jpeg`.
    pub const NAMES: [&'static str; 2] = ["png", "jpeg"];

    /// The name (`png`, `jpeg`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Jpeg => "jpeg",
        }
    }
}

impl fmt::Display for OverlayFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for OverlayFormat {
    type Err = DatasetError;
    /// `png` or `jpeg` (`jpg` is accepted too).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "png" => Ok(Self::Png),
            "jpeg" | "jpg" => Ok(Self::Jpeg),
            _ => Err(DatasetError::UnknownOverlayFormat {
                name: s.to_string(),
            }),
        }
    }
}

impl RunOptions {
    /// The defaults of `cargo xtask fit-dataset` for `landmarks`: detected format, the format's
    /// scheme, `out/`, `Exact` with the model's λ, every core, `params,cafm`.
    pub fn new(landmarks: impl Into<PathBuf>) -> Self {
        Self {
            landmarks: landmarks.into(),
            format: None,
            scheme: SchemeChoice::Default,
            out: PathBuf::from("out"),
            fit: FitOptions::default(),
            threads: None,
            outputs: Outputs::default(),
            image_height: None,
            images: None,
            group_by: None,
            texture_size: 1024,
            auto_loss_scale: false,
            check_swaps: false,
            overlay_format: OverlayFormat::Png,
        }
    }
}

/// How far a run has got, reported after every chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Rows processed so far.
    pub rows: u64,
    /// All rows, when known in advance (a cat9 folder).
    pub total_rows: Option<u64>,
    /// Bytes of a CSV input read so far.
    pub bytes: Option<u64>,
    /// Size of a CSV input.
    pub total_bytes: Option<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_parse_and_print_round_trip() {
        let o: Outputs = "params,projected,landmarks,cafm,meshes-glb"
            .parse()
            .unwrap();
        assert!(o.projected && o.landmarks && o.cafm);
        assert_eq!(o.meshes, Some(MeshFormat::Glb));
        assert_eq!(o.to_string(), "params,projected,landmarks,cafm,meshes-glb");
        assert_eq!(Outputs::default().to_string(), "params,cafm");
        assert_eq!("params".parse::<Outputs>().unwrap(), Outputs::PARAMS_ONLY);
        assert!(matches!(
            "params,bogus".parse::<Outputs>(),
            Err(DatasetError::UnknownOutput { name }) if name == "bogus"
        ));
        assert!(matches!(
            "meshes-obj,meshes-ply".parse::<Outputs>(),
            Err(DatasetError::TwoMeshOutputs)
        ));
    }

    #[test]
    fn scheme_choice_tells_names_from_files() {
        assert_eq!(
            SchemeChoice::parse("cat9"),
            SchemeChoice::Named("cat9".into())
        );
        assert_eq!(
            SchemeChoice::parse("my.toml"),
            SchemeChoice::File("my.toml".into())
        );
        assert_eq!(SchemeChoice::parse("a/b"), SchemeChoice::File("a/b".into()));
    }
}
