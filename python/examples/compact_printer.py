"""The most compact linear-delta printer that holds a Ø200 × 250 mm build cylinder with 1/κ ≥ 0.3.

Differential evolution (pymoo's DE, feasibility first under constraints) over continuous a (rail radius), b (effector joint
radius), l (rod length) and the stroke, minimising the frame size 2a + l + stroke (the grid
file's objective, assets/grids/linear-delta-printer.toml) subject to the requirement: both its
margins (diameter and height, from dexmap's required-region fit) at or above 0. Each generation
is one dexmap.evaluate call. The answer is then confirmed at the resolution it needs (``tol``:
doubling until V and GDI are within 2 % and the requirement's answer is decided) and compared
with the grid sweep's answer (dexmap sweep on the printer grid with this requirement, its own
answer confirmed on finer grids).

    python compact_printer.py                       # the full budget, res 64, the grid's steps
    python compact_printer.py --budget 60 --res 24 --grid-step 50
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np
from pymoo.algorithms.soo.nonconvex.de import DE
from pymoo.core.problem import Problem
from pymoo.optimize import minimize

import dexmap

REQUIRE = "cylinder=200,250"
MIN_INV_COND = 0.3
OBJECTIVE = "2*a + stroke + l"
# a, b, l, stroke (mm): the printer grid's ranges.
LOWER = np.array([100.0, 30.0, 200.0, 200.0])
UPPER = np.array([300.0, 50.0, 400.0, 400.0])
FIXED = {"mechanism": "3-puu", "unit": "mm", "ratios": False, "alpha": 90.0, "theta": 0.0, "cone": 30.0}


def columns(x: np.ndarray) -> dict:
    return {**FIXED, "a": x[:, 0], "b": x[:, 1], "l": x[:, 2], "stroke": x[:, 3]}


def size(x: np.ndarray) -> np.ndarray:
    """The objective, 2a + l + stroke."""
    return 2 * x[:, 0] + x[:, 2] + x[:, 3]


class CompactPrinter(Problem):
    def __init__(self, res: int, backend: str):
        super().__init__(n_var=4, n_obj=1, n_ieq_constr=2, xl=LOWER, xu=UPPER)
        self.res, self.backend = res, backend
        self.evaluations, self.seconds = 0, 0.0

    def _evaluate(self, x, out, *args, **kwargs):
        t = time.perf_counter()
        r = dexmap.evaluate(
            columns(x), res=self.res, backend=self.backend, require=REQUIRE, min_inv_cond=MIN_INV_COND
        )
        self.seconds += time.perf_counter() - t
        self.evaluations += len(x)
        out["F"] = size(x)
        # Held where both margins' lower ends are >= 0 (dexmap's `holds`); the margins
        # themselves guide the search toward it.
        out["G"] = np.column_stack([-r["req_diameter_margin_lo"], -r["req_height_margin_lo"]])


def printer_grid(step: float) -> dict:
    """The printer grid (assets/grids/linear-delta-printer.toml) with this requirement."""
    return {
        **{k: v for k, v in FIXED.items() if k != "mechanism"},
        "a": {"from": 100, "to": 300, "step": step},
        "b": [30, 40, 50],
        "l": {"from": 200, "to": 400, "step": step},
        "stroke": [200, 250, 300, 350, 400],
        "filters": ["b < a"],
        "require": REQUIRE,
        "min_inv_cond": MIN_INV_COND,
        "minimize": OBJECTIVE,
    }


def grid_answer(step: float, res: int, backend: str):
    """dexmap sweep's answer on the grid: its confirmed most compact design, or None."""
    with tempfile.TemporaryDirectory() as out:
        folder = os.path.join(out, "sweep")
        t = time.perf_counter()
        rows = dexmap.sweep(printer_grid(step), res=res, backend=backend, out=folder)
        seconds = time.perf_counter() - t
        with open(os.path.join(folder, "summary.json")) as f:
            required = json.load(f)["required"]
    winner = (required.get("confirmation") or {}).get("winner")
    if winner is None:
        return None, len(rows["index"]), seconds
    [at] = np.flatnonzero(rows["index"] == winner)
    return {k: rows[k][at] for k in ("a", "b", "l", "stroke", "objective")}, len(rows["index"]), seconds


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", type=int, default=1200, help="evaluations (default 1200)")
    p.add_argument("--pop", type=int, default=40)
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--tol", type=float, default=0.02, help="the confirmation's relative error")
    p.add_argument("--grid-step", type=float, default=10.0, help="the grid's step of a and l (mm; the file's is 10)")
    p.add_argument("--backend", default="auto")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)

    problem = CompactPrinter(args.res, args.backend)
    result = minimize(problem, DE(pop_size=args.pop), ("n_eval", args.budget), seed=args.seed, verbose=False)
    print(f"optimiser: {problem.evaluations} evaluations in {problem.seconds:.1f} s")
    answer = None
    if result.X is None:
        print("optimiser: no design found that holds the cylinder")
    else:
        x = np.atleast_2d(result.X)
        confirmed = dexmap.evaluate(
            columns(x), res=args.res, tol=args.tol, max_res=256, backend=args.backend,
            require=REQUIRE, min_inv_cond=MIN_INV_COND,
        )
        answer = {
            "a": x[0, 0], "b": x[0, 1], "l": x[0, 2], "stroke": x[0, 3], "objective": size(x)[0],
            "holds": bool(confirmed["req_holds"][0]), "answer": confirmed["req_answer"][0],
            "resolution": int(confirmed["resolution"][0]), "tol_reached": bool(confirmed["tol_reached"][0]),
        }
        print(
            f"optimiser: a = {answer['a']:.1f}, b = {answer['b']:.1f}, l = {answer['l']:.1f}, stroke = {answer['stroke']:.1f} mm:"
            f" 2a + l + stroke = {answer['objective']:.1f} mm; at res {answer['resolution']} it {answer['answer']}"
            f" (tol {args.tol} {'reached' if answer['tol_reached'] else 'not reached'})"
        )
    grid, designs, seconds = grid_answer(args.grid_step, args.res, args.backend)
    if grid is None:
        print(f"grid:      {designs} designs in {seconds:.1f} s: none confirmed to hold")
    else:
        print(
            f"grid:      {designs} designs in {seconds:.1f} s: a = {grid['a']:.0f}, b = {grid['b']:.0f}, l = {grid['l']:.0f},"
            f" stroke = {grid['stroke']:.0f} mm: 2a + l + stroke = {grid['objective']:.1f} mm"
        )
    if grid is not None and answer is not None:
        print(f"difference: {answer['objective'] - grid['objective']:+.1f} mm (optimiser − grid)")
    return {"answer": answer, "grid": grid, "evaluations": problem.evaluations}


if __name__ == "__main__":
    main()
