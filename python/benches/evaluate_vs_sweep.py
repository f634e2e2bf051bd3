"""dexmap.evaluate on the paper grid's 1568 designs against `dexmap sweep`'s evaluation of them.

The sweep's evaluation time is the sum of its results.csv `seconds` column (each design's share
of its batch's wall time: the grid pass, without the summary and plots); the sweep's whole run
is timed too. dexmap.evaluate is timed from the call to the arrays in hand (numpy conversion
included), as is the in-memory dexmap.sweep. Each is the best of --repeat runs.

    python benches/evaluate_vs_sweep.py [--res 64] [--backend cpu] [--repeat 3]
"""

from __future__ import annotations

import argparse
import csv
import os
import pathlib
import subprocess
import tempfile
import time

import numpy as np

import dexmap

REPO = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--backend", default="cpu")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--bin", default=os.environ.get("DEXMAP_BIN", str(REPO / "target/release/dexmap")))
    args = p.parse_args()

    # The designs, as columns (the grid's own enumeration, from an in-memory sweep at res 8).
    grid = dexmap.sweep(None, res=8, backend=args.backend)
    columns = {
        "ratios": True,
        "a": grid["a_ratio"],
        "b": grid["b_ratio"],
        "l": grid["l_ratio"],
        "alpha": grid["alpha_deg"],
        "theta": 0.0,
        "stroke": 2.0,
        "cone": 20.0,
    }
    # Interleaved, so that a busy machine slows each alike.
    sweep_eval, sweep_wall, evaluate, in_memory = [], [], [], []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            subprocess.run(
                [args.bin, "--quiet", "sweep", "--res", str(args.res), "--backend", args.backend, "--out", out],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            sweep_wall.append(time.perf_counter() - t)
            with open(os.path.join(out, "results.csv")) as f:
                rows = list(csv.DictReader(f))
        sweep_eval.append(sum(float(r["seconds"]) for r in rows))
        t = time.perf_counter()
        got = dexmap.evaluate(columns, res=args.res, backend=args.backend)
        evaluate.append(time.perf_counter() - t)
        t = time.perf_counter()
        dexmap.sweep(None, res=args.res, backend=args.backend)
        in_memory.append(time.perf_counter() - t)
    # The same designs, the same numbers.
    assert np.array_equal(got["gdi"], np.array([float(r["gdi"]) for r in rows]))
    best = min(sweep_eval)
    print(f"{len(rows)} designs at res {args.res} on {got['backend'][0]}, best of {args.repeat}:")
    print(f"  dexmap sweep, its evaluation (Σ seconds): {best:.3f} s   (whole run {min(sweep_wall):.3f} s)")
    print(f"  dexmap.evaluate (to numpy):               {min(evaluate):.3f} s   ({100 * (min(evaluate) / best - 1):+.1f} %)")
    print(f"  dexmap.sweep in memory:                   {min(in_memory):.3f} s   ({100 * (min(in_memory) / best - 1):+.1f} %)")


if __name__ == "__main__":
    main()
