"""What a user driving dexmap from numpy and pathlib passes, as found by trying it: each case
pinned to the behaviour it now has."""

import math
import pathlib

import numpy as np
import pytest

import dexmap

DESIGN = dict(ratios=True, a=3, b=2, l=4, alpha=75, stroke=2)
# A design that cannot be assembled (l < a - b): its workspace is empty for certain.
UNASSEMBLED = dict(ratios=True, a=200, b=2, l=4, alpha=75, stroke=2)
SMALL_GRID = {"ratios": True, "a": [2.5, 3], "b": [1.5], "l": [3.5], "alpha": [75], "res": 16}


@pytest.mark.parametrize("preset", ["paper-max-volume", "rotary-delta"])
def test_non_finite_or_huge_joints_and_points_are_refused(preset):
    # Seen: fk gave ok=True with p all NaN for NaN, inf and 1e300 joints; ik coded them no_ik.
    for bad in [np.nan, np.inf, -np.inf, 1e300, 2e12]:
        with pytest.raises(ValueError, match=r"joints\[1\] .* finite, \|v\| <= 1e12"):
            dexmap.fk(preset, [[0, 0, 0], [bad, 0, 0]])
        with pytest.raises(ValueError, match=r"points\[0\] .* finite, \|v\| <= 1e12"):
            dexmap.ik(preset, [[0, bad, 0]])
    # The bound itself is in range.
    assert dexmap.fk(preset, [[1e12, 0, 0]])["ok"].shape == (1,)


def test_numpy_truth_values_are_truth_values():
    # Seen: ratios=np.True_ was refused as "ratios = '1.0' must be true or false".
    want = dexmap.evaluate(DESIGN, res=16, backend="cpu")["volume"]
    for truth in [np.True_, np.array([True])[0]]:
        got = dexmap.evaluate({**DESIGN, "ratios": truth}, res=16, backend="cpu")["volume"]
        assert got.tolist() == want.tolist()
    mask = np.array([True, True])
    got = dexmap.evaluate({**DESIGN, "ratios": mask, "a": [3, 3]}, res=16, backend="cpu")
    assert got["volume"].tolist() == [want[0]] * 2
    # ... and, as Python's True, not a number: alpha = [1, 1, 0] was read from a bool array.
    with pytest.raises(ValueError, match="alpha = 'true' is not a number"):
        dexmap.evaluate({**DESIGN, "alpha": np.array([True, True, False])}, backend="cpu")


def test_complex_values_are_refused_not_cut_to_their_real_part():
    # Seen: a complex column lost its imaginary part with only a numpy warning.
    with pytest.raises(ValueError, match="alpha .* complex"):
        dexmap.evaluate({**DESIGN, "alpha": np.array([75 + 5j, 45])}, backend="cpu")
    for value in [75 + 0j, np.complex64(75), np.clongdouble(75)]:
        with pytest.raises(ValueError, match="complex"):
            dexmap.designs({**DESIGN, "alpha": value})


def test_integer_names_keep_their_digits():
    # Seen: name=np.array([7, 8]) gave the names '7.0' and '8.0'.
    got = dexmap.designs({**DESIGN, "name": np.array([7, 8]), "a": [3, 3]})
    assert [d["name"] for d in got] == ["7", "8"]
    for kind in [np.int8, np.uint16, np.longlong, np.ulonglong]:
        assert dexmap.designs({**DESIGN, "name": kind(7)})[0]["name"] == "7", kind


def test_paths_are_taken_as_design_and_grid_files(tmp_path, monkeypatch):
    # Seen: pathlib.Path was refused as "designs must be a preset's name, a dict, ... not PosixPath".
    design = tmp_path / "d.toml"
    design.write_text('ratios = true\na = 3\nb = 2\nl = 4\nalpha = 75\nstroke = 2\n')
    want = dexmap.evaluate(str(design), res=16, backend="cpu")["volume"].tolist()
    assert dexmap.evaluate(design, res=16, backend="cpu")["volume"].tolist() == want
    assert dexmap.evaluate([design], res=16, backend="cpu")["volume"].tolist() == want
    assert dexmap.evaluate({"preset": design}, res=16, backend="cpu")["volume"].tolist() == want
    assert dexmap.field(design, res=16, backend="cpu").feasible_voxels > 0
    assert dexmap.ik(design, [0, 0, -7])["reason"].shape == (1,)
    assert dexmap.fk(design, [0, 0, 0])["ok"].shape == (1,)
    # A path object is a file, even one named like a preset.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper-max-sur").write_text(design.read_text())
    as_file = dexmap.evaluate(pathlib.Path("paper-max-sur"), res=16, backend="cpu")
    assert as_file["volume"].tolist() == want
    assert dexmap.evaluate("paper-max-sur", res=16, backend="cpu")["volume"].tolist() != want
    grid = tmp_path / "g.toml"
    grid.write_text('ratios = true\na = [2.5, 3]\nb = [1.5]\nl = [3.5]\nalpha = [75]\nres = 16\n')
    by_path = dexmap.sweep(grid, backend="cpu")
    assert by_path["gdi"].tolist() == dexmap.sweep(str(grid), backend="cpu")["gdi"].tolist()


def test_an_empty_field_has_no_gdi():
    # Seen: GDI = 0.0 for an unassembled design, where evaluate gives NaN ("never 0").
    f = dexmap.field(UNASSEMBLED, res=16, backend="cpu")
    assert f.shape == (0, 0, 0) and f.feasible_voxels == 0
    assert math.isnan(f.gdi)
    assert math.isnan(dexmap.evaluate(UNASSEMBLED, res=16, backend="cpu")["gdi"][0])
    with pytest.raises(ValueError, match="empty"):
        f.to_pyvista()


def test_sweep_steps_without_a_folder_are_refused(tmp_path, monkeypatch):
    # Seen: without out, tol, refine, force and resume were ignored without a word.
    monkeypatch.chdir(tmp_path)
    for kw in [dict(tol=0.01), dict(refine=True), dict(force=True), dict(resume=True)]:
        with pytest.raises(ValueError, match=f"{next(iter(kw))} needs out="):
            dexmap.sweep(SMALL_GRID, backend="cpu", **kw)
    with pytest.raises(ValueError, match="tol, refine need out="):
        dexmap.sweep(SMALL_GRID, backend="cpu", tol=0.01, refine=True)
    # Seen: out="" wrote results.csv, summary.json, ... into the current folder.
    with pytest.raises(ValueError, match="out = '' is not a folder"):
        dexmap.sweep(SMALL_GRID, backend="cpu", out="")
    assert list(tmp_path.iterdir()) == []


def test_sweep_folder_errors_speak_in_keywords(tmp_path):
    # Seen: "pass --resume ... --force"; and a file given as out raised RuntimeError.
    out = tmp_path / "s"
    dexmap.sweep(SMALL_GRID, backend="cpu", out=out)
    with pytest.raises(ValueError) as e:
        dexmap.sweep(SMALL_GRID, backend="cpu", out=out)
    assert "resume=True" in str(e.value) and "force=True" in str(e.value)
    assert "--" not in str(e.value)
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        dexmap.sweep(SMALL_GRID, backend="cpu", out=a_file)


@pytest.mark.parametrize("keyword", ["res", "threads", "tol", "min_inv_cond", "max_res"])
def test_truth_values_are_not_numbers_for_keywords(keyword):
    # Seen: threads=True, tol=True and min_inv_cond=True were taken as 1.
    with pytest.raises(TypeError, match=f"{keyword} must be a number"):
        dexmap.evaluate(DESIGN, backend="cpu", **{keyword: True})
