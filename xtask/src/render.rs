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
    crate::guard::check_output(&inputs, "--out", &args.out)?;
    let mesh = cafm::mesh::read(&args.mesh)
        .with_context(|| format!("reading the mesh {}", args.mesh.display()))?;
    mesh.validate()
        .with_context(|| format!("checking the mesh {}", args.mesh.display()))?;
    let style = MeshStyle {
        wireframe: args.wireframe.then_some(Rgb([90, 70, 50])),
        ..SURFACE
    };
    let img = cafm::render::render_mesh(
        &mesh.positions,
        &mesh.triangles,
        view,
        args.width,
        args.height,
        &style,
        BACKGROUND,
    )?;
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
    Ok(vec![(DOCS_COMPONENTS, grid), (DOCS_OVERLAY, overlay?)])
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
