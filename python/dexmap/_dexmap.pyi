"""Type stubs of dexmap's native module (the functions behind ``dexmap``'s own).

Call them through ``dexmap``: its functions have the documented signatures and docstrings,
and shape the arrays (``dexmap.field`` returns a ``Field``; ``ik``/``fk`` take any array-like).
"""

from typing import Any, Dict, List, Optional

import numpy as np

__version__: str

def presets() -> List[str]:
    """The names of the designs shipped with dexmap."""

def designs(designs: Any) -> List[Dict[str, Any]]:
    """Designs validated: one dict each (name, unit, mechanism, every parameter)."""

def evaluate(
    designs: Any,
    *,
    res: int = 64,
    backend: str = "auto",
    min_inv_cond: Optional[float] = 0.0,
    require: Optional[str] = None,
    tol: Optional[float] = None,
    max_res: int = 256,
    symmetry: bool = True,
    dense: bool = False,
    threads: Optional[int] = None,
    wd: Optional[List[float]] = None,
    min_voxels: Optional[int] = None,
    max_rel_error: Optional[float] = None,
    verbose: bool = False,
) -> Dict[str, np.ndarray]:
    """Metrics of designs in one batch, one array per results.csv column."""

def field(
    design: Any,
    *,
    res: int = 64,
    backend: str = "auto",
    threads: Optional[int] = None,
    verbose: bool = False,
) -> Dict[str, Any]:
    """One design's per-voxel field as a dict (``dexmap.field`` makes it a ``Field``)."""

def ik(design: Any, points: np.ndarray) -> Dict[str, Any]:
    """Inverse kinematics at an (N, 3) float64 C-contiguous array of points."""

def fk(design: Any, joints: np.ndarray) -> Dict[str, np.ndarray]:
    """Forward kinematics of an (N, 3) float64 C-contiguous array of joint values."""

def sweep(
    grid: Any = None,
    *,
    res: Optional[int] = None,
    backend: str = "auto",
    out: Optional[str] = None,
    wd: Optional[List[float]] = None,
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
    """A grid sweep: in memory, or into the folder ``out`` as ``dexmap sweep --out``."""
