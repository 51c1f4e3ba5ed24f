//! Landmark datasets in, fitted meshes and camera parameters out (CAFM §3.2): the engine
//! behind `cargo xtask fit-dataset`.
//!
//! A run ([`Job::prepare`] then [`Job::run`], or [`run`]) reads a landmark input in chunks,
//! fits every row with eq. 8 (`cafm_fit::Fitter`, in parallel on a local rayon pool of
//! `threads` workers: at most one per row and 4 per core, [`Job::threads_asked`] says when
//! fewer than asked start), and writes the outputs in input order. The calling thread reads the
//! next chunk and writes the previous one while the pool fits, so at most two chunks are in
//! flight. Memory stays bounded by the chunk (4096 rows, or 256
//! when per-vertex outputs are written) plus a few bytes per row for the summary (the RMSE of
//! each fitted row for the percentile, the failures, mesh names).
//!
//! # Inputs ([`InputFormat`])
//!
//! - `cafm15`: the released dataset's CSV. A header, then per row the image file name and 15
//!   `x,y` pairs in pixels (y down); `0,0` is a missing landmark. An m-landmark scheme fits the
//!   last m pairs (by default `cafm13` the last 13, as the reference does). The CSV has no
//!   image heights: y is flipped as `H − y` with `--image-height H`, else about 0.
//! - `cat9`: a folder, searched recursively and sorted by path, of CAT `NAME.jpg.cat` files
//!   (`9 x1 y1 … x9 y9`), fitted with `cat9`. H is read from the SOF header of `NAME.jpg`
//!   beside the file when present, else `--image-height`, else y flips about 0. An unreadable
//!   `.cat` file, or a file beside it that is not a JPEG, makes that row fail.
//! - `csv`: `image,<name>_x,<name>_y,…` with the scheme's landmark names in any order and an
//!   optional `image_height` column (which wins over `--image-height`); an empty cell pair is a
//!   missing landmark. Unknown, duplicate or missing columns are fatal errors naming the column.
//!   Without `--scheme` the model's scheme whose names the header lists is used.
//!
//! The CSV formats may quote any field (the header's too), start with a UTF-8 byte-order
//! mark and end lines with LF, CRLF or CR alone; a `.cat` file may start with a byte-order
//! mark. A pipe is read once: [`LandmarkInput`] holds what detection read of it.
//!
//! Points outside the image or with negative coordinates are real landmarks. The fit does not
//! depend on H: only t2d's y does.
//!
//! # One shape from several photos ([`RunOptions::group_by`], `--group-by COLUMN`)
//!
//! For `csv` input (cafm15 and cat9 rows carry no such column and are refused), rows that
//! share the value of COLUMN are fitted with one α and a camera each
//! (`cafm_fit::Fitter::fit_group`: eq. 8 summed over the rows, λ counted once); a row whose
//! cell is empty is fitted alone. Outputs keep one row per input row in input order; the
//! α columns are equal within a group and `params.csv` ends with a `group` column
//! ([`GROUP_COLUMN`]) holding the cell; `summary.json` gains `groups` and
//! `options.group_by`. A group's rows need not be adjacent, so the input is read whole
//! first: at most [`MAX_GROUPED_ROWS`] rows and [`MAX_GROUP_IMAGES`] per group (refused
//! before anything is written, naming the file); memory is about 1.5 kB per row with 13
//! landmarks. A row that fails (unparsable, too few landmarks, a degenerate single fit)
//! fails alone with its reason and its group is fitted without it. A group of one gives
//! the bytes of a run without `--group-by` (but for the `group` column). Needs
//! `Method::Exact` and the squared loss; the `uncertainty` output is refused.
//!
//! # Outputs (in the output folder; one row per input row, in input order)
//!
//! - `params.csv` (always): `image,status,reason,scale,pitch,yaw,roll,r00,…,r22,tx,ty,rmse_px,
//!   objective,iterations,converged,image_height,height_source,alpha_0,…,alpha_{K−1}`. `status`
//!   is `ok` or `failed`; `reason` names file, line and field. R (rows `r0·`, `r1·`, `r2·`)
//!   maps the model frame to the reference's y-up camera frame and `(tx, ty)` is t2d in that
//!   frame (`y_pixel = H − y`); angles are degrees with `R = Rz(roll)·Ry(yaw)·Rx(pitch)`.
//!   `height_source` is `jpeg`, `column`, `option` or `none`. Floats use Rust's shortest
//!   round-trip text; a failed row has empty numeric cells.
//! - `summary.json` (always): `run` (the run's number in this output folder: 1, 2, …; its
//!   outputs are in `.cafm-gen-RUN`), `rows`, `fitted`, `not_converged` (fitted
//!   rows of `Exact` whose convergence test did not pass: `converged = false`),
//!   `fixed_iterations` (fitted rows of `Paper`, which runs a fixed number of iterations:
//!   `converged = fixed`), `failed`, `failures` (`row` 0-based index of the output row, `file`,
//!   `line`, `image`, `reason`), `height_sources` counts, `rmse_px` (`mean`, nearest-rank
//!   `p95`), `options`, `model` (`path`, `sha256`, …), `files`, `expected_output` (the estimate
//!   checked before writing) and `timing` (`wall_seconds`, `fits_per_second`, `threads`, and
//!   `threads_asked` when fewer threads than asked were started). Only
//!   `timing` depends on the machine or thread count: every other byte of every output is
//!   identical for any `--threads`.
//! - `projected.npy` (`projected`): `<f8`, shape `(rows, n, 2)`: every vertex of the fitted
//!   shape projected by eq. 3, in image pixels (y down).
//! - `fitted_landmarks.csv` (`landmarks`): `image,<name>_x,<name>_y,…,image_height`, the fitted
//!   pixel position of every scheme landmark, missing ones included (readable as `csv` input).
//! - the reference's arrays (`cafm`), all `<f8`, C order, loadable with `numpy.load`:
//!   - `Scaler.npy` `(rows,)`: the scale f;
//!   - `Rotation.npy` `(rows, 3, 3)`: R;
//!   - `Angles.npy` `(rows, 3)`: pitch, yaw, roll in degrees;
//!   - `Translation.npy` `(rows, 3)`: `(tx, ty, 1)`; the reference's third entry is the
//!     homogeneous 1 of its affine camera and has no meaning under weak perspective;
//!   - `generated_Shape.npy` `(rows, 3n, 1)`: `S(α)` in the model frame, `x0 y0 z0 x1 …`;
//!   - `transformed_Shape.npy` `(rows, n, 3)`: `f·R·X + (tx, ty, ·)` in the y-up image frame,
//!     z shifted so its minimum is 0.
//! - `meshes/NAME.obj|.ply|.glb` (`meshes-*`): the fitted shape `S(α)` in the model frame, one
//!   per fitted row, NAME from the image name (extension dropped, unsafe characters replaced by
//!   `_`, made unique with `-2`, `-3`, …). With `uncertainty` too, PLY and GLB meshes carry
//!   vertex colours (PLY `red/green/blue`, GLB `COLOR_0`): white where the row's posterior sd
//!   (`vertex_sigma.npy`) is smallest, red where it is largest, linear between (OBJ has no
//!   standard vertex colours).
//! - `vertex_sigma.npy` (`uncertainty`): `<f8`, shape `(rows, n)`: each vertex's RMS
//!   posterior sd in model units (Laplace, 1 px landmark noise); `params.csv` then ends with
//!   `sd_scale,sd_pitch,sd_yaw,sd_roll,noise_sigma_px`.
//!
//! - `overlays/NAME.png` (`overlays`, feature `overlays`): per fitted row, the fit drawn over
//!   its photo (`NAME.jpg` beside the `.jpg.cat` for `cat9`; the `image` column under
//!   [`RunOptions::images`] for `csv` and `cafm15`) or, where none is found, over a canvas of
//!   the image's size; and `overlays/contact_sheet.png`, the 64 worst-RMSE rows' thumbnails.
//!   A missing or unreadable photo is a `warnings` entry in `summary.json` (`row`, `file`,
//!   `image`, `reason`), never a failed row.
//!
//! - `textures/NAME.png` (`texture`, feature `texture`): per fitted row, its head's RGBA
//!   texture from its photo in the model's UV atlas, [`RunOptions::texture_size`] texels a
//!   side (alpha 255 seen, 192 mirrored, 128 filled, 64 the dilated margin, 0 no
//!   information; see `cafm-texture`). With `meshes-glb` each GLB carries `TEXCOORD_0` and a
//!   material embedding the PNG; with `meshes-obj` each OBJ gets `NAME.mtl` and `NAME.png`
//!   beside it; meshes are split at the atlas's seams, triangles kept. With
//!   [`RunOptions::group_by`] a group's rows share one texture blended from all its photos,
//!   written under the first row's name. Photo problems are `warnings`, never failures; a
//!   texture size beyond the memory budget ([`TEXTURE_MEMORY_BUDGET`]) is refused first.
//!
//! Failed rows are NaN rows in every `.npy` and have no mesh or overlay.
//!
//! # Errors and exit codes
//!
//! A malformed row (wrong column count, not a number, not finite, too few landmarks, or a
//! degenerate fit) is a failed row and the rest is fitted. An unreadable model or landmark
//! input, a bad header, bad options ([`DatasetError::options`] names them), an output folder
//! that is or would overwrite an input ([`DatasetError::OutputIsInput`]), or too little free
//! disk space for the expected outputs ([`DatasetError::DiskSpace`],
//! [`Job::expected_output`]) is a [`DatasetError`] from
//! [`Job::prepare`], before anything is written. The command exits with
//! [`Summary::exit_code`]: 0 when every row was fitted, 2 when some failed, and 1 on a fatal
//! error.
//!
//! # How outputs are committed
//!
//! A run's outputs become visible as one set. The run locks the output folder (`.cafm.lock`;
//! a second run on the same folder is refused with [`DatasetError::Locked`], it does not
//! wait), writes everything into a fresh generation folder `.cafm-gen-RUN`, and then flips
//! the symlink `current` to it with one rename. The documented names (`params.csv`,
//! `summary.json`, `meshes`, …) are symlinks `NAME -> current/NAME`, so they all change at
//! that one rename. Killed at any point, the folder shows the previous run complete, or the
//! new one; a failed run deletes its generation and leaves the previous outputs as they were.
//! The next run on the folder removes what killed runs left (dead generations and
//! `.NAME.XXXXXX.cafm.partial` temporaries) and nothing else. A reader that must not see a
//! commit happen between two files it opens resolves `current` once and reads below it.
//! Every file goes through `cafm-atomic` (temporary name, fsync, rename); symlinks, devices,
//! FIFOs and folders where a file goes are refused. Outputs of cafm's earlier layout (regular
//! files at the top level) are replaced by links after the flip, one by one: that one-time
//! migration is atomic per file, not as a set.

mod commit;
mod error;
mod estimate;
mod failpoint;
mod format;
mod generation;
mod grouping;
mod input;
mod job;
mod jpeg;
mod names;
mod noise;
mod npy;
mod options;
mod output;
#[cfg(feature = "overlays")]
mod overlay;
mod problems;
mod quote;
mod row;
mod run_option;
mod summary;
mod swaps;
mod synthetic;
#[cfg(feature = "texture")]
mod texture;

pub use cafm_atomic::{Collision, GuardError};
pub use error::{DatasetError, RowFailure, human_bytes};
pub use estimate::{FileEstimate, OutputEstimate};
#[cfg(feature = "failpoints")]
pub use failpoint::{FAILPOINT_EXIT, FAILPOINT_VAR};
pub use grouping::{MAX_GROUP_IMAGES, MAX_GROUPED_ROWS};
pub use input::{
    CAFM15_PAIRS, CAT9_POINTS, HeightSource, InputFormat, InputRow, LandmarkInput, LandmarkReader,
    csv_landmark_columns, csv_scheme_from_header,
};
pub use job::{GROUP_COLUMN, Job, run};
pub use jpeg::jpeg_size;
pub use names::{
    CAFM_FILES, CURRENT_LINK, GENERATION_PREFIX, LANDMARKS_FILE, LOCK_FILE, MESHES_DIR,
    OVERLAYS_DIR, PARAMS_FILE, PROJECTED_FILE, SUMMARY_FILE, SWAPS_FILE, TEXTURES_DIR,
};
pub use noise::{LOW_WEIGHT, NOISE_MAX_ROWS, NoiseRecord, RobustWeights};
pub use options::{Outputs, OverlayFormat, Progress, RunOptions, SchemeChoice};
pub use output::MeshNamer;
#[cfg(feature = "overlays")]
pub use overlay::{
    CANVAS_COLOR, CONTACT_SHEET_FILE, CONTACT_SHEET_MAX, OVERLAY_JPEG_QUALITY, OverlayCaption,
    OverlayScene, canvas_size, draw_overlay, overlay_vertices,
};
pub use problems::{ColumnProblem, FieldHint, FoundFields, GroupProblem, HeaderProblem, Occupant};
pub use quote::{Quoted, quoted};
pub use run_option::RunOption;
pub use summary::{
    FailureRecord, HeightCounts, ModelRecord, OptionsRecord, RmseStats, Summary, Timing,
    WarningRecord,
};
pub use swaps::SwapRecord;
pub use synthetic::{SyntheticRow, SyntheticSpec, synthetic_rows, write_synthetic};
#[cfg(feature = "texture")]
pub use texture::{DEFAULT_TEXTURE_SIZE, MIN_RUN_TEXTURE_SIZE, TEXTURE_MEMORY_BUDGET};
