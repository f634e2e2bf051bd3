"""dexmap.evaluate against the command line, bit for bit on the CPU backend; its inputs, errors,
quietness and Ctrl-C."""

import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import dexmap

from conftest import in_ci

# Columns that say how the run went, not what the design is (sweep::RUN_COLUMNS).
RUN_COLUMNS = {"seconds", "voxels_per_second"}


def same_cell(text, value):
    """Whether a CSV cell of the CLI is the value Python got, exactly."""
    if isinstance(value, (bool, np.bool_)):
        return text == ("true" if value else "false")
    if isinstance(value, str):
        return text == value
    if isinstance(value, (int, np.integer)):
        return text == str(int(value))
    if math.isnan(value):
        return text == "" or text.lower() == "nan"
    return float(text) == float(value)


def test_presets_are_the_cli_presets():
    assert "paper-max-volume" in dexmap.presets()
    assert "rotary-delta" in dexmap.presets()


@pytest.mark.parametrize("preset", ["paper-max-volume", "paper-max-sur", "rotary-delta"])
def test_evaluate_equals_eval_json_bit_for_bit(cli, preset):
    want = json.loads(
        cli("eval", preset, "--json", "--backend", "cpu", "--res", "48", "--require", "cylinder=1,1")
    )
    got = dexmap.evaluate(preset, res=48, backend="cpu", require="cylinder=1,1")
    assert got["name"][0] == want["design"]["name"]
    for key in ["volume", "volume_per_stroke3", "gdi", "sur", "robot_size", "max_abs_z"]:
        assert got[key][0] == want[key], key
    errors = want["errors"]
    assert got["volume_err"][0] == errors["volume"]
    assert got["volume_rel_err"][0] == errors["volume_rel"]
    assert got["gdi_err"][0] == errors["gdi"]
    assert got["gdi_rel_err"][0] == errors["gdi_rel"]
    assert got["sur_err"][0] == errors["sur"]
    assert got["sur_rel_err"][0] == errors["sur_rel"]
    for key in ["feasible_voxels", "total_voxels", "resolution", "box_growths"]:
        assert got[key][0] == want[key], key
    assert got["under_resolved"][0] == want["under_resolved"]
    assert [got[k][0] for k in ("nx", "ny", "nz")] == want["dims"]
    for reason, count in want["fail_counts"].items():
        assert got["fail_" + reason][0] == count, reason
    cyl = want["regions"]["cylinder"]
    assert got["cyl_diameter"][0] == cyl["width"]
    assert got["cyl_height"][0] == cyl["height"]
    assert got["cyl_mean_inv_cond"][0] == cyl["mean_inv_cond"]
    required = want["regions"]["required"]
    assert got["req_answer"][0] == required["answer"]
    assert got["req_holds"][0] == required["holds"]
    for w, value in want["mixed"].items():
        assert got["mixed_" + w][0] == value


def test_evaluate_equals_eval_designs_csv_cell_for_cell(cli, tmp_path):
    rows = [
        {"a": 3, "b": 2, "l": 4, "alpha": 75, "ratios": "true"},
        {"a": 6, "b": 4, "l": 8, "alpha": 45, "stroke": 2},
        {"a": 2.5, "b": 0.5, "l": 3.5, "alpha": 0, "ratios": "true", "name": "flat"},
        {"a": 1.0, "b": 0.5, "l": 1.0, "alpha": 105, "ratios": "true"},
    ]
    keys = ["name", "a", "b", "l", "alpha", "stroke", "ratios"]
    text = io.StringIO()
    w = csv.DictWriter(text, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow(r)
    path = tmp_path / "designs.csv"
    path.write_text(text.getvalue())
    base = ["paper-max-volume", "--res", "40", "--backend", "cpu"]
    out = cli("eval", "--designs", path, *base, "--require", "box=2,1", "--min-inv-cond", "0.2")
    table = list(csv.DictReader(io.StringIO(out)))
    # The CLI's rows start from --design: in Python, a `preset` key in each design.
    designs = [
        {"preset": "paper-max-volume", **{k: v for k, v in r.items()}} for r in rows
    ]
    for d, r in zip(designs, rows):
        d["name"] = r.get("name", "")
        if not d["name"]:
            del d["name"]
    got = dexmap.evaluate(
        designs, res=40, backend="cpu", require="box=2,1", min_inv_cond=0.2
    )
    # The same columns in the same order: both come from the library's one column table.
    assert list(got) == list(table[0])
    for i, want in enumerate(table):
        for key, cell in want.items():
            if key in RUN_COLUMNS or key == "name":
                continue
            assert same_cell(cell, got[key][i]), f"row {i} column {key}: {cell} vs {got[key][i]}"


def test_columns_broadcast_scalars_and_equal_the_list_form():
    x = np.array([[3.0, 2.0, 4.0, 75.0], [2.0, 1.0, 3.0, 30.0], [4.0, 3.5, 2.0, 90.0]])
    columns = {
        "mechanism": "3-puu",
        "ratios": True,
        "a": x[:, 0],
        "b": x[:, 1],
        "l": x[:, 2],
        "alpha": x[:, 3],
        "stroke": 2.0,
        "cone": 20,
    }
    by_columns = dexmap.evaluate(columns, res=32, backend="cpu")
    as_list = [
        {"ratios": True, "a": a, "b": b, "l": l, "alpha": al, "stroke": 2.0, "cone": 20}
        for a, b, l, al in x
    ]
    by_list = dexmap.evaluate(as_list, res=32, backend="cpu")
    assert by_columns["a"].tolist() == (x[:, 0] * 2).tolist()
    assert by_columns["stroke"].tolist() == [2.0] * 3
    for key, values in by_columns.items():
        if key in RUN_COLUMNS:
            continue
        assert np.array_equal(values, by_list[key]), key
    assert by_columns["name"].tolist() == ["row0", "row1", "row2"]
    assert by_columns["feasible_voxels"].dtype == np.int64
    assert by_columns["under_resolved"].dtype == np.bool_
    assert by_columns["volume"].dtype == np.float64


def test_pandas_frame_is_the_table():
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame(dexmap.evaluate(["paper-max-volume", "paper-max-sur"], res=24, backend="cpu"))
    assert frame.shape[0] == 2
    assert frame.loc[1, "name"] == "paper-max-sur"


def test_a_dataframe_is_a_dict_of_columns_with_missing_values_not_given():
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame(
        {"preset": ["paper-max-volume"] * 2, "a": [6.0, 7.0], "stroke": [None, 3.0], "name": ["p", "q"]}
    )
    got = dexmap.evaluate(frame, res=24, backend="cpu")
    want = dexmap.evaluate(
        [{"preset": "paper-max-volume", "a": 6.0, "name": "p"},
         {"preset": "paper-max-volume", "a": 7.0, "stroke": 3.0, "name": "q"}],
        res=24,
        backend="cpu",
    )
    assert got["stroke"].tolist() == [2.0, 3.0]
    assert np.array_equal(got["volume"], want["volume"])
    assert got["name"].tolist() == ["p", "q"]


def test_tol_doubles_until_reached(cli):
    got = dexmap.evaluate("paper-max-volume", res=16, tol=0.01, max_res=128, backend="cpu")
    want = json.loads(
        cli("eval", "paper-max-volume", "--res", "16", "--tol", "0.01", "--max-res", "128", "--json", "--backend", "cpu")
    )
    assert got["resolution"][0] == want["resolution"] > 16
    assert got["volume"][0] == want["volume"]
    assert bool(got["tol_reached"][0]) == want["tol"]["reached"]


def test_a_bad_value_names_field_value_range_and_row():
    columns = {"ratios": True, "a": [3.0, 2.0, -1.0], "b": 1.0, "l": 3.0, "alpha": 45, "stroke": 2}
    with pytest.raises(ValueError) as e:
        dexmap.evaluate(columns, backend="cpu")
    message = str(e.value)
    assert "a/stroke = -1" in message, message
    assert "designs row 2" in message, message
    assert "must be" in message, message


@pytest.mark.parametrize(
    "designs, words",
    [
        ({"a": 3, "b": 2, "l": 4, "alpha": "x", "stroke": 2}, ["alpha = 'x' is not a number"]),
        ({"preset": "paper-max-volume", "aa": 1}, ["unknown key `aa`"]),
        ({"a": 3, "b": 2, "alpha": 10, "stroke": 2}, ["missing l", "the row has no such key"]),
        ({"preset": "paper-max-volume", "cone": 95}, ["cone = 95", "must be"]),
        ({"preset": "paper-max-volume", "ratios": "maybe"}, ["ratios = 'maybe' must be true or false"]),
        ({"mechanism": "hexapod"}, ["mechanism = 'hexapod' is unknown"]),
        ("no-such-preset", ["unknown design 'no-such-preset'"]),
        (["paper-max-volume", "rotary-delta"], ["one call takes designs of one mechanism"]),
        ({"a": [1, 2], "b": [1, 2, 3]}, ["column b has 3 values but column a has 2"]),
        (42, ["designs must be"]),
    ],
)
def test_bad_designs_raise_value_error(designs, words):
    with pytest.raises(ValueError) as e:
        dexmap.evaluate(designs, backend="cpu")
    for w in words:
        assert w in str(e.value), str(e.value)


@pytest.mark.parametrize(
    "keywords, words",
    [
        ({"res": 4}, ["res = 4 is out of range", "8..=1024"]),
        ({"require": "sphere=1"}, ["sphere=1"]),
        ({"min_inv_cond": 1.5}, ["min_inv_cond", "1.5"]),
        ({"tol": 0.0}, ["tol", "0 < tol <= 1"]),
        ({"tol": 0.1, "res": 64, "max_res": 32}, ["max_res = 32 is below res = 64"]),
        ({"backend": "tpu"}, ["backend = 'tpu' is unknown"]),
        ({"threads": 0}, ["threads = 0 is out of range"]),
        ({"wd": [2.0]}, ["wd must be 0 <= wd <= 1"]),
    ],
)
def test_bad_keywords_raise_value_error(keywords, words):
    with pytest.raises(ValueError) as e:
        dexmap.evaluate("paper-max-volume", **{"backend": "cpu", **keywords})
    for w in words:
        assert w in str(e.value), str(e.value)


def test_nothing_on_stderr():
    code = (
        "import dexmap; dexmap.evaluate('paper-max-volume', res=16); "
        "dexmap.evaluate({'preset': 'paper-max-volume', 'stroke': 4}, res=16); "
        "dexmap.field('rotary-delta', res=16); dexmap.sweep({'a': [2, 3], 'b': 1, 'l': 3, "
        "'alpha': 45}, res=16)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""


def test_keyboard_interrupt_stops_an_evaluation_within_a_second():
    designs = {
        "ratios": True,
        "a": np.linspace(2.0, 4.0, 64),
        "b": 1.0,
        "l": 3.0,
        "alpha": 60,
        "stroke": 2.0,
    }
    sent = []

    def interrupt():
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    # Python's own Ctrl-C handler, whatever this process inherited: a background job starts
    # with SIGINT ignored, and Python then installs none (seen: "DID NOT RAISE" when the test
    # suite ran as one).
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, interrupt)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            dexmap.evaluate(designs, res=256, backend="cpu")
        stopped = time.monotonic()
    finally:
        timer.cancel()
        timer.join()
        signal.signal(signal.SIGINT, inherited)
    assert sent, "the evaluation ended before the interrupt: make it bigger"
    assert stopped - sent[0] < 1.5, f"stopped {stopped - sent[0]:.2f} s after Ctrl-C"
    # The cancellation does not leak into the next call.
    again = dexmap.evaluate("paper-max-volume", res=24, backend="cpu")
    assert again["feasible_voxels"][0] == dexmap.evaluate("paper-max-volume", res=24, backend="cpu")["feasible_voxels"][0] > 0


def test_threads_and_symmetry_keep_the_numbers():
    one = dexmap.evaluate("paper-max-volume", res=32, backend="cpu", threads=1)
    full = dexmap.evaluate("paper-max-volume", res=32, backend="cpu", symmetry=False)
    default = dexmap.evaluate("paper-max-volume", res=32, backend="cpu")
    assert one["volume"][0] == default["volume"][0]
    assert full["feasible_voxels"][0] == default["feasible_voxels"][0]
    assert "1 threads" in one["backend"][0]


def test_dense_keeps_the_counts_and_moves_gdi_within_its_error():
    # res 256: a grid past 2^21 voxels, which the CPU evaluates hierarchically unless dense.
    hier = dexmap.evaluate("paper-max-volume", res=256, backend="cpu")
    dense = dexmap.evaluate("paper-max-volume", res=256, backend="cpu", dense=True)
    assert hier["backend"][0] == dense["backend"][0] + ", hierarchical"
    for key in ("feasible_voxels", "volume", "volume_err", "cyl_diameter", "box_height", "cyl_min_inv_cond"):
        assert hier[key][0] == dense[key][0], key
    assert abs(hier["gdi"][0] - dense["gdi"][0]) <= hier["gdi_err"][0]
    # The quadrature's error estimate joins GDI's.
    assert hier["gdi_err"][0] > dense["gdi_err"][0]


@pytest.mark.skipif(not in_ci() and not os.environ.get("DEXMAP_TEST_GPU"), reason="GPU tests run with CI=true (lavapipe) or DEXMAP_TEST_GPU=1")
def test_gpu_backend_agrees_with_the_cpu():
    designs = ["paper-max-volume", "paper-max-sur"]
    gpu = dexmap.evaluate(designs, res=32, backend="gpu")
    cpu = dexmap.evaluate(designs, res=32, backend="cpu")
    assert gpu["backend"][0].startswith("gpu")
    for i in range(len(designs)):
        # f32 against f64: the counts within a few boundary voxels, GDI within 1e-4.
        assert abs(int(gpu["feasible_voxels"][i]) - int(cpu["feasible_voxels"][i])) <= max(
            3, 0.002 * cpu["feasible_voxels"][i]
        )
        assert abs(gpu["gdi"][i] - cpu["gdi"][i]) < 1e-4
