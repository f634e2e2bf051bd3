"""dexmap.field, ik, fk and sweep: shapes, codes, round trips, and the CLI's numbers."""

import csv
import json
import os

import numpy as np
import pytest
from conftest import in_ci

import dexmap

RUN_COLUMNS = {"seconds", "voxels_per_second"}


@pytest.mark.parametrize("preset", ["paper-max-volume", "rotary-delta"])
def test_field_shape_nan_and_reason(preset):
    f = dexmap.field(preset, res=32, backend="cpu")
    m = dexmap.evaluate(preset, res=32, backend="cpu")
    assert f.shape == (m["nx"][0], m["ny"][0], m["nz"][0])
    assert f.inv_condition.dtype == np.float32 and f.reason.dtype == np.uint8
    feasible = f.reason == 0
    assert np.all(np.isfinite(f.inv_condition[feasible]))
    assert np.all(np.isnan(f.inv_condition[~feasible]))
    assert np.all((f.inv_condition[feasible] > 0) & (f.inv_condition[feasible] <= 1))
    assert f.reason_names[0] == "feasible"
    assert f.reason.max() < len(f.reason_names)
    # The voxel centres of the evaluation's grid: the same feasible voxels, the same volume.
    assert f.feasible_voxels == int(feasible.sum()) == m["feasible_voxels"][0]
    assert f.volume == pytest.approx(m["volume"][0], rel=1e-12)
    assert f.gdi == pytest.approx(m["gdi"][0], rel=1e-6)
    assert f.spacing == m["voxel_size"][0]
    assert f.origin == (m["bbox_min_x"][0], m["bbox_min_y"][0], m["bbox_min_z"][0])
    # The outer layer is empty (the provable box's grid).
    assert not feasible[0].any() and not feasible[-1].any() and not feasible[:, :, 0].any()


def test_field_reason_codes_are_the_fail_counts():
    f = dexmap.field("paper-max-volume", res=24, backend="cpu")
    m = dexmap.evaluate("paper-max-volume", res=24, backend="cpu", symmetry=False)
    for code, name in enumerate(f.reason_names[1:], start=1):
        assert int((f.reason == code).sum()) == m["fail_" + name][0], name


def test_field_indexing_is_x_y_z():
    f = dexmap.field("paper-max-volume", res=24, backend="cpu")
    # A feasible voxel's centre is in the workspace: ik there is feasible with the same 1/κ.
    i, j, k = np.argwhere(f.reason == 0)[len(np.argwhere(f.reason == 0)) // 3]
    p = [f.centres(0)[i], f.centres(1)[j], f.centres(2)[k]]
    r = dexmap.ik("paper-max-volume", [p])
    assert r["feasible"][0]
    assert np.float32(r["inverse_condition"][0]) == f.inv_condition[i, j, k]


def _pyvista():
    """pyvista, which the test extras install: in CI its absence is a failure, not a skip."""
    try:
        import pyvista
    except ImportError:
        if in_ci():
            pytest.fail("pyvista is missing in CI: install the package's [test] extras")
        pytest.skip("pyvista is not installed")
    return pyvista


def test_exported_vti_read_by_pyvista_thresholds_to_the_volume(cli, tmp_path):
    # The check with a real reader: ParaView's default Threshold on the file `export`
    # writes keeps exactly the workspace (NaN outside), and its cells' volume is eval's V.
    pv = _pyvista()
    out = tmp_path / "w.vti"
    cli("export", "paper-max-volume", "--backend", "cpu", "--res", "32", "--out", out)
    want = json.loads(cli("eval", "paper-max-volume", "--backend", "cpu", "--res", "32", "--json"))
    grid = pv.read(str(out))
    inside = grid.threshold(0.0, scalars="inv_condition")
    assert inside.n_cells == want["feasible_voxels"]
    volume = inside.compute_cell_sizes(length=False, area=False).cell_data["Volume"].sum()
    assert volume == pytest.approx(want["volume"], rel=1e-6)
    assert str(grid.field_data["unit"][0]) == want["design"].get("unit", "units")


def test_field_of_a_huge_stroke_holds_the_voxels_eval_counts():
    # Regression: the field laid the provable box's grid, which a workspace a thousand times
    # smaller than its box (stroke 10^6) misses: a field with no feasible voxel.
    design = {"a": 3, "b": 2, "l": 4, "alpha": 75, "stroke": 1e6}
    f = dexmap.field(design, res=32, backend="cpu")
    r = dexmap.evaluate(design, res=32, backend="cpu")
    assert f.feasible_voxels == int(r["feasible_voxels"][0]) > 100
    assert f.volume == pytest.approx(float(r["volume"][0]), rel=1e-12)


def test_to_pyvista_threshold_gives_the_volume():
    _pyvista()
    f = dexmap.field("paper-max-volume", res=32, backend="cpu")
    grid = f.to_pyvista()
    assert grid.n_cells == f.inv_condition.size
    inside = grid.threshold(0.0, scalars="inv_condition")
    assert inside.n_cells == f.feasible_voxels
    volume = inside.compute_cell_sizes(length=False, area=False).cell_data["Volume"].sum()
    # VTK's cell sizes come from its float32 points.
    assert volume == pytest.approx(f.volume, rel=1e-6)


def test_ik_equals_the_cli(cli):
    p = [0.3, -0.2, -4.5]
    want = json.loads(cli("ik", "paper-max-volume", "--p=" + ",".join(map(str, p)), "--json"))
    got = dexmap.ik("paper-max-volume", [p])
    assert got["d"][0].tolist() == want["d"]
    assert got["cone_angles_deg"][0].tolist() == want["cone_angles_deg"]
    assert bool(got["feasible"][0]) == want["feasible"]
    if want["feasible"]:
        assert got["inverse_condition"][0] == want["inverse_condition"]
        assert got["reason"][0] == 0
    else:
        assert got["reason_names"][got["reason"][0]] == want["reason"]


def test_rotary_delta_ik_equals_the_cli_with_its_mode(cli):
    points = [[10.0, 20.0, -700.0], [0.0, 0.0, 200.0], [10.0, 20.0, -300.0]]
    got = dexmap.ik("rotary-delta", points)
    for i, p in enumerate(points):
        want = json.loads(cli("ik", "rotary-delta", "--p=" + ",".join(map(str, p)), "--json"))
        for key in ("angles_deg", "forearm_out_of_plane_deg"):
            assert [None if np.isnan(v) else v for v in got[key][i].tolist()] == want[key]
        assert got["mode"][i] == want["mode"]
    assert got["mode"][0] == "lower" and got["mode"][2] is None


UNASSEMBLED_DELTA = [
    "--mechanism=rotary-delta", "--base=240", "--platform=60", "--arm=300", "--forearm=450",
    "--theta-min=-60", "--theta-max=90", "--ball=30",
]


@pytest.mark.parametrize(
    "args, points",
    [
        # Feasible, unreachable, stroke low and high, both cone axes.
        (["paper-max-volume"], [[0, 0, -7.745966692414834], [30, 0, 0], [0, 0, 20],
                                [0, 0, -30], [-3, -4, -6], [4, 0, -7]]),
        # Feasible (lower mode), unreachable, angle low and high, ball joint, upper mode.
        (["rotary-delta"], [[30, -20, -750], [0, 0, -3000], [150, 400, -400],
                            [450, 0, -900], [0, 400, -400], [0, 0, 500]]),
        # A rotary delta whose reference pose cannot be assembled: its points are tested as any
        # (its workspace does not depend on that pose; seen: every point was no_ik).
        (UNASSEMBLED_DELTA, [[7.5, 26.7, -1.0], [0, 0, -3000]]),
        # A 3-PUU that cannot be assembled: every point is no_ik (the CLI's not_assembled).
        (["--a=8", "--b=1", "--l=2", "--alpha=45", "--stroke=2"], [[0, 0, -1], [0, 0, -3]]),
    ],
)
def test_ik_reasons_equal_the_cli(cli, args, points):
    """Each point tested once, in its ik report: the same verdict, reason and 1/κ as the CLI."""
    design = json.loads(cli("ik", *args, "--p=0,0,-1", "--json"))["design"]
    got = dexmap.ik(design, points)
    for i, p in enumerate(points):
        want = json.loads(cli("ik", *args, "--p=" + ",".join(map(str, p)), "--json"))
        assert bool(got["feasible"][i]) == want["feasible"]
        assert got["assembled"] == want["assembled"]
        name = got["reason_names"][got["reason"][i]]
        assert name == ("feasible" if want["feasible"] else
                        "no_ik" if want["reason"] == "not_assembled" else want["reason"])
        if want["feasible"]:
            assert got["inverse_condition"][i] == want["inverse_condition"]
        else:
            assert np.isnan(got["inverse_condition"][i])
        # Every constraint each limb fails (seen missing from Python's ik).
        assert got["reasons"][i] == want["reasons"]


@pytest.mark.parametrize("preset", ["paper-max-volume", "rotary-delta"])
def test_ik_of_no_points_keeps_the_shapes(preset):
    r = dexmap.ik(preset, np.zeros((0, 3)))
    joints = r["d"] if "d" in r else r["angles_deg"]
    assert joints.shape == (0, 3)
    if "cone_angles_deg" in r:
        assert r["cone_angles_deg"].shape == (0, 3, 2)
    f = dexmap.fk(preset, np.zeros((0, 3)))
    assert f["p"].shape == (0, 3)


@pytest.mark.parametrize("preset", ["paper-max-volume", "linear-delta", "rotary-delta"])
def test_ik_fk_round_trip(preset):
    f = dexmap.field(preset, res=20, backend="cpu")
    idx = np.argwhere(f.reason == 0)[::7]
    points = np.stack([f.centres(a)[idx[:, a]] for a in range(3)], axis=1)
    ik = dexmap.ik(preset, points)
    assert ik["feasible"].all() and ik["assembled"]
    joints = ik["d"] if "d" in ik else ik["angles_deg"]
    assert joints.shape == (len(points), 3)
    fk = dexmap.fk(preset, joints)
    assert fk["ok"].all()
    scale = np.abs(points).max()
    np.testing.assert_allclose(fk["p"], points, atol=1e-9 * scale)
    key = "within_stroke" if "d" in ik else "within_limits"
    assert fk[key].all()


def test_ik_out_of_reach_is_nan_and_coded():
    r = dexmap.ik("paper-max-volume", [[0, 0, -1e6], [0, 0, -4.0]])
    assert not r["feasible"][0] and np.isnan(r["inverse_condition"][0])
    assert r["reason_names"][r["reason"][0]] == "no_ik"
    assert np.isnan(r["d"][0]).all()
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        dexmap.ik("paper-max-volume", [[1, 2]])


SMALL_GRID = {
    "ratios": True,
    "a": {"from": 2, "to": 3, "step": 0.5},
    "b": [1.0, 1.5],
    "l": [2.5, 3.5],
    "alpha": [30, 75],
    "filters": ["b < a"],
    "res": 24,
}


def test_sweep_of_a_dict_equals_the_cli_results_csv(cli, tmp_path):
    lines = []
    for k, v in SMALL_GRID.items():
        if isinstance(v, dict):
            v = "{ " + ", ".join(f"{kk} = {vv}" for kk, vv in v.items()) + " }"
        elif isinstance(v, list):
            v = json.dumps(v)
        elif isinstance(v, bool):
            v = str(v).lower()
        lines.append(f"{k} = {v}")
    path = tmp_path / "grid.toml"
    path.write_text("\n".join(lines) + "\n")
    cli("sweep", path, "--out", tmp_path / "out", "--backend", "cpu")
    with open(tmp_path / "out" / "results.csv") as fh:
        table = list(csv.DictReader(fh))
    got = dexmap.sweep(SMALL_GRID, backend="cpu")
    from_file = dexmap.sweep(str(path), backend="cpu")
    assert list(got) == list(table[0])
    assert len(got["index"]) == len(table) == 3 * 2 * 2 * 2
    for i, want in enumerate(table):
        for key, cell in want.items():
            if key in RUN_COLUMNS:
                continue
            value = got[key][i]
            assert np.array_equal(value, from_file[key][i]), key
            if isinstance(value, str):
                assert cell == value, key
            elif value.dtype == np.bool_:
                assert cell == str(bool(value)).lower(), key
            else:
                assert float(cell) == float(value), f"row {i} column {key}"


def test_sweep_writes_nothing_without_out(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    dexmap.sweep(SMALL_GRID, backend="cpu")
    assert os.listdir(tmp_path) == []


def test_sweep_into_a_folder_returns_its_results(tmp_path):
    got = dexmap.sweep(SMALL_GRID, backend="cpu", out=tmp_path / "s")
    for name in ["results.csv", "summary.json", "sweep.json"]:
        assert (tmp_path / "s" / name).exists(), name
    again = dexmap.sweep(SMALL_GRID, backend="cpu")
    assert got["gdi"].tolist() == again["gdi"].tolist()
    with pytest.raises(ValueError, match="exists"):
        dexmap.sweep(SMALL_GRID, backend="cpu", out=tmp_path / "s")


def test_sweep_grid_errors_are_value_errors():
    with pytest.raises(ValueError, match="alpha"):
        dexmap.sweep({**SMALL_GRID, "alpha": [200]}, backend="cpu")
    with pytest.raises(ValueError, match="minimize ranks .* give require="):
        dexmap.sweep(SMALL_GRID, minimize="2*a + l", backend="cpu")
    with pytest.raises(ValueError, match="no length 'forearm'"):
        dexmap.sweep(SMALL_GRID, minimize="forearm", require="cylinder=1,1", backend="cpu")


def test_grid_dict_errors_name_the_key_not_a_line_of_generated_text():
    # Found by trying: a dict's errors cited "line 2, column 9" of the TOML made from it.
    cases = [
        ({**SMALL_GRID, "bogus": 3}, "key `bogus`: unknown key"),
        ({**SMALL_GRID, "a": {"from": 1, "to": "x"}}, "key `a`: "),
        ({**SMALL_GRID, "require": "cylinder 3x"}, r"\(in the grid dict\)"),
    ]
    for grid, message in cases:
        with pytest.raises(ValueError, match=message) as caught:
            dexmap.sweep(grid, backend="cpu")
        assert "line" not in str(caught.value), caught.value
        assert "column" not in str(caught.value), caught.value


def test_designs_validates_and_multiplies_ratios_out():
    [d] = dexmap.designs({"ratios": True, "a": 3, "b": 2, "l": 4, "alpha": 75, "stroke": 2})
    assert (d["a"], d["b"], d["l"], d["mechanism"]) == (6.0, 4.0, 8.0, "3-puu")


def test_a_rotary_delta_unassembled_at_its_reference_pose_keeps_its_workspace():
    # Seen: every point of such a design was no_ik and its volume 0, though its points pass
    # every constraint of the model.
    design = {
        "mechanism": "rotary-delta",
        "base": 213.5239832181322,
        "platform": 82.56463475455871,
        "arm": 394.23392831767046,
        "forearm": 383.1346716738816,
        "theta_min": 13.51323652393367,
        "theta_max": 81.5625542306415,
        "ball": 55.30030862590379,
    }
    got = dexmap.evaluate(design, res=24, backend="cpu")
    assert not got["assembled"][0] and got["volume"][0] > 4e7
    field = dexmap.field(design, res=24, backend="cpu")
    assert field.feasible_voxels == 382
    i, j, k = np.argwhere(field.reason == 0)[:5].T
    points = np.stack([field.centres(0)[i], field.centres(1)[j], field.centres(2)[k]], axis=1)
    ik = dexmap.ik(design, points)
    assert not ik["assembled"] and ik["feasible"].all()
