//! `render-model`, `render-mesh` and `render-docs`: pictures of a model's components (the
//! paper's Fig. 7), of any mesh, and the README's pictures from the demo model.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use cafm::model::{MorphableModel, Spread};
use cafm::render::{Framing, Image, Layer, MeshStyle, Rgb, ScreenMesh, View, draw_text};

use crate::ui::{self, errln};

const BACKGROUND: Rgb = Rgb([250, 250, 250]);
const LABEL: Rgb = Rgb([20, 20, 20]);
const SURFACE: MeshStyle = MeshStyle {
    albedo: Rgb([222, 200, 170]),
    ambient: 0.2,
    // Open meshes (the CAFM release is a face mask) would show holes from the side.
    cull_back_faces: false,
    wireframe: None,
};

/// A textured surface: lit enough that the texture's colours read as they are.
const TEXTURED: MeshStyle = MeshStyle {
    ambient: 0.55,
    ..SURFACE
};

/// The model's UV atlas (`cafm::uv`), as `fit-dataset --outputs texture` lays textures out.
fn model_atlas(model: &MorphableModel) -> anyhow::Result<cafm::uv::UvAtlas> {
    cafm::uv::UvAtlas::unwrap(&cafm::mesh::TriMesh {
        positions: model.mean().to_vec(),
        triangles: model.triangles().to_vec(),
    })
    .context("unwrapping the model's UV atlas")
}

/// The mesh's positions on the atlas's vertices: a mesh of the model's vertices and
/// triangles is split at the seams; one already split (a textured GLB or OBJ of
/// `fit-dataset`) is used as it is. `None` for a mesh of neither kind.
fn on_atlas(
    mesh: &cafm::mesh::TriMesh,
    model: &MorphableModel,
    atlas: &cafm::uv::UvAtlas,
) -> Option<Vec<[f64; 3]>> {
    if mesh.positions.len() == model.vertex_count() && mesh.triangles == model.triangles() {
        Some(atlas.split(&mesh.positions))
    } else if mesh.positions.len() == atlas.vertex_count() && mesh.triangles == atlas.triangles {
        Some(mesh.positions.clone())
    } else {
        None
    }
}

/// Arguments of `render-model`.
#[derive(clap::Args)]
pub struct ModelArgs {
    /// A CAFM release folder or a cafm model file.
    #[arg(long)]
    model: PathBuf,
    /// How many components, from the first.
    #[arg(long, default_value_t = 3)]
    components: usize,
    /// The spread each component is scaled by: `sigma` (σᵢ) or a number s. Default: the
    /// model's plausible spread, as `shape --sample` uses it (σ for models built by cafm,
    /// 1/√50 for the CAFM release).
    #[arg(long)]
    spread: Option<String>,
    /// Shapes at −k and +k times the spread.
    #[arg(long, default_value_t = 3.0, value_name = "k")]
    sigmas: f64,
    /// Side of one picture cell in pixels.
    #[arg(long, default_value_t = 220)]
    cell: u32,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `render-mesh`.
#[derive(clap::Args)]
pub struct MeshArgs {
    /// The mesh: .obj, .ply, .gltf or .glb.
    #[arg(long)]
    mesh: PathBuf,
    /// front, side, top or three-quarter.
    #[arg(long, default_value = "three-quarter")]
    view: String,
    /// Picture width in pixels.
    #[arg(long, default_value_t = 800)]
    width: u32,
    /// Picture height in pixels.
    #[arg(long, default_value_t = 800)]
    height: u32,
    /// Draw the triangle edges too.
    #[arg(long)]
    wireframe: bool,
    /// A texture in the model's UV atlas (a PNG of `fit-dataset --outputs texture`): the
    /// mesh is drawn with it. Needs `--model`.
    #[arg(long, requires = "model")]
    texture: Option<PathBuf>,
    /// The model whose atlas the texture is laid out in (a CAFM release folder or a cafm
    /// model file). The mesh is that model's (its vertices, as `meshes-ply` writes them) or
    /// already split at the atlas's seams (as textured `meshes-glb`/`meshes-obj` are).
    #[arg(long)]
    model: Option<PathBuf>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `render-docs`.
#[derive(clap::Args)]
pub struct DocsArgs {
    /// Compare with the committed pictures instead of writing them; exit 1 when they differ.
    #[arg(long)]
    check: bool,
}

fn spread_std(model: &MorphableModel, spread: Option<&str>) -> anyhow::Result<Vec<f64>> {
    let spread = match spread {
        Some("sigma") => Spread::Sigma,
        Some(s) => match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Spread::Isotropic(v),
            _ => bail!(
                "--spread must be `sigma` or a non-negative number, got {}",
                cafm::dataset::quoted(s)
            ),
        },
        None => model.plausible_spread(),
    };
    Ok(match spread {
        Spread::Isotropic(s) => vec![s; model.component_count()],
        _ => model.sigma().to_vec(),
    })
}

/// The component grid: one row per component, cells `−kσ`, mean, `+kσ` in front view then
/// the same in side view, every shape of a view at one common scale, each cell labelled.
pub fn component_grid(
    model: &MorphableModel,
    components: usize,
    std: &[f64],
    k: f64,
    cell: u32,
) -> anyhow::Result<Image> {
    let kk = components.min(model.component_count());
    anyhow::ensure!(kk > 0, "the model has no components to show");
    anyhow::ensure!((48..=2048).contains(&cell), "--cell must be 48–2048 pixels");
    let mut shapes = Vec::new(); // per component: (minus, plus)
    let mean = model.shape(&[])?.vertices;
    for i in 0..kk {
        let mut alpha = vec![0.0; i + 1];
        alpha[i] = -k * std[i];
        let minus = model.shape(&alpha)?.vertices;
        alpha[i] = k * std[i];
        let plus = model.shape(&alpha)?.vertices;
        shapes.push((minus, plus));
    }
    let label_h = (cell / 9).max(14);
    let header_h = label_h + 8;
    let views = [View::Front, View::Side];
    let cols = 3 * views.len() as u32;
    let mut grid = Image::new(
        cols * cell,
        header_h + kk as u32 * (cell + label_h),
        BACKGROUND,
    )?;
    let font = label_h as f64 * 0.8;
    for (vi, view) in views.iter().enumerate() {
        let x = vi as u32 * 3 * cell;
        let title = format!("{} view", view.name());
        draw_text(&mut grid, x as f64 + 6.0, 4.0, font, &title, LABEL);
        // One framing per view from every shape shown in it: sizes compare across the grid.
        let all: Vec<[f64; 3]> = std::iter::once(&mean)
            .chain(shapes.iter().flat_map(|(m, p)| [m, p]))
            .flatten()
            .map(|&p| view.apply(p))
            .collect();
        let framing = Framing::fit(&all, cell, cell, 0.06);
        for (i, (minus, plus)) in shapes.iter().enumerate() {
            let y = header_h + i as u32 * (cell + label_h);
            for (c, (verts, label)) in [
                (minus, format!("PC{} −{k}σ", i + 1)),
                (&mean, "mean".to_string()),
                (plus, format!("PC{} +{k}σ", i + 1)),
            ]
            .into_iter()
            .enumerate()
            {
                let cx = x + c as u32 * cell;
                let pic = draw_shape(verts, model.triangles(), *view, &framing)?;
                grid.blit(&pic, cx as i64, (y + label_h) as i64);
                draw_text(
                    &mut grid,
                    cx as f64 + 6.0,
                    y as f64 + 2.0,
                    font,
                    &label,
                    LABEL,
                );
            }
        }
    }
    Ok(grid)
}

fn draw_shape(
    verts: &[[f64; 3]],
    triangles: &[[u32; 3]],
    view: View,
    framing: &Framing,
) -> anyhow::Result<Image> {
    let screen: Vec<[f64; 3]> = verts
        .iter()
        .map(|&p| framing.to_screen(view.apply(p)))
        .collect();
    let mut img = Image::new(framing.width, framing.height, BACKGROUND)?;
    let mut layer = Layer::new(framing.width, framing.height);
    layer.draw_mesh(
        &ScreenMesh {
            vertices: &screen,
            triangles,
        },
        &SURFACE,
    )?;
    layer.composite_over(&mut img, 1.0);
    Ok(img)
}

/// Runs `render-model`.
pub fn model(args: ModelArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.sigmas.is_finite() && args.sigmas >= 0.0,
        "--sigmas must be a non-negative number"
    );
    crate::guard::check_output(&crate::guard::with_model(&args.model), "--out", &args.out)?;
    let model = MorphableModel::load(&args.model).context("loading the model")?;
    let std = spread_std(&model, args.spread.as_deref())?;
    let grid = component_grid(&model, args.components, &std, args.sigmas, args.cell)?;
    crate::write::file(&args.out, &grid.encode_png()?)?;
    ui::after_work(ExitCode::SUCCESS, || {
        errln!(
            "wrote {} ({}×{}: mean and ±{}·spread for {} components, front and side)",
            args.out.display(),
            grid.width(),
            grid.height(),
            args.sigmas,
            args.components.min(model.component_count())
        )
    })
}

/// Runs `render-mesh`.
pub fn mesh(args: MeshArgs) -> anyhow::Result<ExitCode> {
    let Some(view) = View::from_name(&args.view) else {
        bail!(
            "--view must be front, side, top or three-quarter, got {}",
            cafm::dataset::quoted(&args.view)
        );
    };
    let mut inputs = cafm::atomic::Inputs::new();
    inputs.file("mesh", &args.mesh);
    if let Some(t) = &args.texture {
        inputs.file("texture", t);
    }
    if let Some(m) = &args.model {
        inputs.file("model", m);
    }
    crate::guard::check_output(&inputs, "--out", &args.out)?;
    let mesh = cafm::mesh::read(&args.mesh)
        .with_context(|| format!("reading the mesh {}", args.mesh.display()))?;
    mesh.validate()
        .with_context(|| format!("checking the mesh {}", args.mesh.display()))?;
    let style = MeshStyle {
        wireframe: args.wireframe.then_some(Rgb([90, 70, 50])),
        ..SURFACE
    };
    let img = match (&args.texture, &args.model) {
        (Some(texture), Some(model)) => {
            let model = MorphableModel::load(model).context("loading the model")?;
            let bytes = std::fs::read(texture)
                .with_context(|| format!("reading the texture {}", texture.display()))?;
            let texture = cafm::render::RgbaImage::decode(&bytes)
                .with_context(|| format!("decoding the texture {}", texture.display()))?;
            let atlas = model_atlas(&model)?;
            let positions = on_atlas(&mesh, &model, &atlas).with_context(|| {
                format!(
                    "the mesh {} is not of this model: {} vertices and {} triangles, the \
                     model has {} vertices ({} split at its atlas's seams) and {} triangles",
                    args.mesh.display(),
                    mesh.positions.len(),
                    mesh.triangles.len(),
                    model.vertex_count(),
                    atlas.vertex_count(),
                    model.triangles().len()
                )
            })?;
            let uv_mesh = cafm::render::UvMesh {
                positions: &positions,
                triangles: &atlas.triangles,
                uv: &atlas.uv,
                texture: &texture,
            };
            cafm::render::render_textured(
                &uv_mesh,
                view,
                [args.width, args.height],
                &TEXTURED,
                BACKGROUND,
            )?
        }
        _ => cafm::render::render_mesh(
            &mesh.positions,
            &mesh.triangles,
            view,
            args.width,
            args.height,
            &style,
            BACKGROUND,
        )?,
    };
    crate::write::file(&args.out, &img.encode_png()?)?;
    ui::after_work(ExitCode::SUCCESS, || {
        errln!(
            "wrote {} ({}×{}, {} view, {} triangles)",
            args.out.display(),
            img.width(),
            img.height(),
            view.name(),
            mesh.triangles.len()
        )
    })
}

const REPO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
/// The README's component grid.
pub const DOCS_COMPONENTS: &str = "docs/demo_components.png";
/// The README's overlay on a canvas.
pub const DOCS_OVERLAY: &str = "docs/demo_overlay.png";
/// The README's textured head.
pub const DOCS_TEXTURE: &str = "docs/demo_texture.png";

/// The README's textured head, from the demo model only: its mean head, painted with `cafm::texture::paint_procedural`, drawn unlit at yaw 25° into a "photo";
/// the fit of that photo's true cat9 landmarks; the texture extracted from the photo (texels
/// nothing saw shown pale); the fitted head drawn with it from the three-quarter view and
/// from the side (where the mirror and pull-push fills show).
pub fn texture_strip(model: &MorphableModel) -> anyhow::Result<Image> {
    use cafm::camera::{EulerAngles, Rotation, WeakPerspective};
    use cafm::render::{RgbaImage, UvMesh};
    use cafm::texture::{Accumulator, Layout, PhotoView};
    const CELL: u32 = 280;
    const TEX: u32 = 512;
    let mean = model.mean().to_vec();
    let atlas = model_atlas(model)?;
    let layout = Layout::new(&atlas, &mean, TEX)?;
    let painted = cafm::texture::paint_procedural(&layout, &mean)?;
    let shape = mean.clone();
    let (lo, hi) = shape.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p[1]), hi.max(p[1]))
    });
    let camera = WeakPerspective {
        scale: 0.8 * f64::from(CELL) / (hi - lo),
        rotation: Rotation::from_angles(EulerAngles {
            pitch: 5.0,
            yaw: 25.0,
            roll: 0.0,
        }),
        translation: [f64::from(CELL) / 2.0, f64::from(CELL) / 2.0],
    };
    let photo = cafm::texture::photograph(
        &layout,
        &shape,
        &camera,
        &painted,
        [CELL, CELL],
        Rgb([96, 96, 96]),
    )?;
    // Fit the photo's true landmarks, then take the texture from it.
    let scheme = model
        .scheme("cat9")
        .context("the demo model carries cat9")?;
    let points = model
        .landmarks(scheme, &[])?
        .into_iter()
        .map(|p| Some(camera.project(p)))
        .collect();
    let fitter = cafm::fit::Fitter::new(model, scheme, cafm::fit::FitOptions::for_model(model))?;
    let fit = fitter.fit(&cafm::fit::Landmarks::new(points))?;
    let fitted = model.shape(&fit.alpha)?.vertices;
    let mut acc = Accumulator::new(&layout);
    acc.add(
        &layout,
        &PhotoView {
            shape: &fitted,
            camera: &fit.camera,
            photo: &photo,
        },
    )?;
    let texture = acc.finish(&layout)?.image;
    // The atlas as a picture: seen texels as they are, filled ones paler, empty space light.
    let mut shown = RgbaImage::new(TEX, TEX, [0; 4])?;
    for (p, q) in shown.pixels_mut().iter_mut().zip(texture.pixels()) {
        let pale = |c: u8, k: f64| (f64::from(c) * k + 235.0 * (1.0 - k)) as u8;
        let k = match q[3] {
            cafm::texture::SEEN => 1.0,
            cafm::texture::EMPTY => 0.0,
            _ => 0.45,
        };
        *p = [pale(q[0], k), pale(q[1], k), pale(q[2], k), 255];
    }
    let atlas_picture = shown.to_rgb()?.resized(CELL, CELL)?;
    let positions = atlas.split(&fitted);
    let uv_mesh = UvMesh {
        positions: &positions,
        triangles: &atlas.triangles,
        uv: &atlas.uv,
        texture: &texture,
    };
    let label_h = 22;
    let mut strip = Image::new(4 * CELL, CELL + label_h, BACKGROUND)?;
    let panels = [
        (photo, "photo (painted demo head)"),
        (atlas_picture, "texture (pale: filled)"),
        (
            cafm::render::render_textured(
                &uv_mesh,
                View::ThreeQuarter,
                [CELL, CELL],
                &TEXTURED,
                BACKGROUND,
            )?,
            "fitted, textured",
        ),
        (
            cafm::render::render_textured(
                &uv_mesh,
                View::Side,
                [CELL, CELL],
                &TEXTURED,
                BACKGROUND,
            )?,
            "from the side",
        ),
    ];
    for (i, (pic, label)) in panels.iter().enumerate() {
        let x = i as u32 * CELL;
        strip.blit(pic, i64::from(x), i64::from(label_h));
        draw_text(&mut strip, f64::from(x) + 6.0, 3.0, 15.0, label, LABEL);
    }
    Ok(strip)
}

/// The README's pictures, made from the demo model only (never from the CAFM release or the
/// CAT photos): its component grid, and the overlay `fit-dataset --outputs overlays` draws
/// for the first demo landmark row (no photo: a canvas).
fn docs_pictures() -> anyhow::Result<Vec<(&'static str, Vec<u8>)>> {
    let demo = Path::new(REPO).join("fixtures/demo");
    let model = MorphableModel::load(&demo.join("model.cafm"))
        .context("loading the demo model fixtures/demo/model.cafm")?;
    let std = spread_std(&model, None)?;
    let grid = component_grid(&model, 3, &std, 3.0, 200)?.encode_png()?;

    // The real pipeline on the first rows, one thread.
    let tmp = std::env::temp_dir().join(format!("cafm-render-docs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp)?;
    let head: String = std::fs::read_to_string(demo.join("landmarks.csv"))?
        .lines()
        .take(2)
        .map(|l| format!("{l}\n"))
        .collect();
    let landmarks = tmp.join("landmarks.csv");
    crate::write::file(&landmarks, head.as_bytes())?;
    let mut options = cafm::dataset::RunOptions::new(&landmarks);
    options.out = tmp.join("out");
    options.threads = Some(1);
    options.fit = cafm::fit::FitOptions::for_model(&model);
    options.outputs = "params,overlays".parse()?;
    let result = cafm::dataset::run(&model, options, &mut |_| {});
    let overlay = result.and_then(|_| {
        std::fs::read(tmp.join("out/overlays/demo_000.png")).map_err(|e| {
            cafm::dataset::DatasetError::Io {
                path: tmp.join("out/overlays/demo_000.png"),
                source: e,
            }
        })
    });
    let _ = std::fs::remove_dir_all(&tmp);
    let texture = texture_strip(&model)?.encode_png()?;
    Ok(vec![
        (DOCS_COMPONENTS, grid),
        (DOCS_OVERLAY, overlay?),
        (DOCS_TEXTURE, texture),
    ])
}

/// Runs `render-docs`.
pub fn docs(args: DocsArgs) -> anyhow::Result<ExitCode> {
    let mut stale = Vec::new();
    for (file, bytes) in docs_pictures()? {
        let path = Path::new(REPO).join(file);
        if args.check {
            if std::fs::read(&path).ok().as_deref() != Some(&bytes[..]) {
                stale.push(file);
            }
        } else {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)?;
            }
            crate::write::file(&path, &bytes)?;
            errln!("wrote {file}")?;
        }
    }
    if stale.is_empty() {
        ui::after_work(ExitCode::SUCCESS, || {
            if args.check {
                errln!("docs pictures are current")?;
            }
            Ok(())
        })
    } else {
        ui::after_work(ExitCode::from(1), || {
            errln!(
                "stale: {} (regenerate with `cargo xtask render-docs`)",
                stale.join(", ")
            )
        })
    }
}
