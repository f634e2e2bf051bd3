"""NSGA-II (pymoo) over the paper's continuous design space, against dexmap sweep's grid front.

The 3-PUU of docs/model.md §7: a/Δd, b/Δd in [0.5, 4], l/Δd in [1, 4], α in [0°, 105°], with
b < a as a constraint (θ = 0, Δd = 2, η = 20° as in the paper's grid). Objectives: GDI and SUR,
both maximised. The budget of evaluations is the paper's grid (1568 designs); each generation is
one call of dexmap.evaluate (one batch). It prints the hypervolume of its front and of the front
of `dexmap sweep` on the grid (the same reference point, (GDI, SUR) = (0, 0)) and plots both.

As the sweep's front, it leaves out designs that are under-resolved or have SUR > 1 (a
workspace that leaves the robot's size V*): they are infeasible to the optimiser.

    python pareto_nsga2.py                     # the full budget, res 64
    python pareto_nsga2.py --budget 112 --res 16 --plot front.png
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem
from pymoo.indicators.hv import HV
from pymoo.optimize import minimize

import dexmap

# The paper's ranges: a/Δd, b/Δd, l/Δd, α (degrees).
LOWER = np.array([0.5, 0.5, 1.0, 0.0])
UPPER = np.array([4.0, 4.0, 4.0, 105.0])
PAPER_GRID_DESIGNS = 1568


class PaperProblem(Problem):
    """Maximise GDI and SUR (pymoo minimises: their negatives) subject to b < a."""

    def __init__(self, res: int, backend: str):
        super().__init__(n_var=4, n_obj=2, n_ieq_constr=2, xl=LOWER, xu=UPPER)
        self.res = res
        self.backend = backend
        self.evaluations = 0
        self.seconds = 0.0
        # Every ranked design evaluated, (GDI, SUR): its front is the optimiser's answer, as
        # the grid's front is that of every grid design.
        self.archive = []

    def _evaluate(self, x, out, *args, **kwargs):
        # b >= a is a valid design (the constraint is the paper's): evaluated, and infeasible.
        columns = {
            "mechanism": "3-puu",
            "ratios": True,
            "a": x[:, 0],
            "b": x[:, 1],
            "l": x[:, 2],
            "alpha": x[:, 3],
            "theta": 0.0,
            "stroke": 2.0,
            "cone": 20.0,
        }
        t = time.perf_counter()
        r = dexmap.evaluate(columns, res=self.res, backend=self.backend)
        self.seconds += time.perf_counter() - t
        self.evaluations += len(x)
        ranked = ~r["under_resolved"] & ~r["sur_above_one"] & (r["feasible_voxels"] > 0)
        out["F"] = np.column_stack([-r["gdi"], -r["sur"]])
        keep = ranked & (x[:, 1] < x[:, 0])
        self.archive.extend(zip(r["gdi"][keep], r["sur"][keep]))
        out["G"] = np.column_stack(
            [x[:, 1] - x[:, 0] + 1e-9, np.where(ranked, -1.0, 1.0)]
        )


def front_of(points: np.ndarray) -> np.ndarray:
    """The points of (GDI, SUR) not dominated by another (both maximised), by increasing SUR."""
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points >= p, axis=1) & np.any(points > p, axis=1))
        if not dominated:
            keep.append(i)
    front = np.unique(points[keep], axis=0)
    return front[np.argsort(front[:, 1])]


def hypervolume(front: np.ndarray) -> float:
    """The area (GDI, SUR) dominated by the front above the reference point (0, 0)."""
    if len(front) == 0:
        return 0.0
    return float(HV(ref_point=np.array([0.0, 0.0]))(-front))


def grid_front(res: int, backend: str):
    """The Pareto front of `dexmap sweep` on the paper's grid: its summary.json's front."""
    import json
    import os

    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        dexmap.sweep(None, res=res, backend=backend, out=os.path.join(out, "sweep"))
        seconds = time.perf_counter() - t
        with open(os.path.join(out, "sweep", "summary.json")) as f:
            summary = json.load(f)
    front = np.array([[c["gdi"], c["sur"]] for c in summary["pareto_front"]])
    return front, summary["designs"], seconds


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", type=int, default=PAPER_GRID_DESIGNS, help="evaluations (default: the grid's 1568)")
    p.add_argument("--pop", type=int, default=56, help="population size (default 56: 28 generations)")
    p.add_argument("--res", type=int, default=64, help="voxels along the longest edge (default 64, the sweep's)")
    p.add_argument("--backend", default="auto", help="auto, gpu or cpu")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--plot", default="pareto_nsga2.png", help="the plot's file ('' for none)")
    args = p.parse_args(argv)

    problem = PaperProblem(args.res, args.backend)
    minimize(
        problem,
        NSGA2(pop_size=args.pop),
        ("n_eval", args.budget),
        seed=args.seed,
        verbose=False,
    )
    archive = np.array(problem.archive).reshape(-1, 2)
    nsga_front = front_of(archive) if len(archive) else np.empty((0, 2))
    grid, grid_designs, grid_seconds = grid_front(args.res, args.backend)

    hv_nsga, hv_grid = hypervolume(nsga_front), hypervolume(grid)
    print(f"NSGA-II: {problem.evaluations} evaluations in {problem.seconds:.1f} s, front of {len(nsga_front)} designs, hypervolume {hv_nsga:.5f}")
    print(f"grid:    {grid_designs} designs in {grid_seconds:.1f} s, front of {len(grid)} designs, hypervolume {hv_grid:.5f}")
    print(f"ratio:   {hv_nsga / hv_grid if hv_grid > 0 else float('nan'):.4f} (reference point GDI = 0, SUR = 0, res {args.res})")

    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.5))
        ax.plot(grid[:, 1], grid[:, 0], "o-", label=f"dexmap sweep grid ({grid_designs} designs), HV {hv_grid:.4f}")
        ax.plot(nsga_front[:, 1], nsga_front[:, 0], "s--", label=f"NSGA-II ({problem.evaluations} evaluations), HV {hv_nsga:.4f}")
        ax.set_xlabel("SUR")
        ax.set_ylabel("GDI")
        ax.set_title(f"3-PUU Pareto fronts, res {args.res}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"plot:    {args.plot}")
    return {"hv_nsga": hv_nsga, "hv_grid": hv_grid, "evaluations": problem.evaluations, "front": nsga_front, "grid_front": grid}


if __name__ == "__main__":
    main()
