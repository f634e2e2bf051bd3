"""The examples, each with a small budget (their full budgets run by hand: python/README.md)."""

import importlib.util
import pathlib

import numpy as np
import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"

pytest.importorskip("pymoo")


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pareto_nsga2_small_budget(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    plot = tmp_path / "front.png"
    out = load("pareto_nsga2").main(["--budget", "112", "--pop", "28", "--res", "16", "--backend", "cpu", "--plot", str(plot)])
    assert out["evaluations"] == 112
    assert out["hv_grid"] > 0 and out["hv_nsga"] > 0
    # Fronts of (GDI, SUR) in [0, 1], non-dominated, by increasing SUR.
    for front in (out["front"], out["grid_front"]):
        assert np.all((front >= 0) & (front <= 1))
        assert np.all(np.diff(front[:, 1]) >= 0) and np.all(np.diff(front[:, 0]) <= 0)
    assert plot.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "hypervolume" in text and "ratio:" in text


def test_compact_printer_small_budget(capsys):
    out = load("compact_printer").main(["--budget", "120", "--pop", "20", "--res", "24", "--grid-step", "50", "--backend", "cpu"])
    assert out["evaluations"] == 120
    grid = out["grid"]
    assert grid is not None, "the coarse grid holds the cylinder with some design"
    assert grid["objective"] == 2 * grid["a"] + grid["l"] + grid["stroke"]
    answer = out["answer"]
    if answer is not None and answer["holds"]:
        # Held at the resolution it needed: the same sizes' frame as the grid's, or smaller.
        assert 900 < answer["objective"] < 1400
    assert "grid:" in capsys.readouterr().out
