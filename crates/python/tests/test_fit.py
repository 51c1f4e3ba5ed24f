"""Fitting from Python: the same bits as the CLI on real CAT annotations, round trips with
known truth, fit_batch against a loop of fit, and the GIL released while it works."""

import csv
import json
import os
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest

import cafm
from conftest import REPO, data_dir, project_pixels, rotation

# params.csv columns and the Fit attribute each one holds.
ANGLE = {"pitch": 0, "yaw": 1, "roll": 2}
# params.csv's `converged` words for Fit.convergence.
CONVERGED = {"converged": "true", "not_converged": "false", "fixed_iterations": "fixed"}


def fit_columns(fit):
    """A Fit as params.csv's numeric columns."""
    values = {"scale": fit.scale, "tx": fit.translation[0], "ty": fit.translation[1],
              "rmse_px": fit.rmse, "objective": fit.objective}
    for name, i in ANGLE.items():
        values[name] = fit.angles[i]
    for i in range(3):
        for j in range(3):
            values[f"r{i}{j}"] = fit.rotation[i, j]
    for i, a in enumerate(fit.alpha):
        values[f"alpha_{i}"] = a
    return values


def read_params(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def assert_same_bits(rows, release, scheme):
    """Every ok row of params.csv equals model.fit on the same pixels, bit for bit."""
    assert rows
    for row, (points, height) in rows:
        h = None if np.isnan(height) else float(height)
        fit = release.fit(points, scheme=scheme, image_height=h)
        assert row["status"] == "ok", row["reason"]
        for column, value in fit_columns(fit).items():
            # Rust writes shortest round-trip text: float() gives back the exact bits.
            assert float(row[column]) == value, (row["image"], column, row[column], value)
        assert int(row["iterations"]) == fit.iterations
        assert row["converged"] == CONVERGED[fit.convergence]


def cat_rows(release, folder, params):
    names, points, heights = cafm.read_landmarks(folder)
    by_image = {r["image"]: r for r in read_params(params)}
    assert sorted(by_image) == sorted(names)
    return [(by_image[n], (p, h)) for n, p, h in zip(names, points, heights)]


def test_cat9_equals_fit_dataset(release, tmp_path):
    cat9 = data_dir("CAFM_CAT9_DIR")
    summary = cafm.fit_dataset(release, cat9, tmp_path, outputs="params", threads=2)
    assert summary["rows"] == summary["fitted"] == 224 and summary["failed"] == 0
    assert summary["options"]["lambda"] == 3000.0 and summary["options"]["scheme"] == "cat9"
    assert json.loads((tmp_path / "summary.json").read_text())["rows"] == 224
    assert_same_bits(cat_rows(release, cat9, tmp_path / "params.csv"), release, "cat9")


def test_cat9_photos_with_jpeg_heights_equal_fit_dataset(release, tmp_path):
    photos = data_dir("CAFM_CAT9_PHOTOS_DIR")
    summary = cafm.fit_dataset(release, photos, tmp_path, outputs="params")
    assert summary["height_sources"]["jpeg"] == summary["rows"] > 0
    rows = cat_rows(release, photos, tmp_path / "params.csv")
    assert all(not np.isnan(h) for _, (_, h) in rows)  # heights read from the JPEGs
    assert_same_bits(rows, release, "cat9")


def xtask_command():
    """The CLI as users run it: `cargo xtask` (rebuilt when stale), else a built binary."""
    if os.environ.get("CAFM_XTASK"):
        return [os.environ["CAFM_XTASK"]]
    if shutil.which("cargo"):
        return ["cargo", "xtask"]
    built = REPO / "target" / "release" / "xtask"
    return [str(built)] if built.exists() else None


def test_cat9_equals_the_cli(release, model_dir, tmp_path):
    cat9 = data_dir("CAFM_CAT9_DIR")
    cmd = xtask_command()
    if cmd is None:
        pytest.skip("neither target/release/xtask nor cargo is available")
    subprocess.run([*cmd, "fit-dataset", "--model", str(model_dir), "--landmarks", str(cat9),
                    "--out", str(tmp_path), "--outputs", "params"],
                   check=True, cwd=REPO, capture_output=True)
    assert_same_bits(cat_rows(release, cat9, tmp_path / "params.csv"), release, "cat9")


def dense_scheme(tmp_path, vertices):
    path = tmp_path / "dense.json"
    path.write_text(json.dumps({
        "name": "dense",
        "landmarks": [{"name": f"v{v}", "vertex": int(v)} for v in vertices],
    }))
    return str(path)


@pytest.mark.parametrize("which", ["release", "demo"])
def test_round_trip_known_alpha_and_pose(which, request, tmp_path):
    """With more landmarks than unknowns, no noise and a tiny λ, eq. 8's minimum is the
    truth: α, f, R and t2d come back."""
    model = request.getfixturevalue(which)
    alpha = model.sample(5)
    vertices = np.arange(0, model.n_vertices, 5)  # 252 / 129 landmarks, 2N ≫ K + 6
    scheme = dense_scheme(tmp_path, vertices)
    scale, rot, t, height = 120.0, rotation(12.0, -25.0, 8.0), np.array([250.0, 210.0]), 480.0
    pixels = project_pixels(model.shape(alpha)[vertices], scale, rot, t, height)
    fit = model.fit(pixels, scheme=scheme, lam=1e-9, image_height=height)
    assert fit.converged and fit.rmse < 1e-7
    assert np.abs(fit.alpha - alpha).max() < 1e-6 * np.abs(alpha).max()
    assert abs(fit.scale - scale) < 1e-7 * scale
    assert np.abs(fit.rotation - rot).max() < 1e-8
    assert np.abs(fit.angles - [12.0, -25.0, 8.0]).max() < 1e-6
    assert np.abs(fit.translation - t).max() < 1e-6
    assert np.abs(fit.landmarks() - pixels).max() < 1e-6
    # Every vertex lands where eq. 3 puts the true shape.
    truth = project_pixels(model.shape(alpha), scale, rot, t, height)
    assert np.abs(fit.projected() - truth).max() < 1e-5
    assert np.abs(fit.shape() - model.shape(alpha)).max() < 1e-6


def test_cafm13_fit_is_at_least_as_good_as_the_truth(release):
    """13 landmarks cannot pin 49 components, but Exact minimises eq. 8, so its objective
    is at most the truth's (whose data term is 0): λ Σ (α/σ)²."""
    for seed in range(20):
        alpha = release.sample(seed)
        rot = rotation(*np.random.default_rng(seed).uniform(-30, 30, 3))
        pixels = project_pixels(release.landmarks("cafm13", alpha), 150.0, rot, [200, 180], 400.0)
        fit = release.fit(pixels, image_height=400.0)
        truth = release.default_lam * np.sum((alpha / release.sigma) ** 2)
        assert fit.objective <= truth * (1 + 1e-12)
        np.testing.assert_allclose(
            fit.objective,
            np.sum((fit.landmarks() - pixels) ** 2)
            + 3000.0 * np.sum((fit.alpha / release.sigma) ** 2),
            rtol=1e-9)
        paper = release.fit(pixels, image_height=400.0, method="paper")
        assert paper.method == "paper" and fit.objective <= paper.objective
        assert paper.convergence == "fixed_iterations" and not paper.converged
        assert fit.lam == 3000.0 and release.fit(pixels, lam=10.0).lam == 10.0


def test_any_memory_layout_gives_the_same_fit(release):
    """C order, Fortran order, negative strides, float32 and nested lists are the same
    points: the fast path for float64 arrays reads them in row-major order."""
    alpha = release.sample(6)
    pixels = project_pixels(release.landmarks("cafm13", alpha), 140.0, rotation(4, -9, 2),
                            [210, 190], 400.0)
    want = release.fit(pixels, image_height=400.0)
    for same in (np.asfortranarray(pixels), pixels[::-1][::-1], pixels[:, ::-1][:, ::-1],
                 np.ascontiguousarray(pixels.T).T, pixels.tolist()):
        got = release.fit(same, image_height=400.0)
        assert np.array_equal(got.alpha, want.alpha) and got.objective == want.objective
    batch = np.asfortranarray(np.stack([pixels, pixels + 1.0]))
    result = release.fit_batch(batch, image_height=400.0)
    assert np.array_equal(result.alpha[0], want.alpha)
    assert np.array_equal(result.alpha[1], release.fit(pixels + 1.0, image_height=400.0).alpha)


def test_image_height_only_moves_ty(release):
    alpha = release.sample(4)
    pixels = project_pixels(release.landmarks("cafm13", alpha), 150.0, rotation(5, 10, -3),
                            [200, 180], 400.0)
    with_h = release.fit(pixels, image_height=400.0)
    without = release.fit(pixels)
    np.testing.assert_allclose(with_h.alpha, without.alpha, atol=1e-7)
    np.testing.assert_allclose(with_h.translation, without.translation + [0, 400.0], atol=1e-6)
    np.testing.assert_allclose(with_h.landmarks(), without.landmarks(), atol=1e-6)
    assert with_h.image_height == 400.0 and without.image_height is None


def synthetic_points(model, scheme, rows, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for r in range(rows):
        alpha = model.sample(seed * 100000 + r)
        rot = rotation(*rng.uniform(-30, 30, 3))
        p = project_pixels(model.landmarks(scheme, alpha), rng.uniform(80, 160), rot,
                           rng.uniform(150, 300, 2), 480.0)
        out.append(p + rng.normal(0, 1.0, p.shape))
    return np.array(out)


def test_fit_batch_equals_a_loop_of_fit(release):
    points = synthetic_points(release, "cafm13", 60)
    points[3] = np.nan  # nothing present
    points[7, 2:] = np.nan  # 2 present: too few
    points[9, 0] = np.nan  # one missing: fitted
    heights = np.full(60, 480.0)
    heights[5] = np.nan  # unknown: flip about 0
    weights = np.linspace(0.5, 1.5, 13)
    for method in ("exact", "paper"):
        batch = release.fit_batch(points, method=method, image_height=heights, weights=weights)
        assert len(batch) == 60 and batch.alpha.shape == (60, 49)
        assert batch.ok.tolist() == [i not in (3, 7) for i in range(60)]
        for i in (3, 7):
            assert "too few landmarks" in batch.reasons[i]
            assert np.isnan(batch.alpha[i]).all() and np.isnan(batch.rotation[i]).all()
            assert np.isnan(batch.residuals[i]).all()
            assert batch.iterations[i] == -1 and not batch.converged[i]
            assert batch.convergence[i] is None
        for i in range(60):
            if not batch.ok[i]:
                with pytest.raises(ValueError, match="too few landmarks"):
                    release.fit(points[i], method=method, weights=weights, image_height=480.0)
                continue
            h = None if np.isnan(heights[i]) else heights[i]
            fit = release.fit(points[i], method=method, weights=weights, image_height=h)
            assert batch.reasons[i] is None
            assert np.array_equal(batch.alpha[i], fit.alpha)
            assert np.array_equal(batch.rotation[i], fit.rotation)
            assert np.array_equal(batch.angles[i], fit.angles)
            assert np.array_equal(batch.translation[i], fit.translation)
            assert batch.scale[i] == fit.scale and batch.rmse[i] == fit.rmse
            assert batch.objective[i] == fit.objective
            assert batch.loss_objective[i] == fit.loss_objective
            assert np.array_equal(batch.residuals[i], fit.residuals, equal_nan=True)
            assert batch.iterations[i] == fit.iterations and batch.converged[i] == fit.converged
            assert batch.convergence[i] == fit.convergence
    # Any thread count and chunking, the same bits: 1000 rows are several lane chunks, with
    # rows of two landmark masks interleaved.
    many = np.repeat(points, 17, axis=0)[:1000]
    one = release.fit_batch(many, threads=1)
    two = release.fit_batch(many, threads=2)
    assert np.array_equal(one.alpha, two.alpha, equal_nan=True)
    assert np.array_equal(one.objective, two.objective, equal_nan=True)
    for i in range(0, 1000, 97):
        if one.ok[i]:
            assert np.array_equal(one.alpha[i], release.fit(many[i]).alpha)


def test_fit_batch_releases_the_gil(demo):
    """A Python thread keeps running while fit_batch works (with the GIL held it could not
    run a single step until the call returned)."""
    points = np.repeat(synthetic_points(demo, "cat9", 50), 400, axis=0)  # 20,000 rows
    beats = []
    stop = threading.Event()

    def heartbeat():
        while not stop.is_set():
            beats.append(time.perf_counter())
            time.sleep(0.001)

    thread = threading.Thread(target=heartbeat)
    thread.start()
    try:
        time.sleep(0.01)
        start = time.perf_counter()
        batch = demo.fit_batch(points, scheme="cat9", image_height=480.0, threads=1)
        end = time.perf_counter()
    finally:
        stop.set()
        thread.join()
    assert batch.ok.all()
    during = [b for b in beats if start < b < end]
    assert len(during) >= 5, f"{len(during)} heartbeats in a {end - start:.3f} s fit_batch"
