"""Atomic output files: a file is written beside its target, then renamed.

An interrupted run never leaves a half-written ``summary.json`` or
``timeseries.csv``: readers see either the previous complete file or the new one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["atomic_write_text", "atomic_write_bytes", "write_json", "write_csv", "timeseries_columns"]


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, [text.encode("utf-8")])


def atomic_write_bytes(path: Path, parts: Sequence[bytes]) -> None:
    """Write ``parts`` one after the other into a file beside ``path``, then rename it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        for part in parts:
            f.write(part)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


def write_json(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n")


def write_csv(path: Path, columns: Sequence[str], rows: np.ndarray) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in np.asarray(rows):
        w.writerow([f"{v:.12g}" for v in r])
    atomic_write_text(path, buf.getvalue())


def timeseries_columns(dim: int, hinge_names: Sequence[str]) -> list[str]:
    """Column names of ``timeseries.csv`` (documented in the README)."""
    if dim == 2:
        cols = ["t", "x", "y", "angle", "u", "v", "omega", "com_x", "com_y"]
    else:
        cols = ["t", "x", "y", "z", "qw", "qx", "qy", "qz", "u", "v", "w", "wx", "wy", "wz",
                "com_x", "com_y", "com_z"]
    for n in hinge_names:
        cols += [f"theta_{n}", f"torque_{n}"]
    return cols
