"""dexmap: workspace and dexterity maps of translational parallel manipulators, in numpy.

The batch evaluator of the ``dexmap`` command line (the 3-PUU / linear delta and the rotary
delta), for notebooks and population-based optimisers: a whole population is one call, one GPU
dispatch per batch where a GPU exists, with the CPU's f64 reference giving the same numbers bit
for bit as ``dexmap eval`` and ``dexmap sweep``.

A *design* is a preset's name (:func:`presets`), a design file's path, or a dict with the keys
of ``dexmap eval --designs`` (``mechanism``, ``name``, ``unit``, ``ratios`` and the mechanism's
parameters: ``a, b, l, alpha, theta, stroke, cone`` for the 3-PUU; ``base, platform, forearm,
arm, theta_min, theta_max, ball`` for the rotary delta), optionally with ``preset`` to start
from one. Functions:

- :func:`evaluate` — metrics of many designs, one numpy array per results.csv column;
- :func:`field` — the per-voxel 1/κ and fail codes of one design (:class:`Field`);
- :func:`ik`, :func:`fk` — inverse and forward kinematics of many points at once;
- :func:`sweep` — a grid sweep (a grid file or a dict of its keys);
- :func:`presets`, :func:`designs` — the shipped designs, and designs validated.

Every evaluation releases the GIL and stops on Ctrl-C (KeyboardInterrupt) within about a second;
bad input raises ``ValueError`` with the command line's message; nothing is printed on stderr
unless ``verbose=True``.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Union

import os as _os
import tempfile as _tempfile

import numpy as np


def _quiet_headless_runtime_dir() -> None:
    """Mesa's software adapters print "XDG_RUNTIME_DIR is invalid or not set" on every probe
    of a headless machine: where it is unset or not a folder, point it at a private folder (as
    the dexmap binary does), before the native module probes any adapter."""
    current = _os.environ.get("XDG_RUNTIME_DIR")
    if current and _os.path.isdir(current):
        return
    folder = _os.path.join(_tempfile.gettempdir(), f"dexmap-runtime-{_os.getuid()}")
    try:
        _os.makedirs(folder, mode=0o700, exist_ok=True)
        _os.chmod(folder, 0o700)
    except OSError:
        return
    _os.environ["XDG_RUNTIME_DIR"] = folder


_quiet_headless_runtime_dir()

from . import _dexmap  # noqa: E402  (after the runtime folder is set)

__version__: str = _dexmap.__version__

__all__ = [
    "Field",
    "designs",
    "evaluate",
    "field",
    "fk",
    "ik",
    "presets",
    "sweep",
]


def _path(value: Any) -> Any:
    """A path object (``pathlib.Path``, any ``os.PathLike``) as the text of its path, so that a
    design or grid file may be given either way; anything else as it is. A relative path gets a
    leading ``./``: a path object means a file, even one named like a preset."""
    if not isinstance(value, _os.PathLike):
        return value
    path = _os.fspath(value)
    return path if _os.path.isabs(path) else _os.path.join(_os.curdir, path)


def _number(name: str, value: Any) -> Any:
    """A numeric keyword as given, but a truth value refused: ``True`` is an int to Python, and
    ``threads=True`` or ``tol=True`` would otherwise be taken as 1."""
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a number, not {value!r}")
    return value


def _designs_arg(designs: Any) -> Any:
    """A pandas DataFrame as a dict of columns, its missing values (NaN, None) as values not
    given (an empty cell of ``eval --designs``); a path object as its text (alone, in a list,
    or as a dict's ``preset``); anything else as it is."""
    if isinstance(designs, (list, tuple)):
        return [_designs_arg(d) for d in designs]
    if isinstance(designs, dict):
        if "preset" in designs:
            return {**designs, "preset": _path(designs["preset"])}
        return designs
    if not hasattr(designs, "columns") or not hasattr(designs, "notna"):
        return _path(designs)
    return {
        str(k): designs[k].astype(object).where(designs[k].notna(), None).tolist()
        for k in designs.columns
    }


def presets() -> List[str]:
    """The names of the designs shipped with dexmap (``paper-max-volume``, ...).

    Any of them is a design for every function here, alone or as a dict's ``preset``.
    """
    return list(_dexmap.presets())


def designs(designs: Any) -> List[Dict[str, Any]]:
    """Validates designs without evaluating them.

    Takes what :func:`evaluate` takes and returns one dict per design: ``name``, ``unit``,
    ``mechanism`` and every parameter of its mechanism as an absolute value (lengths in the
    design's unit, angles in degrees), ratios multiplied out. Raises ``ValueError`` for a bad
    design, with the message ``dexmap eval --designs`` gives.
    """
    return list(_dexmap.designs(_designs_arg(designs)))


def evaluate(
    designs: Any,
    *,
    res: int = 64,
    backend: str = "auto",
    min_inv_cond: float = 0.0,
    require: Optional[str] = None,
    tol: Optional[float] = None,
    max_res: int = 256,
    symmetry: bool = True,
    dense: bool = False,
    threads: Optional[int] = None,
    wd: Optional[Sequence[float]] = None,
    min_voxels: Optional[int] = None,
    max_rel_error: Optional[float] = None,
    verbose: bool = False,
) -> Dict[str, np.ndarray]:
    """Evaluates designs in one batch: workspace volume, GDI, SUR, their errors, regions, ...

    ``designs`` is one design, a list of designs, or a dict of equal-length columns with
    scalars broadcast (``{"mechanism": "3-puu", "ratios": True, "a": X[:, 0], ...}``), or a
    pandas DataFrame of such columns (a missing value is a value not given). All must be of one
    mechanism.

    Returns a dict with one array per column of ``results.csv`` (``index``, the design's
    parameters, ``volume``, ``gdi``, ``sur``, the errors, ``under_resolved``, the usable
    cylinder and box, fail counts, with ``require`` the requirement's answer and margins, ...),
    in input order, so that ``pandas.DataFrame(result)`` is the table. Text columns are object
    arrays of str, flags bool, counts int64, the rest float64; a value the table leaves empty is
    NaN (which makes that column float64). With ``tol``, ``tol_reached`` (bool) says for each
    design whether its V and GDI reached the relative error ``tol`` (and its requirement was
    decided) by ``max_res``: each design is evaluated at ``res`` and again at doubled
    resolutions until it does, as ``dexmap eval --tol``.

    Keywords: ``res`` voxels along the longest edge (8..1024); ``backend`` "auto", "gpu" or
    "cpu" (the f64 reference); ``min_inv_cond`` k of the usable regions (0..1); ``require``
    "cylinder=D,H" or "box=W,H"; ``symmetry`` evaluate by halves where the design is mirrored;
    ``dense`` on the CPU, evaluate voxel by voxel at every resolution (by default a grid of
    more than 2^21 voxels (finer than res 128) without ``min_inv_cond`` is evaluated hierarchically, as ``dexmap eval``
    does without ``--dense``);
    ``threads`` CPU threads (default one per core); ``wd`` the mixed index's weights (default
    0, 0.5, 1); ``min_voxels``, ``max_rel_error`` the under-resolved thresholds; ``verbose``
    prints the library's notices on stderr.
    """
    return _dexmap.evaluate(
        _designs_arg(designs),
        res=_number("res", res),
        backend=backend,
        min_inv_cond=_number("min_inv_cond", min_inv_cond),
        require=require,
        tol=_number("tol", tol),
        max_res=_number("max_res", max_res),
        symmetry=symmetry,
        dense=dense,
        threads=_number("threads", threads),
        wd=None if wd is None else [float(_number("wd", w)) for w in wd],
        min_voxels=_number("min_voxels", min_voxels),
        max_rel_error=_number("max_rel_error", max_rel_error),
        verbose=verbose,
    )


class Field:
    """The per-voxel field of one design on its voxel grid (what ``dexmap export`` writes).

    Attributes:
        inv_condition: float32 array of shape (nx, ny, nz): 1/κ at each voxel centre, NaN
            outside the workspace.
        reason: uint8 array of the same shape: 0 where feasible, else the mechanism's fail
            code (the command line's codes; ``reason_names[code]`` names it).
        reason_names: the names of the codes, ``reason_names[0] == "feasible"``.
        origin: the corner of voxel (0, 0, 0); voxel (i, j, k) has its centre at
            ``origin + (i + 0.5, j + 0.5, k + 0.5) * spacing``.
        spacing: the voxel edge, in ``unit``.
        unit: the design's length unit.
        volume: the feasible voxels' volume (their count times spacing³), unit³.
        gdi: the mean 1/κ over the feasible voxels (of the field's float32 values); NaN
            where there are none (an empty workspace has no GDI, as in :func:`evaluate`).
        feasible_voxels: the count of feasible voxels.
        name, mechanism, resolution, backend: the design's name and mechanism, the grid's
            resolution and the evaluator.
    """

    def __init__(self, raw: Dict[str, Any]) -> None:
        self.inv_condition: np.ndarray = raw["inv_condition"]
        self.reason: np.ndarray = raw["reason"]
        self.reason_names: List[str] = list(raw["reason_names"])
        self.origin = tuple(float(o) for o in raw["origin"])
        self.spacing: float = float(raw["spacing"])
        self.unit: str = raw["unit"]
        self.volume: float = float(raw["volume"])
        self.gdi: float = float(raw["gdi"])
        self.feasible_voxels: int = int(raw["feasible_voxels"])
        self.name: str = raw["name"]
        self.mechanism: str = raw["mechanism"]
        self.resolution: int = int(raw["resolution"])
        self.backend: str = raw["backend"]

    @property
    def shape(self) -> tuple:
        """The grid's voxels along x, y, z: (nx, ny, nz)."""
        return tuple(self.inv_condition.shape)

    def centres(self, axis: int) -> np.ndarray:
        """The voxel centres' coordinates along ``axis`` (0 = x, 1 = y, 2 = z)."""
        n = self.inv_condition.shape[axis]
        return self.origin[axis] + (np.arange(n) + 0.5) * self.spacing

    def to_pyvista(self) -> Any:
        """The field as a ``pyvista.ImageData`` with cell data ``inv_condition`` and ``reason``.

        Each voxel is a cell; ``grid.threshold(0.0, scalars="inv_condition")`` keeps the
        feasible ones, whose volume is :attr:`volume`. Needs pyvista (``pip install pyvista``).
        """
        nx, ny, nz = self.shape
        if nx * ny * nz == 0:
            raise ValueError(
                f"{self.name}: the workspace is empty for certain, so the field has no voxels "
                "to convert"
            )
        try:
            import pyvista as pv
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Field.to_pyvista needs pyvista: pip install pyvista") from e
        grid = pv.ImageData(
            dimensions=(nx + 1, ny + 1, nz + 1),
            spacing=(self.spacing,) * 3,
            origin=self.origin,
        )
        # VTK orders cells x fastest: Fortran order of an (nx, ny, nz) array.
        grid.cell_data["inv_condition"] = self.inv_condition.ravel(order="F")
        grid.cell_data["reason"] = self.reason.ravel(order="F")
        grid.set_active_scalars("inv_condition", preference="cell")
        return grid

    def __repr__(self) -> str:
        nx, ny, nz = self.shape
        return (
            f"Field({self.name!r}: {nx} x {ny} x {nz} voxels of {self.spacing:.6g} {self.unit}, "
            f"V = {self.volume:.6g} {self.unit}^3, GDI = {self.gdi:.4f})"
        )


def field(
    design: Any,
    *,
    res: int = 64,
    backend: str = "auto",
    threads: Optional[int] = None,
    verbose: bool = False,
) -> Field:
    """The per-voxel field of one design on its grid at ``res`` (as ``dexmap export``).

    ``design`` is one design (a preset's name, a design file's path or a dict). Returns a
    :class:`Field`: ``inv_condition`` (float32, (nx, ny, nz), NaN outside the workspace),
    ``reason`` (uint8, 0 = feasible), ``origin``, ``spacing``, ``unit``, ``volume``, ``gdi``
    and ``to_pyvista()``. A design whose workspace is empty for certain has a (0, 0, 0) field.
    """
    return Field(
        _dexmap.field(
            _designs_arg(design),
            res=_number("res", res),
            backend=backend,
            threads=_number("threads", threads),
            verbose=verbose,
        )
    )


def _rows3(values: Any, what: str) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what} must have shape (N, 3), not {np.shape(values)}")
    return np.ascontiguousarray(a)


def ik(design: Any, points: Any) -> Dict[str, Any]:
    """Inverse kinematics of one design at many platform positions.

    ``points`` has shape (N, 3) (one point of shape (3,) is N = 1). Returns ``feasible``
    (bool, (N,)), ``reason`` (uint8, (N,): 0 where feasible, else the fail code,
    ``reason_names[code]`` its name; a 3-PUU that cannot be assembled has no workspace and
    every point's code is ``no_ik``), ``inverse_condition`` (float64, (N,), NaN where
    infeasible), ``reasons`` (a list of N lists, one per limb, of the names of every constraint
    the limb fails there), ``assembled`` (bool), and the joint values: for the 3-PUU the slider
    displacements ``d`` (N, 3) and the U-joints' ``cone_angles_deg`` (N, 3, 2); for the rotary
    delta the arm ``angles_deg`` (N, 3), ``forearm_out_of_plane_deg`` (N, 3) and ``mode`` (a
    list of "lower", "upper" or None: which FK solution of its own arm angles the point is,
    None where an arm does not reach). A limb that cannot reach a point has NaN there: the
    same values as ``dexmap ik --json``.
    """
    return dict(_dexmap.ik(_designs_arg(design), _rows3(points, "points")))


def fk(design: Any, joints: Any) -> Dict[str, np.ndarray]:
    """Forward kinematics of one design for many joint values.

    ``joints`` has shape (N, 3): the 3-PUU's slider displacements d, or the rotary delta's arm
    angles in degrees. Returns ``p`` (float64, (N, 3): the working, lower, solution; NaN where
    there is none), ``ok`` (bool, (N,)), and ``within_stroke`` (3-PUU) or ``within_limits``
    (rotary delta): whether the joint values lie within their range.
    """
    return dict(_dexmap.fk(_designs_arg(design), _rows3(joints, "joints")))


def sweep(
    grid: Union[str, "_os.PathLike[str]", Dict[str, Any], None] = None,
    *,
    res: Optional[int] = None,
    backend: str = "auto",
    out: Optional[str] = None,
    wd: Optional[Sequence[float]] = None,
    require: Optional[str] = None,
    min_inv_cond: Optional[float] = None,
    minimize: Optional[str] = None,
    tol: Optional[float] = None,
    max_res: int = 256,
    refine: bool = False,
    force: bool = False,
    resume: bool = False,
    symmetry: bool = True,
    dense: bool = False,
    threads: Optional[int] = None,
    min_voxels: Optional[int] = None,
    max_rel_error: Optional[float] = None,
    verbose: bool = False,
) -> Dict[str, np.ndarray]:
    """A grid sweep, as ``dexmap sweep``: every design of a grid evaluated.

    ``grid`` is a grid file's path, a dict of a grid file's keys (``{"ratios": True, "a":
    {"from": 1, "to": 3, "step": 0.5}, "alpha": [0, 45, 90], "filters": ["b < a"], ...}``), or
    None for the paper's grid (docs/model.md §7, 1568 designs). The keywords override the
    grid's keys as the command line's flags do.

    Without ``out`` nothing is written: the grid pass is evaluated in memory and returned, one
    array per results.csv column (as :func:`evaluate`), rows in grid order with ``index`` the
    design's number in the grid. With ``out`` (a folder) the whole sweep runs as ``dexmap sweep
    --out`` (results.csv, summary.json, sweep.json, plots; ``refine``, ``tol``, ``force`` and
    ``resume`` as its flags) and its results.csv is returned; those four are steps of a sweep
    into a folder, so without ``out`` they raise ``ValueError`` rather than be ignored.
    ``symmetry``, ``dense``, ``threads``, ``min_voxels``, ``max_rel_error`` and ``verbose`` are
    :func:`evaluate`'s.
    """
    if out is not None and _os.fspath(out) == "":
        raise ValueError("out = '' is not a folder's path: give a folder, or None for no files")
    if out is None:
        steps = [k for k, v in (("tol", tol), ("refine", refine), ("force", force),
                                ("resume", resume)) if v not in (None, False)]
        if steps:
            raise ValueError(
                f"{', '.join(steps)} need{'s' if len(steps) == 1 else ''} out=: "
                "they are steps of a sweep into a folder (without out only the grid pass runs)"
            )
    return _dexmap.sweep(
        _path(grid),
        res=_number("res", res),
        backend=backend,
        out=None if out is None else _os.fspath(out),
        wd=None if wd is None else [float(_number("wd", w)) for w in wd],
        require=require,
        min_inv_cond=_number("min_inv_cond", min_inv_cond),
        minimize=minimize,
        tol=_number("tol", tol),
        max_res=_number("max_res", max_res),
        refine=refine,
        force=force,
        resume=resume,
        symmetry=symmetry,
        dense=dense,
        threads=_number("threads", threads),
        min_voxels=_number("min_voxels", min_voxels),
        max_rel_error=_number("max_rel_error", max_rel_error),
        verbose=verbose,
    )
