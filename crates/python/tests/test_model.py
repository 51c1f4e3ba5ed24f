"""The model's arrays and shapes against numpy's reading of the released files (eq. 2)."""

import numpy as np
import pytest

import cafm
from conftest import DEMO_MODEL

CAFM13 = [589, 775, 780, 716, 73, 136, 120, 1104, 1094, 463, 453, 561, 581]


def test_release_arrays_equal_the_npy_files(release, model_dir):
    mean = np.load(model_dir / "meanFace.npy")  # (1, 3n), xyz interleaved
    pca = np.load(model_dir / "PCA.npy")  # (K, 3n), one component per row
    ev = np.load(model_dir / "shapeEV.npy")  # (K, 1)
    mesh = np.load(model_dir / "mesh.npy")  # (m, 3), Fortran order on disk
    n, k = mean.shape[1] // 3, pca.shape[0]
    assert (release.n_vertices, release.n_components) == (n, k) == (1256, 49)
    assert release.mean.dtype == np.float64 and release.mean.shape == (n, 3)
    assert np.array_equal(release.mean, mean.reshape(n, 3))
    assert release.basis.shape == (k, n, 3)
    assert np.array_equal(release.basis, pca.reshape(k, n, 3))
    assert np.array_equal(release.sigma, ev.reshape(k))
    assert release.triangles.shape == mesh.shape
    assert np.array_equal(release.triangles, mesh)
    assert release.schemes == ["cafm13", "cat9"]
    assert release.sigma_meaning == "regulariser_scale" and release.default_lam == 3000.0


def test_shape_is_eq2(release):
    alpha = release.sample(3)
    expected = release.mean + np.tensordot(alpha, release.basis, axes=1)
    got = release.shape(alpha)
    assert got.shape == (release.n_vertices, 3)
    scale = np.abs(release.basis).max() * np.abs(alpha).sum()
    assert np.abs(got - expected).max() <= 1e-13 * scale
    # No coefficients is the mean bit for bit; a short alpha pads with zeros.
    assert np.array_equal(release.shape([]), release.mean)
    assert np.array_equal(release.shape(alpha[:5]), release.shape(np.r_[alpha[:5], np.zeros(44)]))


def test_cafm13_landmarks_are_the_released_0_based_vertices(release):
    alpha = release.sample(11)
    assert np.array_equal(release.landmarks("cafm13", alpha), release.shape(alpha)[CAFM13])
    assert np.array_equal(release.landmarks("cafm13"), release.mean[CAFM13])
    names = release.landmark_names("cat9")
    assert names[:3] == ["left_eye", "right_eye", "mouth"] and len(names) == 9


def test_sample_spreads(release):
    z = release.sample(7, 1.0)
    assert np.array_equal(release.sample(7, 1.0), z)  # seeded
    assert not np.array_equal(release.sample(8, 1.0), z)
    assert np.array_equal(release.sample(7, 2.5), 2.5 * z)
    assert np.array_equal(release.sample(7, "sigma"), release.sigma * z)
    # The release's plausible spread is 1/√50, not its σ.
    assert np.array_equal(release.sample(7), (1 / np.sqrt(50)) * z)


def test_demo_model_file_loads():
    demo = cafm.Model.load(str(DEMO_MODEL))
    assert (demo.n_vertices, demo.n_components) == (642, 20)
    assert demo.sigma_meaning == "data_spread" and demo.default_lam == 1.0
    assert "cat9" in demo.schemes
    assert np.array_equal(demo.sample(1), demo.sigma * demo.sample(1, 1.0))


def test_write_mesh_obj_round_trip(demo, tmp_path):
    vertices = demo.shape(demo.sample(2))
    path = tmp_path / "head.obj"
    cafm.write_mesh(path, vertices, demo.triangles)
    v, f = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            f.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    assert np.array_equal(np.array(v), vertices)
    assert np.array_equal(np.array(f), demo.triangles)
    for ext in ("ply", "glb"):
        cafm.write_mesh(tmp_path / f"head.{ext}", vertices, demo.triangles.astype(np.int32))
        assert (tmp_path / f"head.{ext}").stat().st_size > vertices.size * 4


def test_read_landmarks_csv_equals_the_file():
    """Every cell of the demo CSV, read by Python's csv module, is where read_landmarks puts
    it (pixels as written, heights from the image_height column)."""
    import csv

    from conftest import DEMO_LANDMARKS

    names, points, heights = cafm.read_landmarks(DEMO_LANDMARKS)
    with open(DEMO_LANDMARKS, newline="") as f:
        rows = list(csv.DictReader(f))
    order = cafm.Model.load(DEMO_MODEL).landmark_names("cat9")
    assert points.shape == (len(rows), 9, 2) and heights.shape == (len(rows),)
    assert names == [r["image"] for r in rows]
    assert heights.tolist() == [float(r["image_height"]) for r in rows]
    cell = lambda text: float(text) if text else np.nan  # an empty cell is a missing landmark
    expected = [[[cell(r[f"{n}_x"]), cell(r[f"{n}_y"])] for n in order] for r in rows]
    assert np.isnan(expected).any()  # the demo rows have missing landmarks
    assert np.array_equal(points, expected, equal_nan=True)


def test_read_landmarks_from_a_pipe_equals_the_file(tmp_path):
    """A named pipe is read once: what format detection and the header read of it are kept
    for the rows, so every row arrives as from the file. The writer is a Python thread that
    starts after read_landmarks is blocked opening the pipe, so the read must release the GIL
    (a watchdog ends the process with a traceback if it does not, rather than hanging CI)."""
    import faulthandler
    import os
    import threading
    import time

    from conftest import DEMO_LANDMARKS

    fifo = tmp_path / "landmarks.csv"
    os.mkfifo(fifo)
    data = DEMO_LANDMARKS.read_bytes()

    def feed():
        time.sleep(0.3)  # let the reader block in open() first
        with open(fifo, "wb") as f:
            f.write(data)

    writer = threading.Thread(target=feed)
    writer.start()
    faulthandler.dump_traceback_later(60, exit=True)
    try:
        piped = cafm.read_landmarks(fifo)
    finally:
        faulthandler.cancel_dump_traceback_later()
        writer.join()
    names, points, heights = cafm.read_landmarks(DEMO_LANDMARKS)
    assert piped[0] == names and len(names) == 100
    assert np.array_equal(piped[1], points, equal_nan=True)
    assert np.array_equal(piped[2], heights, equal_nan=True)
