"""``timeseries.h5``: the columns of ``timeseries.csv`` in HDF5, with units and run attributes.

One resizable, chunked float64 dataset per column (attributes ``units`` and
``long_name``), appended chunk by chunk and flushed after each. The values are those
written to the CSV (12 significant digits), so a file rebuilt from the CSV
(:meth:`TimeSeriesH5.restore`) equals the one written during the run. The CSV stays
the primary record: errors in :data:`H5_ERRORS` mean "this file could not be
written or read", and the run driver then carries on without it.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Mapping

import numpy as np

__all__ = ["TimeSeriesH5", "TimeSeriesH5Error", "H5_ERRORS", "column_units", "read_timeseries_h5",
           "read_csv_columns", "csv_values", "CONVENTIONS"]

CONVENTIONS = (
    "finray time series: one row per time step, the rows and columns of timeseries.csv in the same "
    "order (file attribute 'columns'), one 1-D float64 dataset per column, values as written to the "
    "CSV (12 significant digits). Each dataset has 'units' and 'long_name'. Units are those of SI "
    "inputs (unit_system 'SI'; per unit span in 2D) or the case's own units; '1': dimensionless or unknown.")

_CHUNK_ROWS = 1024


class TimeSeriesH5Error(OSError):
    """The file does not hold what it should (another run's columns, too few rows)."""


#: Errors of a file that cannot be written or read (full disk, corrupted file, no h5py),
#: as opposed to programming errors.
H5_ERRORS = (OSError, KeyError, ValueError, RuntimeError, ImportError)


def _h5py():
    import h5py

    return h5py


# --------------------------------------------------------------------------- units

_SI = {"time": "s", "length": "m", "velocity": "m/s", "angle": "rad", "angular velocity": "rad/s",
       "momentum": "N s", "force": "N", "moment": "N m", "power": "W", "energy": "J", "rate": "1/s", "one": "1"}
_CASE = {"time": "case time unit", "length": "case length unit",
         "velocity": "case length unit/case time unit", "angle": "rad", "angular velocity": "rad/case time unit",
         "momentum": "case momentum unit", "force": "case force unit", "moment": "case moment unit", "power": "case power unit",
         "energy": "case energy unit", "rate": "1/case time unit", "one": "1"}
_PER_SPAN = ("force", "moment", "power", "energy", "momentum")  # 2D: per unit span (mass per unit span)

_EXACT = {
    "t": ("time", "time at the end of the step"),
    "angle": ("angle", "rotation of the reference body about z"),
    "omega": ("angular velocity", "angular velocity of the reference body about z"),
    "qw": ("one", "orientation of the reference body, unit quaternion, w"),
    "qx": ("one", "orientation of the reference body, unit quaternion, x"),
    "qy": ("one", "orientation of the reference body, unit quaternion, y"),
    "qz": ("one", "orientation of the reference body, unit quaternion, z"),
    "u": ("velocity", "velocity of the reference body's origin, x (world axes)"),
    "v": ("velocity", "velocity of the reference body's origin, y (world axes)"),
    "w": ("velocity", "velocity of the reference body's origin, z (world axes)"),
    "P_in": ("power", "input power, eq. 34 (actuated hinges and fins)"),
    "P_base": ("power", "power of the base constraints (towing)"),
    "P_h": ("power", "power of the fluid on the bodies (negative: work on the fluid)"),
    "P_h_pressure": ("power", "pressure part of P_h"),
    "P_h_viscous": ("power", "viscous part of P_h"),
    "P_h_deformation": ("power", "part of P_h on the deformation velocity of deforming bodies"),
    "KE_body": ("energy", "kinetic energy of the bodies"),
    "energy_residual": ("power", "dKE/dt - P_in - P_base - P_h (backward difference)"),
    "P_out": ("power", "output power, eq. 32"),
    "speed_bl": ("rate", "speed of the centre of mass in body lengths per unit time"),
    # the fluid validation flows (finray.cases.fluid_benchmarks): coefficients on 1/2 rho U^2 D
    # (per unit span) or 1/2 rho U^2 pi D^2 / 4 (the sphere)
    "cd": ("one", "drag coefficient of the body from the surface stress (pressure + viscous)"),
    "cd_viscous": ("one", "viscous part of cd"),
    "cl": ("one", "lift coefficient of the body from the surface stress"),
    "cd_momentum_exchange": ("one", "drag coefficient of the body from the momentum exchange of the penalisation"),
    "cl_momentum_exchange": ("one", "lift coefficient of the body from the momentum exchange of the penalisation"),
}
for _c in "xyz":
    _EXACT[_c] = ("length", f"position of the reference body's frame origin, {_c} (world axes)")
    _EXACT[f"w{_c}"] = ("angular velocity", f"angular velocity of the reference body, {_c} (world axes)")
    _EXACT[f"com_{_c}"] = ("length", f"centre of mass of the whole system, {_c}")
    _EXACT[f"F_prop_{_c}"] = ("force", f"propulsive force, eq. 33, {_c}")
    _EXACT[f"U_{_c}"] = ("velocity", f"velocity of the centre of mass, {_c}")

_WRENCH = {"Fp": ("force", "pressure force on body {b}, {c} (world axes)"),
           "Fv": ("force", "viscous force on body {b}, {c} (world axes)"),
           "Mp": ("moment", "pressure moment on body {b} about its origin, {c}"),
           "Mv": ("moment", "viscous moment on body {b} about its origin, {c}"),
           "Cf": ("one", "force coefficient, eq. 30, of body {b}, {c}"),
           "Pm": ("momentum", "linear momentum of body {b}'s mask (rigid + deformation), {c} (world axes)"),
           "Fc": ("force", "non-fluid force the coupling applied to body {b} (hinge and base reactions), {c}")}

_PREFIX = (  # first match wins
    ("theta_", "angle", "angle of the hinge of body {n}"),
    ("torque_", "moment", "torque carried by the hinge of body {n} (actuator or applied)"),
    ("tau_h_", "moment", "hydrodynamic torque at the hinge of body {n}"),
    ("tau_id_", "moment", "actuator torque at the hinge of body {n} by inverse dynamics"),
    ("P_in_fin_", "power", "input power, eq. 34, of the fin-ray fin {n}"),
    ("P_def_", "power", "power of the fluid on the deformation velocity of body {n}"),
    ("P_in_", "power", "input power of the actuated hinge of body {n} (tau qd)"),
)

_RE_WRENCH = re.compile(r"^(Fp|Fv|Mp|Mv|Cf|Pm|Fc)_([xyz])_(.+)$")
_RE_BASE = re.compile(r"^id_base_(.+)$")


def column_units(name: str, dim: int = 3, unit_system: str = "SI") -> tuple[str, str]:
    """``(units, long_name)`` of a time-series column, from the names of
    :func:`finray.cases.vacuum.records_table` and :func:`finray.power.power_columns`.

    ``unit_system`` "SI", or anything else for the case's own units; in 2D forces,
    moments, powers and energies are per unit span. Unknown names: units "1".
    """
    kind = desc = None
    if name in _EXACT:
        kind, desc = _EXACT[name]
    elif m := _RE_WRENCH.match(name):
        kind, text = _WRENCH[m.group(1)]
        desc = text.format(b=m.group(3), c=m.group(2))
    elif m := _RE_BASE.match(name):
        dof = m.group(1)
        kind = "force" if dof in ("x", "y", "z") else "moment"
        desc = f"inverse-dynamics base {'force' if kind == 'force' else 'moment'}, {dof} (residual on free DoFs)"
    else:
        for prefix, k, text in _PREFIX:
            if name.startswith(prefix) and len(name) > len(prefix):
                kind, desc = k, text.format(n=name[len(prefix):])
                break
    if kind is None:
        return "1", f"{name} (unknown column: units not known)"
    si = unit_system == "SI"
    units = (_SI if si else _CASE)[kind]
    if dim == 2 and kind in _PER_SPAN:
        units = f"{units}/m" if si else f"{units} per unit span"
    return units, desc


def csv_values(values) -> np.ndarray:
    """``values`` rounded as ``timeseries.csv`` writes them (``%.12g``)."""
    return np.array([float(f"{v:.12g}") for v in np.asarray(values, dtype=float).reshape(-1)], dtype=float)


# --------------------------------------------------------------------------- reading


def read_csv_columns(path: Path, n_rows: int | None = None) -> dict[str, np.ndarray]:
    """Columns of a ``timeseries.csv`` (complete rows only, the first ``n_rows`` if given)."""
    path = Path(path)
    if not path.exists():
        return {}
    with open(path, encoding="utf-8") as f:
        lines = f.readlines()
    if not lines or not lines[0].endswith("\n"):
        return {}
    names = lines[0].rstrip("\n").split(",")
    rows = []
    for ln in lines[1:]:
        parts = ln.rstrip("\n").split(",")
        if not ln.endswith("\n") or len(parts) != len(names) or (n_rows is not None and len(rows) >= n_rows):
            break
        rows.append([float(v) for v in parts])
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {n: data[:, i] for i, n in enumerate(names)}


def _names(f) -> list[str]:
    cols = f.attrs["columns"]
    return [c.decode() if isinstance(c, bytes) else str(c) for c in np.atleast_1d(cols)]


def read_timeseries_h5(path: Path) -> dict[str, np.ndarray]:
    """Columns of a ``timeseries.h5``, in the order of the CSV."""
    with _h5py().File(Path(path), "r") as f:
        return {n: np.asarray(f[n][()], dtype=float) for n in _names(f)}


# --------------------------------------------------------------------------- writing


class TimeSeriesH5:
    """``timeseries.h5`` written chunk by chunk (the file is closed between chunks).

    ``attrs``: file attributes (case name, dt, grid, ...; None values are left out),
    besides ``title``, ``finray_version``, ``conventions``, ``unit_system`` and ``columns``.
    """

    def __init__(self, path: Path, attrs: Mapping | None = None, *, dim: int = 3, unit_system: str = "SI"):
        self.path = Path(path)
        self.attrs = dict(attrs or {})
        self.dim, self.unit_system = int(dim), str(unit_system)

    def _open(self, mode: str, path: Path | None = None):
        h5py = _h5py()
        return h5py.File(path or self.path, mode, locking=False, track_order=True)

    def _create(self, f, names: list[str]) -> None:
        import finray

        attrs = {"title": "finray time series", **self.attrs, "finray_version": finray.__version__,
                 "conventions": CONVENTIONS, "unit_system": self.unit_system, "columns": list(names)}
        for k, v in attrs.items():
            if v is not None:
                f.attrs[k] = v
        for n in names:
            ds = f.create_dataset(n, shape=(0,), maxshape=(None,), chunks=(_CHUNK_ROWS,), dtype="f8")
            ds.attrs["units"], ds.attrs["long_name"] = column_units(n, self.dim, self.unit_system)

    def _sync(self, path: Path) -> None:
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    @property
    def n_rows(self) -> int:
        if not self.path.exists():
            return 0
        with self._open("r") as f:
            names = _names(f)
            return int(f[names[0]].shape[0]) if names else 0

    def append(self, cols: Mapping[str, np.ndarray]) -> None:
        """Append one chunk: ``{name: (n,) values}``, the same names (and order) every time."""
        names = list(cols)
        new = not self.path.exists()
        with self._open("w-" if new else "r+") as f:
            if new:
                self._create(f, names)
            elif _names(f) != names:
                raise TimeSeriesH5Error(f"{self.path} has columns {_names(f)}, the run writes {names}")
            for n in names:
                v = np.asarray(cols[n], dtype=float).reshape(-1)
                ds = f[n]
                k = ds.shape[0]
                ds.resize((k + v.shape[0],))
                ds[k:] = v
            f.flush()
        self._sync(self.path)

    def truncate(self, n_rows: int) -> None:
        """Keep the first ``n_rows`` rows."""
        with self._open("r+") as f:
            for n in _names(f):
                if f[n].shape[0] < n_rows:
                    raise TimeSeriesH5Error(f"{self.path} has {f[n].shape[0]} rows of {n!r}, need {n_rows}")
            for n in _names(f):
                f[n].resize((n_rows,))
            f.flush()
        self._sync(self.path)

    def write(self, cols: Mapping[str, np.ndarray]) -> None:
        """Replace the file by ``cols`` (written beside it, then renamed)."""
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        tmp.unlink(missing_ok=True)
        try:
            with self._open("w", tmp) as f:
                self._create(f, list(cols))
                for n, v in cols.items():
                    v = np.asarray(v, dtype=float).reshape(-1)
                    f[n].resize(v.shape)
                    f[n][:] = v
            self._sync(tmp)
            os.replace(tmp, self.path)
        finally:
            tmp.unlink(missing_ok=True)

    def restore(self, csv_path: Path, n_rows: int) -> str:
        """Make the file hold the first ``n_rows`` rows of ``csv_path`` (a resume): truncated
        if it holds them, else rebuilt from the CSV (missing, unreadable or different file).
        Returns "truncated", "rebuilt" or "removed" (no CSV columns)."""
        table = read_csv_columns(csv_path, n_rows)
        if not table or n_rows == 0:
            self.path.unlink(missing_ok=True)
            return "removed"
        try:
            if self._holds(table, n_rows):
                self.truncate(n_rows)
                return "truncated"
        except H5_ERRORS:
            pass
        self.write(table)
        return "rebuilt"

    def _holds(self, table: Mapping[str, np.ndarray], n_rows: int) -> bool:
        if not self.path.exists():
            return False
        with self._open("r") as f:
            if _names(f) != list(table):
                return False
            for n, v in table.items():
                ds = f[n]
                if ds.shape[0] < n_rows or not np.array_equal(ds[:n_rows], v[:n_rows], equal_nan=True):
                    return False
        return True
