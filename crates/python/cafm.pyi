"""CAFM, a 3D morphable model of cat-like animal faces: load the model, make shapes, fit 2D
landmarks (eq. 8 of the paper), export meshes.

Arrays are numpy float64 unless stated. Pixels: origin top-left, y down; the fitter's y-up
image frame is ``H - y`` with H the image height (None flips about 0). Bad input raises
ValueError, unreadable or unwritable files OSError, with a message naming the file, row
and field.
"""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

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
    ) -> "Fit":
        """Fits one image's landmarks by minimising eq. 8, exactly as
        ``cargo xtask fit-dataset`` does.

        points: (N, 2) pixels (y down) of the scheme's N landmarks, NaN where missing.
        scheme: a scheme of the model or a .json/.toml scheme file. method: "exact" (a
        stationary point of eq. 8) or "paper" (Algorithm 1). lam: lambda, None for the
        model's own. weights: (N,) w_i >= 0. image_height: H for the y flip H - y.
        iterations: Algorithm 1 iterations (10). ValueError on bad shapes, dtypes, too few
        landmarks (fewer than 4 present) or bad options."""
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
    ) -> "BatchFit":
        """Fits (rows, N, 2) pixel points in parallel with the GIL released; each row gives
        the same bits as fit. image_height: None, one number or (rows,) (NaN = unknown);
        weights (N,) or (rows, N). Failed rows are NaN with a reason."""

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
        """Algorithm 1 steps plus Levenberg-Marquardt trials."""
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
    def projected(self) -> npt.NDArray[np.float64]:
        """Every vertex projected by eq. 3, (n, 2), pixels (y down)."""
    def landmarks(self) -> npt.NDArray[np.float64]:
        """Every scheme landmark's fitted position, missing ones included, (N, 2), pixels."""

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
    iterations: npt.NDArray[np.int64]
    """(rows,), -1 for failed rows"""
    converged: npt.NDArray[np.bool_]
    """(rows,): a convergence test passed (False for "paper")"""
    convergence: List[Optional[str]]
    """Fit.convergence of each row; None for failed rows"""
    ok: npt.NDArray[np.bool_]
    """(rows,)"""
    reasons: List[Optional[str]]
    """None for fitted rows, else why the row failed"""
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
) -> Dict[str, Any]:
    """cargo xtask fit-dataset from Python: fits every row of a landmark input and writes
    params.csv, summary.json and the chosen outputs in out. Returns summary.json as a dict."""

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
