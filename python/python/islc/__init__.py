"""islc from Python: check and verify `.isl` files, open results as xarray Datasets.

>>> import islc
>>> islc.check("examples/crossing_2d.isl")            # [] when the file is clean
>>> report = islc.verify("examples/crossing_2d.isl", grid="x=21,y=21", accuracy="low", out="out")
>>> ds = islc.open_results("out")                     # lazy, memory-mapped tubes
>>> ds["satisfaction_A"].sel(t=0.0, method="nearest").plot()
"""

from __future__ import annotations

import json
import numbers
import os
import re
from typing import Any, Optional, Union

from . import _islc
from ._backend import open_results, to_zarr

__all__ = ["IslcError", "check", "verify", "open_results", "to_zarr", "__version__"]
__version__ = _islc.__islc_version__

PathLike = Union[str, "os.PathLike[str]"]


class IslcError(Exception):
    """The file or the run has errors; `diagnostics` holds them (dicts as `islc check --format json`)."""

    def __init__(self, message: str, diagnostics: list[dict[str, Any]]):
        super().__init__(message)
        self.diagnostics = diagnostics


def _call(f, *args, **kwargs):
    try:
        return json.loads(f(*args, **kwargs))
    except _islc.DiagnosticsError as e:
        message, diagnostics = e.args
        raise IslcError(message, json.loads(diagnostics)) from None


_AXIS = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _grid_text(grid: dict) -> str:
    """`{"x": 21, "y": 21}` as `"x=21,y=21"`; every key must be an axis name and every value a
    whole number, so that no key can smuggle in another axis (`{"x=5,y": 7}`)."""
    parts = []
    for k, v in grid.items():
        if not isinstance(k, str) or not _AXIS.fullmatch(k):
            raise ValueError(f"grid: {k!r} is not an axis name (write {{'x': 21, 'y': 21}})")
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise ValueError(f"grid: the node count of axis {k!r} is {v!r}, not a whole number")
        parts.append(f"{k}={int(v)}")
    return ",".join(parts)


def check(path: PathLike) -> list[dict[str, Any]]:
    """Parse, check and lint one file; its diagnostics, sorted by position.

    Each is a dict as `islc check --format json` prints: `code`, `severity` (`"error"` or
    `"warning"`), `title`, `message`, `labels` (each with `file`, byte `start`/`end`, 1-based
    `line`/`column`/`end_line`/`end_column`, `utf16`, `primary`, `message`), `notes`, `help`.
    Raises `OSError` when the file cannot be read.
    """
    return _call(_islc.check_json, os.fspath(path))["diagnostics"]


def verify(
    path: PathLike,
    grid: Optional[Union[str, dict[str, int]]] = None,
    accuracy: str = "high",
    out: Optional[PathLike] = None,
    *,
    grid_scale: Optional[float] = None,
    cache: Union[None, bool, PathLike] = None,
    threads: Optional[int] = None,
    max_memory: Union[None, int, str] = None,
) -> dict[str, Any]:
    """Verify a scenario as `islc verify` does and return its report (`report.json`, a dict).

    `grid`: node counts per axis, `"x=21,y=21"` or `{"x": 21, "y": 21}`; `accuracy`: `low`,
    `medium`, `high` or `very_high`; `out`: the results directory (default
    `islc-out/<file stem>`), which `open_results` reads; `cache`: `None` for the default tube
    cache, `False` for none, a path for that directory; `max_memory`: refuse a run whose
    memory estimate exceeds it (bytes, or `"4G"`, `"512M"`, as `--max-memory`; default: the
    physical memory). The report's `results_dir` key is added
    here and names the directory written. Warnings of the run are under `report["warnings"]`
    and `report["diagnostics"]`. Raises `IslcError` (with `.diagnostics`) when the file or the
    run has errors, `ValueError` for bad arguments and `OSError` for unreadable files.
    """
    if isinstance(grid, dict):
        grid = _grid_text(grid)
    no_cache = cache is False
    cache_dir = None if cache is None or cache is False or cache is True else os.fspath(cache)
    doc = _call(
        _islc.verify_json,
        os.fspath(path),
        grid=grid,
        grid_scale=grid_scale,
        accuracy=accuracy,
        out=None if out is None else os.fspath(out),
        cache=cache_dir,
        no_cache=no_cache,
        threads=threads,
        max_memory=None if max_memory is None else str(max_memory),
    )
    report = doc["report"]
    report["results_dir"] = doc["out"]
    report["diagnostics"] = doc["warnings"]
    return report
