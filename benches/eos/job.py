#!/usr/bin/env python3
"""The whole fit-dataset job against eos running the same alternating loop, in one run.

    pip install eos-py numpy
    cargo build --release -p xtask   # (with `--example`, cargo would build only the example)
    CAFM_MODEL_DIR=… python3 benches/eos/job.py [COUNT] [REPEATS]   # from the workspace root

Exports COUNT seeded landmark sets (default 10,000) with the Rust example `eos_inputs`
(the same sets as `compare.py`, also as a `fit-dataset` CSV), then times, in this one
invocation:

- the whole `target/release/xtask fit-dataset` process (start-up, model load, CSV parse,
  fits, params.csv written) with `--outputs params --threads 1`, for `--method paper` and
  `--method exact`;
- eos on the same sets: 10 iterations of `estimate_orthographic_projection_linear` +
  `fit_shape_to_landmarks_linear` per set (Algorithm 1, the loop of `compare.py`), the
  Python loop included.

The sides take turns, REPEATS (default 3) rounds of (paper, exact, eos), and each ratio is
the median of the rounds' ratios: the machine's load can change several-fold within a
minute, and in turns it moves both sides of a round alike. Prints the median seconds per job
and the ratios eos / cafm with each round's. Needs the released model (CAFM_MODEL_DIR):
fit-dataset reads the model from there.
"""
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compare  # noqa: E402  (the eos loop and the model export reader)


def main():
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    model_dir = os.environ.get("CAFM_MODEL_DIR")
    if not model_dir:
        sys.exit("set CAFM_MODEL_DIR to the released CAFM model folder")
    xtask = os.path.join("target", "release", "xtask")
    if not os.path.exists(xtask):
        sys.exit(f"{xtask} not found: run `cargo build --release -p xtask` first")
    work = tempfile.mkdtemp(prefix="cafm-eos-job-")
    compare.cargo("export", work, str(count))
    csv = os.path.join(work, "landmarks.csv")

    mean, basis, sigma = compare.load_model(os.path.join(work, "model.txt"))
    sets = np.loadtxt(os.path.join(work, "sets.txt"), ndmin=2).reshape(count, -1, 2)
    eos_fit = compare.make_eos_fit(mean, basis, sigma)

    def cafm_job(method, r):
        out = os.path.join(work, f"out-{method}-{r}")
        cmd = [xtask, "fit-dataset", "--model", model_dir, "--landmarks", csv, "--format", "csv",
               "--scheme", "cafm13", "--method", method, "--outputs", "params", "--threads", "1",
               "--out", out]
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        s = time.perf_counter() - t
        rows = sum(1 for _ in open(os.path.join(out, "params.csv"))) - 1
        assert rows == count, f"{method}: params.csv has {rows} rows, expected {count}"
        return s

    times = {"paper": [], "exact": [], "eos": []}
    for r in range(repeats):
        for method in ["paper", "exact"]:
            times[method].append(cafm_job(method, r))
        t = time.perf_counter()
        for u in sets:
            eos_fit(u)
        times["eos"].append(time.perf_counter() - t)

    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{count} rows, {mean.shape[0]} landmarks, {basis.shape[1]} components, one thread, "
          f"median of {repeats} rounds in turns")
    print(f"eos (Python bindings) Algorithm 1 loop:        {med['eos']:8.3f} s")
    for method in ["paper", "exact"]:
        r = [e / c for e, c in zip(times["eos"], times[method])]
        print(f"cafm fit-dataset --method {method:5s} (whole job): {med[method]:8.3f} s"
              f"   eos / cafm = {statistics.median(r):.1f} "
              f"(rounds: {', '.join(f'{x:.1f}' for x in r)})")


if __name__ == "__main__":
    main()
