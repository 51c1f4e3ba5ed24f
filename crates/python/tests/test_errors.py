"""Bad input raises ValueError, files OSError, each with the Rust message; nothing crashes
the interpreter. Runs on the demo model, without outside data."""

import numpy as np
import pytest

import cafm
from conftest import DEMO_LANDMARKS


@pytest.fixture(scope="module")
def points(demo):
    """Nine plausible pixel points: the demo mean face projected frontally."""
    lm = demo.landmarks("cat9")
    return np.column_stack([200 + 100 * lm[:, 0], 300 - 100 * lm[:, 1]])


def test_missing_model_folder(tmp_path):
    missing = tmp_path / "no-such-model"
    with pytest.raises(FileNotFoundError, match="no-such-model"):
        cafm.Model.load(missing)
    # An existing folder without the release files names the first missing file.
    with pytest.raises(FileNotFoundError, match="meanFace.npy"):
        cafm.Model.load(tmp_path)
    assert issubclass(FileNotFoundError, OSError)


def test_corrupt_model_file(tmp_path):
    bad = tmp_path / "model.cafm"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="model.cafm"):
        cafm.Model.load(bad)


def test_wrong_shapes(demo, points):
    for wrong in (points[:8], points[:, :1], points.reshape(-1), np.zeros((9, 3)), points[None]):
        with pytest.raises(ValueError, match=r"points must have shape \(9, 2\)"):
            demo.fit(wrong, scheme="cat9")
    with pytest.raises(ValueError, match=r"points must have shape \(rows, 9, 2\)"):
        demo.fit_batch(points, scheme="cat9")
    with pytest.raises(ValueError, match=r"weights must have shape \(9,\)"):
        demo.fit(points, scheme="cat9", weights=np.ones(8))
    with pytest.raises(ValueError, match=r"image_height must be a number or have shape \(2,\)"):
        demo.fit_batch(np.stack([points, points]), scheme="cat9", image_height=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="alpha must be one-dimensional"):
        demo.shape(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="coefficients"):
        demo.shape(np.zeros(demo.n_components + 1))
    with pytest.raises(ValueError, match=r"vertices must have shape \(n, 3\)"):
        cafm.write_mesh("x.obj", np.zeros((4, 2)), [[0, 1, 2]])


def test_wrong_dtypes(demo, points, tmp_path):
    with pytest.raises(ValueError, match="points: expected real numbers.*<U"):
        demo.fit(points.astype(str), scheme="cat9")
    with pytest.raises(ValueError, match="points: expected real numbers.*object"):
        demo.fit([[1.0, None]] * 9, scheme="cat9")
    with pytest.raises(ValueError, match="points: expected real numbers.*complex"):
        demo.fit(points.astype(complex), scheme="cat9")
    with pytest.raises(ValueError, match="triangles: expected integers.*float64"):
        cafm.write_mesh(tmp_path / "x.obj", np.zeros((3, 3)), [[0.0, 1.0, 2.5]])
    # Integers and float32 are numbers: they are converted, and fit the same.
    ref = demo.fit(points, scheme="cat9")
    assert np.array_equal(demo.fit(points.astype(np.float32).astype(np.float64), scheme="cat9").alpha,
                          demo.fit(points.astype(np.float32), scheme="cat9").alpha)
    assert demo.fit(np.round(points).astype(np.int32), scheme="cat9").converged
    assert np.array_equal(demo.fit(points.tolist(), scheme="cat9").alpha, ref.alpha)


def test_nan_everywhere_and_too_few(demo, points):
    with pytest.raises(ValueError, match="too few landmarks: 0 present, at least 4 needed"):
        demo.fit(np.full((9, 2), np.nan), scheme="cat9")
    few = points.copy()
    few[3:] = np.nan
    with pytest.raises(ValueError, match="too few landmarks: 3 present"):
        demo.fit(few, scheme="cat9")
    bad = points.copy()
    bad[2, 0] = np.inf
    with pytest.raises(ValueError, match="landmark 2"):
        demo.fit(bad, scheme="cat9")
    batch = demo.fit_batch(np.full((3, 9, 2), np.nan), scheme="cat9")
    assert not batch.ok.any() and all("too few landmarks" in r for r in batch.reasons)
    assert np.isnan(batch.alpha).all()


def test_bad_options(demo, points, tmp_path):
    with pytest.raises(ValueError, match='no landmark scheme "nope".*cat9'):
        demo.fit(points, scheme="nope")
    with pytest.raises(ValueError, match="unknown method"):
        demo.fit(points, scheme="cat9", method="fast")
    with pytest.raises(ValueError, match="λ = -1e0 is outside"):
        demo.fit(points, scheme="cat9", lam=-1.0)
    with pytest.raises(ValueError, match="image_height must be a positive number"):
        demo.fit(points, scheme="cat9", image_height=-5.0)
    with pytest.raises(ValueError, match="threads must be at least 1"):
        demo.fit_batch(points[None], scheme="cat9", threads=0)
    with pytest.raises(ValueError, match="spread"):
        demo.sample(1, spread="wide")
    with pytest.raises(FileNotFoundError, match="missing.json"):
        demo.fit(points, scheme=str(tmp_path / "missing.json"))
    with pytest.raises(OverflowError):
        demo.sample(-1)


def test_file_errors(demo, tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.csv"):
        cafm.read_landmarks(tmp_path / "nothing.csv")
    with pytest.raises(OSError):
        cafm.write_mesh(tmp_path / "no" / "dir" / "x.obj", demo.mean, demo.triangles)
    with pytest.raises(ValueError, match="unsupported mesh format"):
        cafm.write_mesh(tmp_path / "x.stl", demo.mean, demo.triangles)
    with pytest.raises(ValueError, match="vertex index"):
        cafm.write_mesh(tmp_path / "x.obj", demo.mean[:3], [[0, 1, 3]])
    with pytest.raises(ValueError, match="triangles"):
        cafm.write_mesh(tmp_path / "x.obj", demo.mean[:3], [[0, 1, -1]])
    assert not list(tmp_path.iterdir())  # nothing half-written
    with pytest.raises(FileNotFoundError, match="nothing.csv"):
        cafm.fit_dataset(demo, tmp_path / "nothing.csv", tmp_path / "out")
    with pytest.raises(ValueError, match="unknown output"):
        cafm.fit_dataset(demo, DEMO_LANDMARKS, tmp_path / "out", outputs="params,pictures")
    with pytest.raises(ValueError, match="unknown format"):
        cafm.fit_dataset(demo, DEMO_LANDMARKS, tmp_path / "out", format="xml")
    with pytest.raises(ValueError, match="cafm.Model or a path"):
        cafm.fit_dataset(42, DEMO_LANDMARKS, tmp_path / "out")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_fit_dataset_demo(demo, tmp_path):
    summary = cafm.fit_dataset(str(__import__("conftest").DEMO_MODEL), DEMO_LANDMARKS,
                               tmp_path, outputs="params,landmarks")
    assert summary["rows"] == 100 and summary["fitted"] + summary["failed"] == 100
    assert summary["options"]["lambda"] == 1.0  # the demo model's own λ
    assert (tmp_path / "params.csv").exists() and (tmp_path / "fitted_landmarks.csv").exists()
