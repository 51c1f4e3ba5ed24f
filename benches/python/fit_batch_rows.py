#!/usr/bin/env python3
"""The Python side of `Model.fit_batch`'s overhead measurement (the Rust side is
`benches/examples/fit_batch_rows.rs`, on the same rows):

    CAFM_MODEL_DIR=… python3 benches/python/fit_batch_rows.py dump FILE [ROWS]
    CAFM_MODEL_DIR=… python3 benches/python/fit_batch_rows.py fit FILE ROWS [REPS] [METHOD] [THREADS]

`dump` writes bench_fit.py's batch rows (`make_sets(model, ROWS, seed=2)`, default 10,000) as
raw little-endian float64 to FILE. `fit` fits the first ROWS rows of FILE by one
`fit_batch(…, image_height=500, threads=THREADS)` call per pass (THREADS default 1) and prints
the fastest pass's µs per row and Σ objective. Instructions per row: run `fit` under
`valgrind --tool=callgrind` (with OPENBLAS_NUM_THREADS=1, or OpenBLAS's idle threads add
noise) at two row counts and divide the difference of the totals by the difference of rows.
"""
import os
import sys
import time

import numpy as np

import cafm

SIZE = 500


def main():
    cmd, path = sys.argv[1], sys.argv[2]
    model = cafm.Model.load(os.environ["CAFM_MODEL_DIR"])
    if cmd == "dump":
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import bench_fit  # needs eos-py only to be importable

        rows = int(sys.argv[3]) if len(sys.argv) > 3 else 10_000
        bench_fit.make_sets(model, rows, seed=2).astype("<f8").tofile(path)
        return
    rows = int(sys.argv[3])
    reps = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    method = sys.argv[5] if len(sys.argv) > 5 else "exact"
    threads = int(sys.argv[6]) if len(sys.argv) > 6 else 1
    n = len(model.landmark_names("cafm13"))
    sets = np.fromfile(path, dtype="<f8").reshape(-1, n, 2)[:max(rows, 1)].copy()
    # Warm up: the prepared scheme, the worker pool, the workers' scratch.
    model.fit_batch(sets[:1], method=method, image_height=SIZE, threads=threads)
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        r = model.fit_batch(sets[:rows], method=method, image_height=SIZE, threads=threads)
        best = min(best, time.perf_counter() - t)
    print(f"python {method} rows {rows} threads {threads} reps {reps}: "
          f"{best / max(rows, 1) * 1e6:.2f} us/row, sum objective {np.nansum(r.objective):.17e}")


if __name__ == "__main__":
    main()
