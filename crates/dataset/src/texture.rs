//! `textures/` (feature `texture`): for every fitted row, its head's texture from its photo,
//! in the model's UV atlas (`cafm-uv`, computed once per run from the mean shape), and, with
//! `meshes-glb` or `meshes-obj`, meshes that carry it.
//!
//! The photo is found as for overlays (beside a `.jpg.cat`, or the `image` column under
//! [`crate::RunOptions::images`]) and decoded with `cafm-render`'s [`Photo`]: greyscale and
//! 16-bit photos are converted (CMYK JPEGs by the decoder); a photo that is missing or
//! unreadable, or whose height disagrees with the row's, gives a texture with no
//! information (neutral grey, alpha 0) and a `warnings` entry in `summary.json`; so does an
//! EXIF orientation, which is not applied (the landmarks are on the stored pixels). Never a
//! failed row.
//!
//! Meshes with a texture are split at the atlas's seams: each atlas vertex is a copy of a
//! model vertex (positions in the model frame, normals of the unsplit surface), the
//! triangles are the model's, in its order. PLY meshes stay untextured.

use std::path::{Path, PathBuf};

use cafm_camera::WeakPerspective;
use cafm_mesh::{GlbTexture, MeshFormat, TriMesh};
use cafm_model::MorphableModel;
use cafm_render::{Image, Photo};
use cafm_texture::{Accumulator, Layout, MAX_TEXTURE_SIZE, PhotoView};
use cafm_uv::UvAtlas;

use crate::error::DatasetError;
use crate::input::{InputFormat, InputRow};
use crate::overlay::{PhotoProblem, photo_path};

/// The default texture side, texels ([`crate::RunOptions::texture_size`]).
pub const DEFAULT_TEXTURE_SIZE: u32 = 1024;
/// The smallest texture side a run makes.
pub const MIN_RUN_TEXTURE_SIZE: u32 = 512;
/// The memory a run's textures may take (the atlas at the texture size, and per worker a
/// texture in the making and its photo): 2 GiB. A run that would need more is refused
/// before any work.
pub const TEXTURE_MEMORY_BUDGET: u64 = 2 << 30;
/// The photo memory counted per worker: an 8-megapixel RGB photo.
const PHOTO_BYTES: u64 = 3 * 8_000_000;

/// Refuses a texture size outside `512..=8192`, or one whose memory for `workers` workers
/// exceeds [`TEXTURE_MEMORY_BUDGET`].
pub(crate) fn check_texture_size(size: u32, workers: usize) -> Result<(), DatasetError> {
    if !(MIN_RUN_TEXTURE_SIZE..=MAX_TEXTURE_SIZE).contains(&size) {
        return Err(DatasetError::TextureSize {
            size,
            min: MIN_RUN_TEXTURE_SIZE,
            max: MAX_TEXTURE_SIZE,
        });
    }
    let needed =
        Layout::bytes(size) + workers as u64 * (Layout::bytes_per_texture(size) + PHOTO_BYTES);
    if needed > TEXTURE_MEMORY_BUDGET {
        return Err(DatasetError::TextureMemory {
            size,
            workers,
            needed,
            budget: TEXTURE_MEMORY_BUDGET,
        });
    }
    Ok(())
}

/// The model's atlas at the run's texture size, made once.
pub(crate) fn prepare_layout(model: &MorphableModel, size: u32) -> Result<Layout, DatasetError> {
    let mean = model.mean().to_vec();
    let atlas = UvAtlas::unwrap(&TriMesh {
        positions: mean.clone(),
        triangles: model.triangles().to_vec(),
    })
    .map_err(|e| DatasetError::Texture {
        message: e.to_string(),
    })?;
    Layout::new(&atlas, &mean, size).map_err(|e| DatasetError::Texture {
        message: e.to_string(),
    })
}

/// Where a run's textures go, the layout, and where photos come from.
pub(crate) struct TextureTarget {
    pub(crate) dir: PathBuf,
    pub(crate) layout: Layout,
    pub(crate) format: InputFormat,
    pub(crate) images: Option<PathBuf>,
}

/// What one row's texture leaves: the PNG (for its mesh) and the photo's problems.
pub(crate) struct RowTexture {
    pub(crate) png: Vec<u8>,
    pub(crate) problems: Vec<PhotoProblem>,
}

/// Reads and decodes a photo for texturing: `Ok((image, notes as problems))`, or the
/// problem that made it unusable.
pub(crate) fn load_texture_photo(
    path: &Path,
    height: Option<f64>,
) -> Result<(Image, Vec<PhotoProblem>), PhotoProblem> {
    let problem = |reason: String| PhotoProblem {
        file: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| problem(format!("photo not read: {e}")))?;
    let photo = Photo::decode(&bytes).map_err(|e| problem(format!("photo not decoded: {e}")))?;
    if let Some(h) = height
        && (h - f64::from(photo.image.height())).abs() > 0.5
    {
        return Err(problem(format!(
            "photo is {}×{} but the row's image height is {h}: landmarks would not line up",
            photo.image.width(),
            photo.image.height()
        )));
    }
    let notes = photo
        .notes
        .iter()
        .map(|n| problem(format!("texture: {}", n.describe())))
        .collect();
    Ok((photo.image, notes))
}

impl TextureTarget {
    /// A row's photo, if found and decoded, and its problems.
    pub(crate) fn photo(&self, row: &InputRow) -> (Option<Image>, Vec<PhotoProblem>) {
        let Some(path) = photo_path(row, self.format, self.images.as_deref()) else {
            let file = PathBuf::from(&row.image);
            let reason = "texture: no photo (give the images folder)".to_string();
            return (None, vec![PhotoProblem { file, reason }]);
        };
        match load_texture_photo(&path, row.height) {
            Ok((img, notes)) => (Some(img), notes),
            Err(p) => (None, vec![p]),
        }
    }

    /// Adds a fitted photo to a texture in the making.
    pub(crate) fn add(
        &self,
        acc: &mut Accumulator,
        shape: &[[f64; 3]],
        camera: &WeakPerspective,
        photo: &Image,
    ) -> Result<(), DatasetError> {
        acc.add(
            &self.layout,
            &PhotoView {
                shape,
                camera,
                photo,
            },
        )
        .map_err(|e| DatasetError::Texture {
            message: e.to_string(),
        })?;
        Ok(())
    }

    /// Finishes a texture and writes `textures/NAME.png`; returns the PNG.
    pub(crate) fn write(&self, name: &str, acc: &Accumulator) -> Result<Vec<u8>, DatasetError> {
        let path = self.dir.join(format!("{name}.png"));
        let texture = acc
            .finish(&self.layout)
            .map_err(|e| DatasetError::Texture {
                message: e.to_string(),
            })?;
        let png = texture
            .image
            .encode_png()
            .map_err(|source| DatasetError::Render {
                path: path.clone(),
                what: "texture",
                source,
            })?;
        crate::overlay::write_png(&path, &png)?;
        Ok(png)
    }

    /// One row's texture from its photo, written to `textures/NAME.png`.
    pub(crate) fn row(
        &self,
        row: &InputRow,
        name: &str,
        shape: &[[f64; 3]],
        camera: &WeakPerspective,
    ) -> Result<RowTexture, DatasetError> {
        let (photo, problems) = self.photo(row);
        let mut acc = Accumulator::new(&self.layout);
        if let Some(photo) = &photo {
            self.add(&mut acc, shape, camera, photo)?;
        }
        let png = self.write(name, &acc)?;
        Ok(RowTexture { png, problems })
    }

    /// Writes a row's mesh split at the atlas's seams with its texture (GLB embeds it; OBJ
    /// gets `NAME.mtl` and `NAME.png` beside it). PLY is written untextured.
    pub(crate) fn write_mesh(
        &self,
        path: &Path,
        mesh: &TriMesh,
        format: MeshFormat,
        png: &[u8],
    ) -> Result<(), DatasetError> {
        let atlas = self.layout.atlas();
        let normals = atlas.split(&cafm_mesh::vertex_normals(mesh));
        let split = TriMesh {
            positions: atlas.split(&mesh.positions),
            triangles: atlas.triangles.clone(),
        };
        match format {
            MeshFormat::Glb => {
                let tex = GlbTexture {
                    uv: &atlas.uv,
                    png,
                    normals: Some(&normals),
                };
                Ok(cafm_mesh::write_glb_textured(path, &split, &tex)?)
            }
            MeshFormat::Obj => Ok(cafm_mesh::write_obj_textured(path, &split, &atlas.uv, png)?),
            _ => crate::output::write_mesh(path, mesh, format, None),
        }
    }
}
