#!/usr/bin/env python3
"""cafm's Python package against eos-py (https://github.com/patrikhuber/eos) on the same inputs,
in the same run.

    pip install ./crates/python eos-py numpy
    CAFM_MODEL_DIR=/path/to/CAFM python3 benches/python/bench_fit.py [SETS] [BATCH_ROWS]

SETS (default 1000) seeded landmark sets of the released model's 13 cafm13 vertices (known α,
random pose, 1 px noise, pixels with y down in a 500 × 500 image) are fitted one call at a time
by `cafm.Model.fit` and by eos's `fit_shape_and_pose` (the same full model: 1256 vertices, 49
components, the mesh's triangles; an identity landmark mapper on vertex-index names, eos's
default 5 iterations). Then BATCH_ROWS (default 10,000) rows are fitted by one
`Model.fit_batch` call (all cores, and one worker) and by a Python loop of eos-py. The two
sides take turns, three rounds, and each ratio is the median of the rounds' ratios (so that a
change in the machine's load moves both sides of a ratio alike). Within a round eos's loop runs
in five slices with one whole cafm measurement before each, and cafm's time is the mean of its
five: both sides then span the same seconds of the machine (a single 0.05 s batch against a
6 s loop would be at the mercy of whichever busy moment it fell on). Wall clock
(`time.perf_counter`), with the load average before and after.

eos's model: the mean, the basis B·diag(σ) as its "orthonormal" basis with unit eigenvalues
(so eos's coefficients c are α/σ, as in benches/eos/compare.py), the release's triangles, and
a one-component zero expression model (eos needs one).
eos computes in float32. The landmark RMSE of both, evaluated here in float64 (eos's through
its 3 × 4 affine camera), shows both fits are sane; the objectives are not comparable one to
one (eos's iteration also fits expression blendshapes and scales λ by its detector variance).
"""
import os
import statistics
import sys
import time

import numpy as np

import cafm
import eos

LAMBDA = 3000.0
SIZE = 500  # image width and height in pixels
CAFM13 = [589, 775, 780, 716, 73, 136, 120, 1104, 1094, 463, 453, 561, 581]


def rotation(pitch, yaw, roll):
    """R = Rz(roll)·Ry(yaw)·Rx(pitch), degrees."""
    p, y, r = np.radians([pitch, yaw, roll])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ ry @ rx


def make_sets(model, count, seed):
    """`count` pixel landmark sets (y down) from known α and pose, 1 px noise."""
    rng = np.random.default_rng(seed)
    sets = np.empty((count, 13, 2))
    for i in range(count):
        x = model.landmarks("cafm13", model.sample(seed * 1_000_000 + i))
        rot = rotation(*rng.uniform(-30, 30, 3))
        up = rng.uniform(100, 160) * x @ rot[:2].T + rng.uniform(200, 300, 2)
        sets[i] = np.column_stack([up[:, 0], SIZE - up[:, 1]]) + rng.normal(0, 1, (13, 2))
    return sets


def eos_model(model):
    k = model.n_components
    basis = (model.basis.reshape(k, -1).T * model.sigma).astype(np.float32)  # (3n, K)
    shape = eos.morphablemodel.PcaModel(
        model.mean.reshape(-1).astype(np.float32), basis, np.ones(k, dtype=np.float32),
        model.triangles.tolist())
    # fit_shape_and_pose needs an expression model (without one it fails on an empty
    # optional, with an empty blendshape list it crashes): one zero component changes nothing.
    n3 = 3 * model.n_vertices
    expression = eos.morphablemodel.PcaModel(
        np.zeros(n3, dtype=np.float32), np.zeros((n3, 1), dtype=np.float32),
        np.ones(1, dtype=np.float32), model.triangles.tolist())
    return eos.morphablemodel.MorphableModel(shape, expression, eos.morphablemodel.PcaModel())


def eos_fit(em, mapper, pixels):
    landmarks = [eos.core.Landmark(str(v), np.asarray(p, dtype=np.float32))
                 for v, p in zip(CAFM13, pixels)]
    return eos.fitting.fit_shape_and_pose(em, landmarks, mapper, SIZE, SIZE,
                                          lambda_identity=LAMBDA)


def eos_rmse(model, result, pixels):
    mesh, params, coeffs, _ = result
    alpha = model.sigma * np.asarray(coeffs, dtype=np.float64)
    x = model.shape(alpha)[CAFM13]
    cam = np.asarray(eos.fitting.get_3x4_affine_camera_matrix(params, SIZE, SIZE), dtype=np.float64)
    proj = (np.c_[x, np.ones(len(x))] @ cam.T)[:, :2]
    return float(np.sqrt(np.mean(np.sum((proj - pixels) ** 2, axis=1))))


def load():
    """The 1, 5 and 15 minute load averages: other work on the machine slows both sides."""
    return ", ".join(f"{x:.1f}" for x in os.getloadavg())


def timed(fn):
    """Wall time of one call of fn() (the rounds repeat it, in turns with the other side)."""
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


SLICES = 5


def interleaved(cafm, eos_items, eos_fn):
    """One round: eos_fn over `eos_items` in SLICES slices, each slice preceded by one timed
    call of every function in the dict `cafm`; returns ({name: mean time of its calls},
    eos's total time), so that each side is measured over the same stretch of time."""
    times = {name: [] for name in cafm}
    total = 0.0
    size = -(-len(eos_items) // SLICES)
    for start in range(0, len(eos_items), size):
        for name, fn in cafm.items():
            times[name].append(timed(fn))
        part = eos_items[start:start + size]
        total += timed(lambda: [eos_fn(p) for p in part])
    return {name: statistics.mean(v) for name, v in times.items()}, total


def main():
    sets_count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    rows = int(sys.argv[2]) if len(sys.argv) > 2 else 10_000
    model_dir = os.environ.get("CAFM_MODEL_DIR")
    if not model_dir:
        sys.exit("set CAFM_MODEL_DIR to the released CAFM model folder")
    model = cafm.Model.load(model_dir)
    em = eos_model(model)
    mapper = eos.core.LandmarkMapper()
    sets = make_sets(model, sets_count, seed=1)
    print(f"released model: {model.n_vertices} vertices, {model.n_components} components; "
          f"{sets_count} sets of 13 landmarks; lambda = {LAMBDA}; {os.cpu_count()} cores; "
          f"load average {load()}")

    # Per call, one set at a time, both from Python. The sides take turns, round by round,
    # and each round's ratio is of times measured seconds apart: the machine's load, which
    # can change several-fold within a minute, then moves both sides of a ratio alike.
    rounds = 3
    per = {"exact": [], "paper": [], "eos": []}
    calls = {method: (lambda m=method: [model.fit(p, method=m, image_height=SIZE) for p in sets])
             for method in ("exact", "paper")}
    for _ in range(rounds):
        cafm_t, eos_t = interleaved(calls, sets, lambda p: eos_fit(em, mapper, p))
        for method in ("exact", "paper"):
            per[method].append(cafm_t[method] / sets_count * 1e6)
        per["eos"].append(eos_t / sets_count * 1e6)
    cafm_rmse = np.mean([model.fit(p, image_height=SIZE).rmse for p in sets])
    eos_rmse_mean = np.mean([eos_rmse(model, eos_fit(em, mapper, p), p) for p in sets])
    med = {k: statistics.median(v) for k, v in per.items()}
    print(f"per call (median of {rounds} rounds, the sides taking turns):")
    print(f"  cafm Model.fit exact      {med['exact']:9.1f} us   landmark RMSE {cafm_rmse:.2f} px")
    print(f"  cafm Model.fit paper      {med['paper']:9.1f} us")
    print(f"  eos fit_shape_and_pose    {med['eos']:9.1f} us   landmark RMSE {eos_rmse_mean:.2f} px")
    for method in ("exact", "paper"):
        r = [e / c for e, c in zip(per["eos"], per[method])]
        print(f"  ratio eos / cafm {method} = {statistics.median(r):.1f}x "
              f"(rounds: {', '.join(f'{x:.1f}' for x in r)})")

    # A batch: one fit_batch call against a Python loop of eos over the same rows, in turns.
    batch_sets = make_sets(model, rows, seed=2)
    result = model.fit_batch(batch_sets, image_height=SIZE)
    assert result.ok.all(), [r for r in result.reasons if r][:3]
    batch = {"exact": [], "paper": [], "exact1": [], "paper1": [], "eos": []}
    calls = {}
    for method in ("exact", "paper"):
        calls[method] = (lambda m=method:
                         model.fit_batch(batch_sets, method=m, image_height=SIZE))
        # One worker: the lane path's own speed, without the parallel speed-up.
        calls[method + "1"] = (lambda m=method:
                               model.fit_batch(batch_sets, method=m, image_height=SIZE,
                                               threads=1))
    for _ in range(rounds):
        cafm_t, eos_t = interleaved(calls, batch_sets, lambda p: eos_fit(em, mapper, p))
        for name, t in cafm_t.items():
            batch[name].append(t)
        batch["eos"].append(eos_t)
    med = {k: statistics.median(v) for k, v in batch.items()}
    print(f"{rows} rows (median of {rounds} rounds, the sides taking turns):")
    for method in ("exact", "paper"):
        print(f"  cafm Model.fit_batch {method}  {med[method]:8.3f} s "
              f"(1 thread {med[method + '1']:.3f} s = {med[method + '1'] / rows * 1e6:.1f} us/row)")
    print(f"  Python loop of eos          {med['eos']:8.3f} s")
    for method in ("exact", "paper"):
        r = [e / c for e, c in zip(batch["eos"], batch[method])]
        print(f"  ratio eos loop / fit_batch {method} = {statistics.median(r):.0f}x "
              f"(rounds: {', '.join(f'{x:.0f}' for x in r)})")
    print(f"load average {load()}")


if __name__ == "__main__":
    main()
