//! `overlays/` (feature `overlays`): for every fitted row, the fit drawn over its photo, and
//! a contact sheet of the worst fits.
//!
//! An overlay shows the photo (or, where none is found, a plain canvas of the image's size),
//! the fitted mesh shaded and half transparent in the fitted pose with its vertices exactly
//! where `projected.npy` puts them, the input landmarks (green rings), the fitted ones (red
//! discs), the residual between them (yellow) and a caption: image name, f, pitch, yaw, roll,
//! RMSE. The photo of a `cat9` row is `NAME.jpg` beside `NAME.jpg.cat`; for `csv` and
//! `cafm15` it is the `image` column joined to the images folder
//! ([`crate::RunOptions::images`]). A photo that is missing or unreadable gives a canvas and a
//! warning, never a failed row.

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use cafm_camera::{EulerAngles, ImageFrame, WeakPerspective};
use cafm_fit::FitResult;
use cafm_model::{LandmarkScheme, MorphableModel};
use cafm_render::{
    Image, LandmarkStyle, Layer, MeshStyle, RenderError, Rgb, ScreenMesh, draw_caption,
    draw_landmarks, draw_text,
};

use crate::error::DatasetError;
use crate::input::{InputFormat, InputRow};
use crate::options::OverlayFormat;

/// The JPEG quality of overlays drawn on photos with [`OverlayFormat::Jpeg`]: fixed, so a
/// run's bytes are the same every time; at 85 the landmark markers and the caption stay
/// sharp to the eye.
pub const OVERLAY_JPEG_QUALITY: u8 = 85;

/// The contact sheet's file name inside [`crate::OVERLAYS_DIR`].
pub const CONTACT_SHEET_FILE: &str = "contact_sheet.png";
/// At most this many thumbnails on the contact sheet (the worst RMSE first).
pub const CONTACT_SHEET_MAX: usize = 64;

/// Opacity of the mesh over the photo.
const MESH_OPACITY: f64 = 0.5;
/// The mesh's surface colour: a pale blue that stands out on fur of any colour. Back faces
/// are drawn (darker): the CAFM mesh is an open mask, and under a large yaw its far side
/// shows its inside; culling it would hide part of where the fit puts the mesh.
const MESH_STYLE: MeshStyle = MeshStyle {
    albedo: Rgb([175, 215, 255]),
    ambient: 0.25,
    cull_back_faces: false,
    wireframe: None,
};
/// The canvas drawn where no photo is found.
pub const CANVAS_COLOR: Rgb = Rgb([48, 48, 56]);
/// Thumbnail box on the contact sheet.
const THUMB_W: u32 = 240;
const THUMB_H: u32 = 180;
const LABEL_H: u32 = 34;
const SHEET_COLUMNS: usize = 8;
/// Largest canvas side made from landmark extents (a bogus landmark must not allocate
/// gigabytes).
const MAX_CANVAS_SIDE: f64 = 4096.0;

/// The numbers an overlay's caption shows.
#[derive(Debug, Clone, Copy)]
pub struct OverlayCaption<'a> {
    /// The image name (the row's `image`).
    pub image: &'a str,
    /// The camera's scale f (eq. 3).
    pub scale: f64,
    /// The fitted rotation's angles, degrees.
    pub angles: EulerAngles,
    /// Landmark RMSE in pixels.
    pub rmse: f64,
}

/// Everything one overlay draws, in image pixels (x right, y down).
#[derive(Debug, Clone, Copy)]
pub struct OverlayScene<'a> {
    /// The caption.
    pub caption: OverlayCaption<'a>,
    /// The row's image height, if known (the canvas height when there is no photo).
    pub height: Option<f64>,
    /// Input landmarks (`None` = missing).
    pub input: &'a [Option<[f64; 2]>],
    /// Fitted landmarks, one per input landmark.
    pub fitted: &'a [[f64; 2]],
    /// Per vertex `[x, y, depth]`: x and y as in `projected.npy`, depth growing towards the
    /// viewer (the posed frame's z, `f·(R·X)_z`).
    pub vertices: &'a [[f64; 3]],
    /// The mesh's triangles.
    pub triangles: &'a [[u32; 3]],
}

/// The fitted shape's vertices in overlay coordinates: `frame.to_pixel(camera.project(v))`
/// (bit for bit what `projected.npy` holds) and the posed depth.
pub fn overlay_vertices(
    shape: &[[f64; 3]],
    camera: &WeakPerspective,
    frame: &ImageFrame,
) -> Vec<[f64; 3]> {
    shape
        .iter()
        .map(|&v| {
            let p = frame.to_pixel(camera.project(v));
            [p[0], p[1], camera.posed(v)[2]]
        })
        .collect()
}

/// The canvas size for a scene without a photo: the row's height (else the landmarks'
/// lowest point plus a margin) and the landmarks' rightmost point plus a margin, each side
/// between 64 and 4096 pixels; the margin is a quarter of the landmarks' extent (at least
/// 20 px), as a head reaches past its ears and cheeks.
pub fn canvas_size(scene: &OverlayScene<'_>) -> (u32, u32) {
    let points = scene.input.iter().flatten().chain(scene.fitted.iter());
    let (mut max_x, mut max_y) = (0.0f64, 0.0f64);
    let (mut min_x, mut min_y) = (f64::INFINITY, f64::INFINITY);
    for p in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
        max_x = max_x.max(p[0]);
        max_y = max_y.max(p[1]);
        min_x = min_x.min(p[0]);
        min_y = min_y.min(p[1]);
    }
    let margin = |lo: f64, hi: f64| (0.25 * (hi - lo.min(hi))).max(20.0);
    let side = |v: f64| v.clamp(64.0, MAX_CANVAS_SIDE).ceil() as u32;
    let w = side(max_x + margin(min_x, max_x));
    let h = match scene.height {
        Some(h) if h.is_finite() && h > 0.0 => side(h),
        _ => side(max_y + margin(min_y, max_y)),
    };
    (w, h)
}

/// Draws one overlay: over `photo`, or over a [`canvas_size`] canvas when `None`.
pub fn draw_overlay(photo: Option<Image>, scene: &OverlayScene<'_>) -> Result<Image, RenderError> {
    let mut img = match photo {
        Some(p) => p,
        None => {
            let (w, h) = canvas_size(scene);
            Image::new(w, h, CANVAS_COLOR)?
        }
    };
    let (w, h) = (img.width(), img.height());
    let mut layer = Layer::new(w, h);
    layer.draw_mesh(
        &ScreenMesh {
            vertices: scene.vertices,
            triangles: scene.triangles,
        },
        &MESH_STYLE,
    )?;
    layer.composite_over(&mut img, MESH_OPACITY);
    let c = &scene.caption;
    let size = (h as f64 / 30.0).clamp(11.0, 24.0);
    let a = c.angles;
    let lines = [
        c.image.to_string(),
        format!("f {:.3}  RMSE {:.2} px", c.scale, c.rmse),
        format!(
            "pitch {:.1}°  yaw {:.1}°  roll {:.1}°",
            a.pitch, a.yaw, a.roll
        ),
    ];
    let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
    draw_caption(&mut img, 0.0, 0.0, size, &lines);
    // Landmarks last, over the caption too: every fitted landmark pixel shows its colour.
    draw_landmarks(
        &mut img,
        scene.input,
        scene.fitted,
        &LandmarkStyle::for_height(h),
    );
    Ok(img)
}

/// Where a row's photo should be: `NAME.jpg` beside `NAME.jpg.cat` for `cat9`, the `image`
/// column under `images` for `csv` and `cafm15` (`None` without `images`).
pub(crate) fn photo_path(
    row: &InputRow,
    format: InputFormat,
    images: Option<&Path>,
) -> Option<PathBuf> {
    match format {
        InputFormat::Cat9 => {
            let file = row.file.to_string_lossy();
            file.strip_suffix(".cat").map(PathBuf::from)
        }
        _ => images.map(|dir| dir.join(&row.image)),
    }
}

/// A photo that could not be used: the file and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct PhotoProblem {
    pub(crate) file: PathBuf,
    pub(crate) reason: String,
}

/// Reads and decodes a photo; a missing, truncated or non-image file is a [`PhotoProblem`].
pub(crate) fn load_photo(path: &Path, height: Option<f64>) -> Result<Image, PhotoProblem> {
    let problem = |reason: String| PhotoProblem {
        file: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| problem(format!("photo not read: {e}")))?;
    let img = Image::decode(&bytes).map_err(|e| problem(format!("photo not decoded: {e}")))?;
    if let Some(h) = height
        && (h - img.height() as f64).abs() > 0.5
    {
        return Err(problem(format!(
            "photo is {}×{} but the row's image height is {h}: landmarks would not line up",
            img.width(),
            img.height()
        )));
    }
    Ok(img)
}

/// What one row's overlay leaves for the run: its thumbnail for the contact sheet and the
/// photo problem, if any.
pub(crate) struct RowOverlay {
    pub(crate) name: String,
    pub(crate) rmse: f64,
    pub(crate) thumbnail: Image,
    pub(crate) problem: Option<PhotoProblem>,
}

/// Where a run's overlays go and where their photos come from.
pub(crate) struct OverlayTarget {
    /// The run's temporary overlays folder.
    pub(crate) dir: PathBuf,
    pub(crate) format: InputFormat,
    pub(crate) images: Option<PathBuf>,
    /// The file format of overlays drawn on a photo.
    pub(crate) encoding: OverlayFormat,
}

impl OverlayTarget {
    /// Draws and writes one fitted row's overlay.
    #[allow(
        clippy::too_many_arguments,
        reason = "one call site, everything a row has"
    )]
    pub(crate) fn row(
        &self,
        row: &InputRow,
        name: &str,
        input: &[Option<[f64; 2]>],
        fit: &FitResult,
        shape: &[[f64; 3]],
        model: &MorphableModel,
        scheme: &LandmarkScheme,
        frame: &ImageFrame,
    ) -> Result<RowOverlay, DatasetError> {
        let fitted: Vec<[f64; 2]> = fit
            .landmarks(model, scheme)?
            .into_iter()
            .map(|p| frame.to_pixel(p))
            .collect();
        let vertices = overlay_vertices(shape, &fit.camera, frame);
        let scene = OverlayScene {
            caption: OverlayCaption {
                image: &row.image,
                scale: fit.camera.scale,
                angles: fit.angles,
                rmse: fit.rmse,
            },
            height: row.height,
            input,
            fitted: &fitted,
            vertices: &vertices,
            triangles: model.triangles(),
        };
        let photo = photo_path(row, self.format, self.images.as_deref());
        let mut out = write_row_overlay(&self.dir, name, photo, &scene, self.encoding)?;
        out.rmse = fit.rmse;
        Ok(out)
    }
}

/// Writes the contact sheet into the run's temporary overlays folder.
pub(crate) fn write_contact_sheet(dir: &Path, sheet: ContactSheet) -> Result<(), DatasetError> {
    let path = dir.join(CONTACT_SHEET_FILE);
    let err = |source: RenderError| DatasetError::Render {
        path: path.clone(),
        what: "contact sheet",
        source,
    };
    let png = sheet.render().map_err(err)?.encode_png().map_err(err)?;
    write_png(&path, &png)
}

/// Writes a picture (PNG or JPEG bytes) into the generation's overlays or textures folder
/// atomically (`cafm-atomic`), as meshes are; the folder is fsynced once when the run is
/// published.
pub(crate) fn write_png(path: &Path, png: &[u8]) -> Result<(), DatasetError> {
    use std::io::Write as _;
    let mut f = cafm_atomic::AtomicFile::create(path)?;
    f.write_all(png).map_err(|e| DatasetError::io(path, e))?;
    Ok(f.commit_without_dir_sync()?)
}

/// Draws a row's overlay and writes `dir/NAME.png`, or `dir/NAME.jpg` when it is drawn on
/// a photo and `encoding` is JPEG (a blank canvas stays PNG: flat colour and thin lines
/// are what JPEG blurs and PNG packs small). `dir` is the overlays folder of the run's
/// generation, published as a whole at the end.
pub(crate) fn write_row_overlay(
    dir: &Path,
    name: &str,
    photo: Option<PathBuf>,
    scene: &OverlayScene<'_>,
    encoding: OverlayFormat,
) -> Result<RowOverlay, DatasetError> {
    let (photo, problem) = match photo.map(|p| load_photo(&p, scene.height)) {
        Some(Ok(img)) => (Some(img), None),
        Some(Err(problem)) => (None, Some(problem)),
        None => (None, None),
    };
    let jpeg = photo.is_some() && encoding == OverlayFormat::Jpeg;
    let path = dir.join(format!("{name}.{}", if jpeg { "jpg" } else { "png" }));
    let render_err = |source: RenderError| DatasetError::Render {
        path: path.clone(),
        what: "overlay",
        source,
    };
    let img = draw_overlay(photo, scene).map_err(render_err)?;
    let bytes = if jpeg {
        img.encode_jpeg(OVERLAY_JPEG_QUALITY)
    } else {
        img.encode_png()
    }
    .map_err(render_err)?;
    write_png(&path, &bytes)?;
    Ok(RowOverlay {
        name: name.to_string(),
        rmse: f64::NAN,
        thumbnail: thumbnail(&img).map_err(render_err)?,
        problem,
    })
}

/// The picture scaled to fit the contact sheet's thumbnail box, aspect kept.
fn thumbnail(img: &Image) -> Result<Image, RenderError> {
    let s = (THUMB_W as f64 / img.width() as f64).min(THUMB_H as f64 / img.height() as f64);
    let w = ((img.width() as f64 * s).round() as u32).clamp(1, THUMB_W);
    let h = ((img.height() as f64 * s).round() as u32).clamp(1, THUMB_H);
    img.downscaled(w, h)
}

struct SheetEntry {
    row: u64,
    name: String,
    rmse: f64,
    thumbnail: Image,
}

/// The worst-fitted rows' thumbnails, kept in bounded memory while a run streams.
#[derive(Default)]
pub(crate) struct ContactSheet {
    entries: Vec<SheetEntry>,
}

/// Worst RMSE first; ties (and NaN, last) in input order, so the sheet is deterministic.
fn worst_first(a: &SheetEntry, b: &SheetEntry) -> Ordering {
    b.rmse.total_cmp(&a.rmse).then(a.row.cmp(&b.row))
}

impl ContactSheet {
    /// Offers one fitted row (0-based output row `row`); only the [`CONTACT_SHEET_MAX`]
    /// worst are kept.
    pub(crate) fn push(&mut self, row: u64, overlay: RowOverlay) {
        let rmse = overlay.rmse;
        self.entries.push(SheetEntry {
            row,
            name: overlay.name,
            rmse: if rmse.is_nan() {
                f64::NEG_INFINITY
            } else {
                rmse
            },
            thumbnail: overlay.thumbnail,
        });
        if self.entries.len() >= 2 * CONTACT_SHEET_MAX {
            self.entries.sort_by(worst_first);
            self.entries.truncate(CONTACT_SHEET_MAX);
        }
    }

    /// The sheet: up to 64 thumbnails, 8 a row, worst RMSE first, each labelled with its
    /// name and RMSE.
    pub(crate) fn render(mut self) -> Result<Image, RenderError> {
        self.entries.sort_by(worst_first);
        self.entries.truncate(CONTACT_SHEET_MAX);
        let n = self.entries.len();
        if n == 0 {
            let mut img = Image::new(THUMB_W, THUMB_H, CANVAS_COLOR)?;
            draw_text(&mut img, 10.0, 10.0, 14.0, "no fitted rows", Rgb::WHITE);
            return Ok(img);
        }
        let cols = n.min(SHEET_COLUMNS);
        let rows = n.div_ceil(cols);
        let (cw, ch) = (THUMB_W + 4, THUMB_H + LABEL_H + 4);
        let mut sheet = Image::new(cols as u32 * cw, rows as u32 * ch, Rgb([20, 20, 24]))?;
        for (i, e) in self.entries.iter().enumerate() {
            let x = (i % cols) as u32 * cw + 2;
            let y = (i / cols) as u32 * ch + 2;
            let t = &e.thumbnail;
            sheet.blit(
                t,
                (x + (THUMB_W - t.width()) / 2) as i64,
                (y + (THUMB_H - t.height()) / 2) as i64,
            );
            let name: String = if e.name.chars().count() > 32 {
                let tail: String = e.name.chars().rev().take(31).collect();
                format!("…{}", tail.chars().rev().collect::<String>())
            } else {
                e.name.clone()
            };
            let ty = (y + THUMB_H + 2) as f64;
            draw_text(&mut sheet, x as f64 + 2.0, ty, 12.0, &name, Rgb::WHITE);
            let rmse = format!("#{}  RMSE {:.2} px", i + 1, e.rmse);
            draw_text(
                &mut sheet,
                x as f64 + 2.0,
                ty + 15.0,
                12.0,
                &rmse,
                Rgb([255, 220, 120]),
            );
        }
        Ok(sheet)
    }
}
