"""CAFM, a 3D morphable model of cat-like animal faces: load the model, make shapes, fit 2D
landmarks (eq. 8 of the paper), export meshes.

Arrays are numpy float64 unless stated. Pixels: origin top-left, y down; the fitter's y-up
image frame is ``H - y`` with H the image height (None flips about 0). Bad input raises
ValueError, unreadable or unwritable files OSError, with a message naming the file, row
and field.
"""

from os import PathLike
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "PathLike[str]"]
_Floats = npt.ArrayLike

class Model:
    """A linear 3D morphable model (eq. 2): ``S(alpha) = mean + sum_i alpha_i s_i``, with
    triangles and landmark schemes. Model frame: y up, the face looks towards +z."""

    @staticmethod
    def load(path: _Path) -> "Model":
        """Loads the released CAFM folder (meanFace.npy, PCA.npy, shapeEV.npy, mesh.npy) or a
        model file written by cafm. OSError (FileNotFoundError) when unreadable, ValueError
        when its content is wrong."""
    @property
    def n_vertices(self) -> int:
        """Number of vertices n."""
    @property
    def n_components(self) -> int:
        """Number of shape components K."""
    @property
    def mean(self) -> npt.NDArray[np.float64]:
        """The mean shape, (n, 3), model frame."""
    @property
    def basis(self) -> npt.NDArray[np.float64]:
        """The basis, (K, n, 3): basis[i] is component s_i (a row of PCA.npy reshaped to
        (n, 3)); not orthonormal in general."""
    @property
    def sigma(self) -> npt.NDArray[np.float64]:
        """sigma of each component, (K,): the regulariser scale of eq. 8."""
    @property
    def triangles(self) -> npt.NDArray[np.int64]:
        """Triangles, int64 (m, 3), 0-based, counter-clockwise seen from outside."""
    @property
    def uv(self) -> "UvAtlas":
        """The model's UV atlas, unwrapped from the mean shape on first use (deterministic)
        and kept with this object; every texture of the model is laid out in it."""
    @property
    def schemes(self) -> List[str]:
        """Names of the landmark schemes the model carries (cafm13, cat9 for the release)."""
    @property
    def sigma_meaning(self) -> str:
        """"data_spread" (models built by cafm) or "regulariser_scale" (the CAFM release)."""
    @property
    def default_lam(self) -> float:
        """The lambda of eq. 8 used when lam=None: 3000 for the release, 1 for models built
        by cafm."""
    def landmark_names(self, scheme: str) -> List[str]:
        """The landmark names of a scheme, in order (the rows of points for fit)."""
    def shape(self, alpha: _Floats) -> npt.NDArray[np.float64]:
        """S(alpha) (eq. 2), (n, 3). alpha may be shorter than K (missing are 0)."""
    def sample(self, seed: int, spread: Union[None, str, float] = None) -> npt.NDArray[np.float64]:
        """K seeded coefficients alpha_i = s_i z_i (z standard normal, ChaCha8). spread: None
        for the model's plausible spread, "sigma" for sigma, or a number for every component."""
    def landmarks(self, scheme: str, alpha: Optional[_Floats] = None) -> npt.NDArray[np.float64]:
        """Positions of a scheme's landmarks on S(alpha) (the mean when None), (N, 3)."""
    def fit(
        self,
        points: _Floats,
        scheme: str = "cafm13",
        method: str = "exact",
        lam: Optional[float] = None,
        weights: Optional[_Floats] = None,
        image_height: Optional[float] = None,
        iterations: Optional[int] = None,
        loss: str = "squared",
        loss_scale: Optional[float] = None,
    ) -> "Fit":
        """Fits one image's landmarks by minimising eq. 8, exactly as
        ``cargo xtask fit-dataset`` does.

        points: (N, 2) pixels (y down) of the scheme's N landmarks, NaN where missing.
        scheme: a scheme of the model or a .json/.toml scheme file. method: "exact" (a
        stationary point of eq. 8) or "paper" (Algorithm 1). lam: lambda, None for the
        model's own. weights: (N,) w_i >= 0. image_height: H for the y flip H - y.
        iterations: Algorithm 1 iterations of "paper" (10; "exact" starts from one). loss: "squared" (eq. 8), "huber",
        "cauchy" or "geman-mcclure" (robust, on each landmark's residual distance; "exact"
        only) with loss_scale pixels (3; 5 for "geman-mcclure"). ValueError on bad shapes, dtypes, too few landmarks (fewer
        than 4 present) or bad options."""
    def fit_batch(
        self,
        points: _Floats,
        scheme: str = "cafm13",
        method: str = "exact",
        lam: Optional[float] = None,
        weights: Optional[_Floats] = None,
        image_height: Union[None, float, _Floats] = None,
        iterations: Optional[int] = None,
        threads: Optional[int] = None,
        loss: str = "squared",
        loss_scale: Optional[float] = None,
    ) -> "BatchFit":
        """Fits (rows, N, 2) pixel points in parallel with the GIL released, eight rows at a
        time in SIMD lanes; each row gives the same bits as fit. image_height: None, one
        number or (rows,) (NaN = unknown); weights (N,) or (rows, N). Failed rows are NaN
        with a reason."""
    def fit_group(
        self,
        points: _Floats,
        scheme: str = "cafm13",
        lam: Optional[float] = None,
        weights: Optional[_Floats] = None,
        image_height: Union[None, float, _Floats] = None,
        iterations: Optional[int] = None,
    ) -> "GroupFit":
        """Fits one shape to several photos of the same face: (images, N, 2) pixel points,
        one alpha and a camera per image, eq. 8 summed over the images with lambda once
        ("exact", squared loss). A group of one is exactly fit."""

class Fit:
    """One fitted image: alpha and the weak-perspective camera x = f Pr R X + t2d (eq. 3)
    in the y-up image frame."""

    @property
    def alpha(self) -> npt.NDArray[np.float64]:
        """Shape coefficients, (K,)."""
    @property
    def scale(self) -> float:
        """The scale f (pixels per model unit)."""
    @property
    def rotation(self) -> npt.NDArray[np.float64]:
        """R, (3, 3), proper, R = Rz(roll) Ry(yaw) Rx(pitch)."""
    @property
    def angles(self) -> npt.NDArray[np.float64]:
        """(pitch, yaw, roll) in degrees, (3,)."""
    @property
    def translation(self) -> npt.NDArray[np.float64]:
        """t2d = (tx, ty), (2,), in the y-up image frame (as params.csv)."""
    @property
    def rmse(self) -> float:
        """Landmark RMSE in pixels over the observed landmarks."""
    @property
    def objective(self) -> float:
        """eq. 8 at the result."""
    @property
    def iterations(self) -> int:
        """Algorithm 1 steps plus ('exact') Newton trials."""
    @property
    def converged(self) -> bool:
        """Whether a convergence test passed; always False for "paper"."""
    @property
    def convergence(self) -> str:
        """How the fit stopped: "converged", "not_converged" ("exact" hit its iteration
        limit; still the best point found) or "fixed_iterations" ("paper")."""
    @property
    def lam(self) -> float:
        """The lambda of eq. 8 the fit used (the one given, or the model's own)."""
    @property
    def method(self) -> str:
        """"exact" or "paper"."""
    @property
    def scheme(self) -> str:
        """The scheme fitted."""
    @property
    def image_height(self) -> Optional[float]:
        """H used for the y flip, or None."""
    def shape(self) -> npt.NDArray[np.float64]:
        """S(alpha), (n, 3), model frame."""
    def texture(self, photo: Union[_Path, npt.NDArray[np.uint8]], size: int = 1024) -> npt.NDArray[np.uint8]:
        """The fitted head's texture from photo (a JPEG/PNG path, or a uint8 (H, W, 3|4)
        array of the image the landmarks were given on), in Model.uv: uint8 (size, size, 4)
        RGBA, row 0 at v = 0. Alpha 255 seen, 192 mirrored, 128 filled, 64 dilated margin,
        0 no information. Converted greyscale/16-bit/CMYK photos and unapplied EXIF
        orientations emit a UserWarning. ValueError when image_height differs from the
        photo's height."""
    def projected(self) -> npt.NDArray[np.float64]:
        """Every vertex projected by eq. 3, (n, 2), pixels (y down)."""
    def landmarks(self) -> npt.NDArray[np.float64]:
        """Every scheme landmark's fitted position, missing ones included, (N, 2), pixels."""
    def posed(self) -> npt.NDArray[np.float64]:
        """Every vertex in the y-up camera frame, f R X + (t2d, 0), (n, 3)
        (transformed_Shape.npy)."""
    @property
    def residuals(self) -> npt.NDArray[np.float64]:
        """projected - observed per landmark, (N, 2), pixels (y down); NaN where missing."""
    @property
    def robust_weights(self) -> npt.NDArray[np.float64]:
        """Final IRLS weight of each landmark, (N,): 1 for the squared loss, near 0 for points
        a robust fit distrusted, NaN where missing."""
    @property
    def loss_objective(self) -> float:
        """The objective minimised, sum w_i rho(e_i) + lambda sum (alpha_j/sigma_j)^2 (equals
        objective for the squared loss)."""
    def posterior(self, noise: Union[None, float, str] = None) -> "Posterior":
        """The Laplace posterior at this fit, computed on request: sigma_n^2 (J^T J +
        diag(0, Lambda))^-1 over (omega, log f, t2d, alpha). noise: sigma_n in pixels (1) or
        "estimated" (L / (2n - 6))."""

class UvAtlas:
    """A model's UV atlas: each atlas vertex copies one model vertex (source) and has one
    texture coordinate; triangles are the model's (same count, order, corners) over atlas
    vertices, seam vertices split once per chart, as fit_dataset's textured GLB/OBJ are.
    uv in [0, 1], (0, 0) the texture's top-left corner, v down (glTF TEXCOORD_0; OBJ vt is
    (u, 1 - v))."""

    @property
    def uv(self) -> npt.NDArray[np.float64]:
        """Texture coordinates per atlas vertex, (A, 2)."""
    @property
    def source(self) -> npt.NDArray[np.int64]:
        """The model vertex each atlas vertex copies, (A,): positions[source] splits."""
    @property
    def triangles(self) -> npt.NDArray[np.int64]:
        """The model's triangles over atlas vertices, (m, 3)."""
    @property
    def corner_uv(self) -> npt.NDArray[np.float64]:
        """Texture coordinates per triangle corner, (m, 3, 2): uv[triangles]."""
    @property
    def chart(self) -> npt.NDArray[np.int64]:
        """The chart of each atlas vertex, (A,)."""
    @property
    def chart_count(self) -> int:
        """How many charts."""

class Posterior:
    """The Laplace posterior of a fit (Fit.posterior()): covariance over the 6 + K variables
    (omega (3, radians), log f, t2d (2, y-up frame), alpha (K))."""

    @property
    def noise_sigma(self) -> float:
        """sigma_n in pixels, given or estimated."""
    @property
    def noise_source(self) -> str:
        """"given" or "estimated"."""
    @property
    def degrees_of_freedom(self) -> Optional[int]:
        """2n - 6 of an estimated sigma_n; None when given."""
    @property
    def covariance(self) -> npt.NDArray[np.float64]:
        """The joint covariance, (6 + K, 6 + K)."""
    @property
    def alpha_covariance(self) -> npt.NDArray[np.float64]:
        """Covariance of alpha, (K, K), the camera marginalised."""
    @property
    def alpha_sd(self) -> npt.NDArray[np.float64]:
        """Posterior sd of each alpha_j, (K,)."""
    @property
    def pose_covariance(self) -> npt.NDArray[np.float64]:
        """Covariance of (omega, log f, t2d), (6, 6), the shape marginalised."""
    @property
    def scale_sd(self) -> float:
        """sd of f (delta method)."""
    @property
    def angles_sd(self) -> npt.NDArray[np.float64]:
        """sd of (pitch, yaw, roll) in degrees, (3,)."""
    @property
    def translation_sd(self) -> npt.NDArray[np.float64]:
        """sd of t2d in pixels, (2,)."""
    def vertex_rms_sd(self) -> npt.NDArray[np.float64]:
        """Each vertex's RMS posterior sd in model units, sqrt(tr(Sigma_v) / 3), (n,)."""
    def vertex_covariance(self, vertex: int) -> npt.NDArray[np.float64]:
        """A vertex's 3 x 3 covariance in the model frame."""
    def vertex_image_covariance(self, vertex: int) -> npt.NDArray[np.float64]:
        """A vertex's 2 x 2 image covariance, pixels (y down)."""

class GroupFit:
    """Result of Model.fit_group: one alpha shared by every image, a camera per image."""

    @property
    def alpha(self) -> npt.NDArray[np.float64]:
        """The shared shape coefficients, (K,)."""
    @property
    def images(self) -> List[Fit]:
        """One Fit per image (shared alpha, own camera; objective of that image alone)."""
    @property
    def objective(self) -> float:
        """Every image's data term plus lambda sum (alpha_j/sigma_j)^2 once."""
    @property
    def lam(self) -> float:
        """The lambda used."""
    @property
    def iterations(self) -> int:
        """Joint refinement iterations."""
    @property
    def converged(self) -> bool:
        """Whether the joint refinement passed a convergence test."""
    @property
    def convergence(self) -> str:
        """How the joint refinement stopped (as Fit.convergence)."""
    def posterior(self, noise: Union[None, float, str] = None) -> GroupPosterior:
        """The Laplace posterior of the group fit: every camera and the shared alpha
        (noise as in Fit.posterior; "estimated" uses sum(2 n_g - 6) degrees of freedom)."""
    def __len__(self) -> int: ...

class GroupPosterior:
    """The Laplace posterior of a group fit (GroupFit.posterior())."""

    @property
    def noise_sigma(self) -> float:
        """sigma_n in pixels, given or estimated from every image."""
    @property
    def noise_source(self) -> str:
        """"given" or "estimated"."""
    @property
    def alpha_covariance(self) -> npt.NDArray[np.float64]:
        """Covariance of the shared alpha, (K, K), every camera marginalised."""
    @property
    def alpha_sd(self) -> npt.NDArray[np.float64]:
        """Posterior sd of each shared alpha_j, (K,)."""
    @property
    def images(self) -> List[Posterior]:
        """One Posterior per image: its camera and the shared alpha."""
    def __len__(self) -> int: ...

class BatchFit:
    """Results of Model.fit_batch, one row per input row; failed rows are NaN (iterations
    -1), ok False, reasons[row] the reason."""

    alpha: npt.NDArray[np.float64]
    """(rows, K)"""
    scale: npt.NDArray[np.float64]
    """(rows,)"""
    rotation: npt.NDArray[np.float64]
    """(rows, 3, 3)"""
    angles: npt.NDArray[np.float64]
    """(rows, 3): pitch, yaw, roll in degrees"""
    translation: npt.NDArray[np.float64]
    """(rows, 2), y-up image frame"""
    rmse: npt.NDArray[np.float64]
    """(rows,)"""
    objective: npt.NDArray[np.float64]
    """(rows,)"""
    loss_objective: npt.NDArray[np.float64]
    """(rows,): the objective minimised (Fit.loss_objective)"""
    residuals: npt.NDArray[np.float64]
    """(rows, N, 2): projected - observed in pixels, NaN where missing or failed"""
    iterations: npt.NDArray[np.int64]
    """(rows,), -1 for failed rows"""
    converged: npt.NDArray[np.bool_]
    """(rows,): a convergence test passed (False for "paper")"""
    @property
    def convergence(self) -> List[Optional[str]]:
        """Fit.convergence of each row; None for failed rows (a list made on access)."""
    ok: npt.NDArray[np.bool_]
    """(rows,)"""
    @property
    def reasons(self) -> List[Optional[str]]:
        """None for fitted rows, else why the row failed (a list made on access)."""
    def __len__(self) -> int: ...

def fit_dataset(
    model: Union[Model, _Path],
    landmarks: _Path,
    out: _Path,
    *,
    format: Optional[str] = None,
    scheme: Optional[str] = None,
    method: str = "exact",
    lam: Optional[float] = None,
    iterations: Optional[int] = None,
    threads: Optional[int] = None,
    outputs: str = "params,cafm",
    image_height: Optional[float] = None,
    loss: str = "squared",
    loss_scale: Union[float, Literal["auto"], None] = None,
    images: Optional[_Path] = None,
    group_by: Optional[str] = None,
    texture_size: int = 1024,
    check_swaps: bool = False,
    overlay_format: Literal["png", "jpeg"] = "png",
) -> Dict[str, Any]:
    """cargo xtask fit-dataset from Python: fits every row of a landmark input and writes
    params.csv, summary.json and the chosen outputs in out. Returns summary.json as a dict.
    outputs: comma list of params, projected, landmarks, cafm, uncertainty,
    meshes-obj|ply|glb, overlays, texture (texture_size² RGBA PNGs, as --texture-size).
    loss/loss_scale: as --loss/--loss-scale; loss_scale="auto" fits every row plainly
    first and uses 3σ̂ of their residuals (5σ̂ for "geman-mcclure"; summary["options"]["loss_scale"],
    summary["noise_estimate"]; ValueError for a dataset too small to estimate from).
    check_swaps: as --check-swaps (swaps.csv, summary["swap_flags"]). overlay_format: as
    --overlay-format (jpeg for overlays drawn on photos). images: the photo folder of
    overlays for csv/cafm15 input (as --images). group_by: a csv column whose rows share
    one shape and get a camera each (as --group-by)."""

def read_landmarks(
    path: _Path,
    format: Optional[str] = None,
    scheme: Optional[str] = None,
    image_height: Optional[float] = None,
) -> Tuple[List[str], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Reads a landmark input: (image names, (rows, N, 2) pixel points with NaN = missing,
    (rows,) image heights with NaN = unknown)."""

def write_mesh(path: _Path, vertices: _Floats, triangles: npt.ArrayLike) -> None:
    """Writes a mesh (.obj, .ply binary, .glb by extension), atomically."""


def view(out: _Path, *, host: str = "127.0.0.1", port: int = 0) -> str:
    """Serves the fitted run in ``out`` to the browser on a background thread; returns its URL."""
