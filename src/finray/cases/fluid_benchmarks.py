"""The fluid solver's canonical validation flows as cases (issue 3).

Each runs :mod:`finray.fluid.validation` and writes the numbers it is judged by into
``summary.json`` together with the published reference values and a ``comparison`` of the two:
Taylor-Green (exact decay), lid-driven cavity (Ghia, Ghia & Shin 1982), circular
cylinder at Re = 40 and 100 (Dennis & Chang 1970, Fornberg 1980, Wu & Shu 2009,
Williamson 1988) and a sphere at Re = 100 (Clift, Grace & Weber 1978 correlation).

Their resolution, length and domain are parameters (``finray run cylinder-re100 --set res=32``,
``--sweep res=16,24,32`` for a grid study). The runs show their progress, write the force
history (``timeseries.csv``) or the cavity's centreline profiles (``profiles.csv``) and plot
them with the published values; ``finray plot DIR`` redraws the plots from the folder.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from finray.cases import Case, register
from finray.cases.vacuum import check_positive, summary, write_summary
from finray.errors import CaseError
from finray.io.hdf5 import read_csv_columns
from finray.runner import ProgressLine

__all__ = ["REFERENCES", "RANGES", "compare", "save_restart", "load_restart", "restart_meta", "CHECKPOINT"]

CLIFT_GRACE_WEBER_RE100 = 24 / 100 * (1 + 0.1935 * 100 ** 0.6305)

REFERENCES = {
    "taylor-green-2d": {"order_space": ">= 1.9", "order_time": ">= 1.9", "max_divergence": "<= 1e-5"},
    "taylor-green-3d": {"order_space": ">= 1.9"},
    "cavity-re100": {"source": "Ghia, Ghia & Shin (1982), J. Comput. Phys. 48, 387"},
    "cavity-re1000": {"source": "Ghia, Ghia & Shin (1982), J. Comput. Phys. 48, 387"},
    "cylinder-re40": {"cd_mean": "1.50-1.58", "recirculation_length": "2.10-2.35 D",
                      "source": "Dennis & Chang 1970; Fornberg 1980; Wu & Shu 2009 (1.565, 2.31 D)"},
    "cylinder-re100": {"cd_mean": "1.33-1.40", "cl_amplitude": "0.30-0.35", "strouhal": "0.164-0.169",
                       "source": "Wu & Shu 2009 (1.364, 0.344); Williamson 1988 St fit"},
    "sphere-re100": {"cd_mean": CLIFT_GRACE_WEBER_RE100,
                     "source": "Clift, Grace & Weber (1978): Cd = 24/Re (1 + 0.1935 Re^0.6305)"},
}

#: the same as numbers: (low, high) per headline key; low == high for a single published value
RANGES = {
    "taylor-green-2d": {"order_space": (1.9, math.inf), "order_time": (1.9, math.inf),
                        "max_divergence": (0.0, 1e-5)},
    "taylor-green-3d": {"order_space": (1.9, math.inf)},
    "cylinder-re40": {"cd_mean": (1.50, 1.58), "recirculation_length": (2.10, 2.35)},
    "cylinder-re100": {"cd_mean": (1.33, 1.40), "cl_amplitude": (0.30, 0.35), "strouhal": (0.164, 0.169)},
    "sphere-re100": {"cd_mean": (CLIFT_GRACE_WEBER_RE100, CLIFT_GRACE_WEBER_RE100)},
}

#: what the ranges are: published values, or (Taylor-Green) the aims of issue 3
RANGE_SOURCE = {"taylor-green-2d": "aim", "taylor-green-3d": "aim"}

PRECISIONS = ("float32", "float64")


def compare(headline: dict, ranges: dict) -> list[dict]:
    """Each ranged headline value against its range: ``verdict`` "within", "below" or "above"
    and ``off_percent``, the distance to the nearer end in percent of that end (for a single
    published value, the relative difference)."""
    rows = []
    for key, (lo, hi) in ranges.items():
        v = headline.get(key)
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            rows.append({"key": key, "value": v, "range": [lo, hi], "verdict": "not computed"})
            continue
        if lo == hi:
            rows.append({"key": key, "value": v, "reference": lo, "off_percent": 100.0 * (v - lo) / lo,
                         "verdict": "below" if v < lo else ("above" if v > lo else "equal")})
            continue
        end = lo if v < lo else (hi if v > hi else None)
        row = {"key": key, "value": v, "range": [lo, hi if math.isfinite(hi) else None],
               "verdict": "within" if end is None else ("below" if v < lo else "above")}
        if end is not None:
            row["off_percent"] = 100.0 * (v - end) / end if end else math.inf
        rows.append(row)
    return rows


def _number(v, fmt: str) -> str:
    """``v`` formatted, or "n/a" for a value that was not computed (None, NaN)."""
    return format(v, fmt) if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"


def _describe(row: dict, source: str = "published") -> str:
    key, v = row["key"], row["value"]
    if row["verdict"] == "not computed":
        return f"{key}: not computed"
    if "reference" in row:
        return f"{key} = {v:.4g}: {row['off_percent']:+.1f}% from the {source} {row['reference']:.4g}"
    lo, hi = row["range"]
    ref = f">= {lo:g}" if hi is None else (f"<= {hi:g}" if lo == 0 else f"{lo:g}-{hi:g}")
    tail = "within" if row["verdict"] == "within" else f"{row['verdict']} by {abs(row['off_percent']):.1f}%"
    return f"{key} = {v:.4g} ({source} {ref}): {tail}"


# --------------------------------------------------------------------------- checks and progress

#: the coarsest body grid of the cylinder and sphere cases: 4 cells per diameter (a mask whose
#: smoothed edge, about two cells wide, leaves a solid core; the smallest grid the tests run)
MIN_CELLS_PER_DIAMETER = 4


def _check(name: str, positive=(), whole=(), choices=None, at_most=None, at_least=None) -> Callable[[dict], None]:
    """A case's parameter check: ``positive`` finite numbers, ``whole`` numbers >= 1, ``choices``
    ``{key: allowed values}``, ``at_most`` ``{key: largest value}``, ``at_least`` ``{key:
    (smallest value, why)}``; the message names the parameter, its value and what it must be."""
    def validate(params: dict) -> None:
        for k in whole:
            v = params[k]
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise CaseError(f"case {name!r}: parameter {k!r} must be a whole number >= 1, got {v!r}")
        for k, (low, why) in (at_least or {}).items():
            if params[k] < low:
                raise CaseError(f"case {name!r}: parameter {k!r} must be at least {low:g} ({why}), got {params[k]!r}")
        check_positive(params, name, *positive)
        for k, top in (at_most or {}).items():
            if params[k] > top:
                raise CaseError(f"case {name!r}: parameter {k!r} must be at most {top:g}, got {params[k]!r}")
        for k, allowed in (choices or {}).items():
            if params[k] not in allowed:
                raise CaseError(f"case {name!r}: parameter {k!r} = {params[k]!r}; valid: {', '.join(allowed)}")
    return validate


# --------------------------------------------------------------------------- tables and plots

#: the time series in HDF5 beside ``timeseries.csv`` (the coupled runs' name and format)
TIMESERIES_H5 = "timeseries.h5"
#: the units of the validation flows, a file attribute of :data:`TIMESERIES_H5`
_UNITS = "lengths in diameters D, velocities in the inflow speed U, times in D/U"


def _write_table(out: Path, name: str, table: dict, case: str | None = None) -> None:
    """Write ``table`` (columns, shorter ones padded with NaN) as the CSV file ``name``; a
    ``timeseries.csv`` also as :data:`TIMESERIES_H5` (the same values, with units and the case's
    name; a file that cannot be written is reported and left out, the CSV being the record)."""
    from finray.io.hdf5 import H5_ERRORS, TimeSeriesH5, csv_values
    from finray.io.output import write_csv

    keys = list(table)
    n = max(len(np.asarray(table[k])) for k in keys)
    cols = np.full((n, len(keys)), np.nan)
    for i, k in enumerate(keys):
        v = np.asarray(table[k], float)
        cols[: len(v), i] = v
    write_csv(out / name, keys, cols)
    if name != "timeseries.csv":
        return
    try:
        TimeSeriesH5(out / TIMESERIES_H5, {"case": case, "units": _UNITS}, unit_system="D, U").write(
            {k: csv_values(cols[:, i]) for i, k in enumerate(keys)})
    except H5_ERRORS as exc:
        print(f"finray: {TIMESERIES_H5} not written ({exc}); timeseries.csv holds the same values", file=sys.stderr)


def _plots(name: str, out: Path, data: dict) -> list[Path]:
    """The plots of a validation run folder, from ``summary.json``'s data and its CSV file."""
    from finray.io import flow_plots

    head = data["headline"]
    ranges = RANGES.get(name, {})
    if name.startswith("taylor-green"):
        h = [2 * math.pi / n for n in head["grids"]]
        lines = [("space: limited QUICK + RK2", h, head["errors_space"], "grid spacing h")]
        if "errors_time" in head and "time_steps" in head:
            lines.append(("time: RK2 (central, exact discrete mode)", head["time_steps"], head["errors_time"],
                          "time step dt"))
        return [flow_plots.plot_convergence(out / "convergence.png", lines, f"{name}: error against the exact "
                                            f"solution (order in space {head['order_space']:.2f})")]
    if name.startswith("cavity"):
        table = read_csv_columns(out / "profiles.csv")
        title = (f"{name}, {head['n']}²: largest deviation from Ghia et al. u {head['max_dev_u']:.3f}, "
                 f"v {head['max_dev_v']:.3f}")
        return [flow_plots.plot_cavity_profiles(out / "profiles.png", table, title)]
    table = read_csv_columns(out / "timeseries.csv")
    bands = {"cd": ranges["cd_mean"]} if "cd_mean" in ranges else {}
    if "cl_amplitude" in ranges:
        bands["cl"] = ranges["cl_amplitude"]
    parts = [f"{label} {_number(head[key], fmt)}" for key, label, fmt in
             (("cd_mean", "Cd", ".3f"), ("cl_amplitude", "Cl amplitude", ".3f"), ("strouhal", "St", ".3f"),
              ("recirculation_length", "L_r / D", ".2f")) if key in head]
    res = head.get("res")
    window = 2.0 / 3.0 * float(table["t"][-1]) if name == "cylinder-re100" else None
    title = f"{name}{f', D/{res}' if res else ''}: " + ", ".join(parts)
    plots = [flow_plots.plot_force_history(out / "forces.png", table, title, bands, window_from=window)]
    if (out / FIELD).exists():
        plots += _plot_field(name, out, head)
    return plots


def _plot_field(name: str, out: Path, head: dict) -> list[Path]:
    """``vorticity.png``: the flow at the end of the run (:data:`FIELD`, the whole domain), in D/U
    units; in 3D the mid-plane z = z_c, and ``vortex_topology.png``, the wake's Q isosurfaces
    (:func:`finray.io.topology.plot_vortex_topology`)."""
    from finray.io.plots import plot_vorticity
    from finray.io.vtk import read_vti

    img = read_vti(out / FIELD)
    where = " in the plane z = z_c" if len(img.shape) == 3 else ""
    t = "" if img.time is None else f" at t U/D = {img.time:.4g}"
    plots = [plot_vorticity(out / "vorticity.png", img, f"{name}: vorticity{where}{t}", vmax=5.0, n_levels=40,
                            length_unit="D")]
    if len(img.shape) == 3:
        from finray.io.topology import plot_vortex_topology

        plots.append(plot_vortex_topology(out / "vortex_topology.png", img, vmax=5.0,
                                          title=f"{name}: vortex topology (Q isosurfaces)", length_unit="D",
                                          time_unit="(D/U)"))
    return plots


def report_unfinished(name: str, out_dir: Path, meta: dict) -> dict:
    """Plot the forces of a running or interrupted validation run (``finray plot DIR`` on a
    folder with a checkpoint and no ``summary.json``) from the table its checkpoints write;
    ``meta``: the checkpoint's metadata. Writes no summary: the run's numbers come when it ends."""
    out = Path(out_dir)
    path = out / "timeseries.csv"
    if not path.exists():
        raise CaseError(f"{out} holds an unfinished fluid validation run without a time series (this flow "
                        f"writes its outputs when it finishes): continue it with finray resume {out}")
    table = read_csv_columns(path)
    t_end = (meta.get("params") or {}).get("t_end")
    ranges = RANGES.get(name, {})
    bands = {k: ranges[r] for k, r in (("cd", "cd_mean"), ("cl", "cl_amplitude")) if r in ranges}
    res = (meta.get("params") or {}).get("res")
    until = f" of {t_end:g}" if isinstance(t_end, (int, float)) else ""
    title = (f"{name}{f', D/{res}' if res else ''}: unfinished, t = {float(table['t'][-1]):.4g}{until} "
             f"(last checkpoint)")
    from finray.io import flow_plots

    plot = flow_plots.plot_force_history(out / "forces.png", table, title, bands)
    head = {"finished": False, "t": float(table["t"][-1]), "steps": int(len(table["t"])), "t_end": t_end}
    return {"headline": head, "plots": [plot.name], "written": [plot.name]}


def report(name: str, out_dir: Path) -> dict:
    """Re-make the plots and the comparison of a validation run folder (``finray plot DIR``)."""
    out = Path(out_dir)
    data = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    data["comparison"] = compare(data["headline"], RANGES.get(name, {}))
    data["plots"] = [p.name for p in _plots(name, out, data)]
    write_summary(out, data)
    return data


# --------------------------------------------------------------------------- the cases

@dataclass(frozen=True)
class _Flow:
    name: str
    description: str
    defaults: dict
    quick: dict
    solve: Callable  # (params, progress, **restart) -> result dict (with "series" for the CSV)
    table: str | None = "timeseries.csv"
    validate: Callable | None = None
    restartable: bool = True  # takes start= and on_chunk= (validation.Restart); Taylor-Green does not
    fields: bool = False  # gives its flow (validation.final_field): flow.vti, vorticity.png, snapshots


# --------------------------------------------------------------------------- checkpoints

#: the checkpoint of an unfinished validation run (the coupled runs' file name; its metadata says
#: ``kind = "fluid validation"``); removed when the run finishes
CHECKPOINT = "checkpoint.npz"
#: the flow at the end of a cylinder or sphere run (VTK image data of the whole domain: velocity,
#: pressure, vorticity, solid), which ParaView opens and ``vorticity.png`` is drawn from
FIELD = "flow.vti"
#: wall seconds between two checkpoints of a validation run (one is also written on Ctrl-C/SIGTERM)
CHECKPOINT_SECONDS = 30.0
_KIND = "fluid validation"


def _history_template(ndim: int, forces: bool):
    """The tree structure of a validation run's checkpoint: the flow and its concatenated
    per-step records (leaves are placeholders: the stored shapes are taken as they are)."""
    from finray.fluid import flow, immersed

    z = np.zeros(0)
    state = flow.FlowState(tuple(z for _ in range(ndim)), z, z)
    return state, flow.StepInfo(z, z, z, immersed.Forces(*(z,) * 6) if forces else None)


def save_restart(out: Path, name: str, params: dict, restart, extra: dict | None = None) -> None:
    """Write a validation run's :class:`~finray.fluid.validation.Restart` atomically, with the case
    and its parameters (and ``extra`` metadata: the snapshots so far), so that ``finray resume``
    can continue it."""
    import jax

    from finray.io.checkpoint import save_checkpoint

    hist = restart.history
    cat = jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]), *hist)
    meta = {"kind": _KIND, "case": name, "params": params, "t": float(restart.t),
            "chunks": [len(i.t) for i in hist], "ndim": len(restart.state.u),
            "forces": hist[0].forces is not None, **(extra or {})}
    save_checkpoint(Path(out) / CHECKPOINT, (restart.state, cat), meta)


def restart_meta(out: Path) -> dict | None:
    """The metadata of an unfinished validation run's checkpoint in ``out`` (None: there is none)."""
    from finray.io.checkpoint import CheckpointError, read_checkpoint_meta

    path = Path(out) / CHECKPOINT
    if not path.exists():
        return None
    try:
        meta = read_checkpoint_meta(path)
    except (CheckpointError, ValueError, KeyError):
        return None
    return meta if meta.get("kind") == _KIND else None


def load_restart(out: Path):
    """``(Restart, meta)`` of the validation run checkpointed in ``out``."""
    import jax

    from finray.fluid.validation import Restart
    from finray.io.checkpoint import load_checkpoint

    meta = restart_meta(out)
    if meta is None:
        raise CaseError(f"{out} has no checkpoint of a fluid validation run")
    (state, cat), _ = load_checkpoint(Path(out) / CHECKPOINT, _history_template(meta["ndim"], meta["forces"]),
                                      shapes=False)
    ends = np.cumsum([0] + list(meta["chunks"]))
    hist = [jax.tree_util.tree_map(lambda x, a=a, b=b: x[a:b], cat) for a, b in zip(ends[:-1], ends[1:])]
    return Restart(state, hist, float(meta["t"])), meta


#: the folder of a validation run's field snapshots (``t_NNNN.vti``) and their time series
#: (ParaView; ``finray animate DIR``): the coupled runs' names
SNAPSHOTS, PVD = "fields", "fields.pvd"
#: the speed, in U, a chunk length is estimated with when snapshots shorten the chunks
_U_EST = 1.5


def _image(field: dict, params: dict):
    """A :func:`~finray.fluid.validation.final_field` as VTK image data of the whole domain (a
    sphere computed on a quarter unfolded about its two cut faces)."""
    from finray.io.vtk import ImageData, unfold_mirrors

    img = ImageData(tuple(field["origin"]), float(field["spacing"]), tuple(field["shape"]), field["arrays"],
                    field["time"])
    return unfold_mirrors(img, ("y-", "z-")) if params.get("quarter") else img


def _write_image(path: Path, img) -> None:
    from finray.io.vtk import write_vti

    write_vti(path, img.origin, img.spacing, img.shape, img.arrays, time=img.time)


def _remove_snapshots(out: Path) -> None:
    """A fresh run's folder: no snapshots of an earlier run left listed or lying about."""
    (Path(out) / PVD).unlink(missing_ok=True)
    folder = Path(out) / SNAPSHOTS
    if folder.is_dir():
        for f in folder.glob("t_*.vti"):
            f.unlink()


def snapshot_chunk(params: dict, snapshots: int, cfl: float = 0.3) -> int | None:
    """The chunk length (steps) that puts about four chunk ends into each of ``snapshots`` equal
    intervals of ``t_end`` (a snapshot is written at the first chunk end at or after its time),
    estimated from the CFL step ``cfl h / 1.5 U``; None without snapshots."""
    if not snapshots:
        return None
    dt = params.get("cfl", cfl) / params["res"] / _U_EST
    return int(min(400, max(10, params["t_end"] / snapshots / dt / 4)))


class _Outputs:
    """``on_chunk`` of a validation run. After each chunk: a field snapshot when one is due
    (``snapshots`` evenly spaced times up to ``t_end``, each at the first chunk end at or after
    it); a checkpoint every :data:`CHECKPOINT_SECONDS` and, when a stop was asked for (Ctrl-C,
    SIGTERM), one at the end of the chunk, then :class:`_Stop`. With each checkpoint the
    per-step table so far (``table``, written atomically), so that the folder of a running or
    interrupted run can be plotted (:func:`report_unfinished`)."""

    def __init__(self, out: Path, name: str, params: dict, flag, table: str | None = None, snapshots: int = 0,
                 written: list | None = None, chunk: int | None = None):
        self.out, self.name, self.params, self.flag, self.table = Path(out), name, params, flag, table
        self.snapshots, self.written, self.chunk = int(snapshots), list(written or []), chunk
        self.last = time.perf_counter()
        self.saved = None  # (t, steps) of the last checkpoint

    def _snapshot(self, t: float, field) -> None:
        t_end, n = self.params["t_end"], self.snapshots
        i = (self.written[-1]["index"] if self.written else 0) + 1  # the next due time: t_end i / n
        if field is None or i > n or t < t_end * i / n * (1 - 1e-9):
            return
        while i < n and t >= t_end * (i + 1) / n * (1 - 1e-9):  # a chunk end past several: one snapshot
            i += 1
        rel = f"{SNAPSHOTS}/t_{len(self.written) + 1:04d}.vti"
        (self.out / SNAPSHOTS).mkdir(parents=True, exist_ok=True)
        _write_image(self.out / rel, _image(field(), self.params))
        self.written.append({"t": t, "file": rel, "index": i})
        self._write_pvd()

    def _write_pvd(self) -> None:
        from finray.io.vtk import write_pvd

        write_pvd(self.out / PVD, [(e["t"], e["file"]) for e in self.written])

    def prune(self) -> None:
        """Remove the snapshots written after the checkpoint a run resumes from."""
        from finray.io.vtk import prune_snapshots

        prune_snapshots(self.out, SNAPSHOTS, "t_*.vti", self.written, PVD)

    def __call__(self, restart, outputs=None) -> None:
        from finray.fluid.validation import _steps
        from finray.runner import _Stop

        series = None if outputs is None else outputs.series
        self.out.mkdir(parents=True, exist_ok=True)
        if self.snapshots:
            self._snapshot(float(restart.t), None if outputs is None else outputs.field)
        if self.flag.requested or time.perf_counter() - self.last >= CHECKPOINT_SECONDS:
            save_restart(self.out, self.name, self.params, restart,
                         {"snapshots": self.snapshots, "written": self.written, "chunk": self.chunk})
            if series is not None and self.table:
                _write_table(self.out, self.table, series(), self.name)
            self.last = time.perf_counter()
            self.saved = (restart.t, _steps(restart.history))
        if self.flag.requested:
            raise _Stop


class _Probed(Exception):
    """Ends a probe run (:func:`estimate`) after its third chunk."""


#: steps of each timed chunk of :func:`estimate`
_PROBE_CHUNK = 10


def estimate(spec: _Flow, params: dict) -> str:
    """``finray run FLOW --estimate``: the flow's set-up run for three chunks (one step, then two
    of :data:`_PROBE_CHUNK` steps: the first of them compiled, the second timed); the grid, the
    time step the run chose after its start, the steps to ``t_end`` at that step and the run's
    wall time at the timed rate. Nothing is written."""
    if not spec.restartable:  # Taylor-Green: a convergence study of fixed small runs
        return "a convergence study of short runs on fixed grids (no chunks to time); the quick one takes seconds"
    from finray.fluid.validation import _steps
    from finray.preflight import _clock

    marks = []

    def probe(restart, outputs=None):
        marks.append((time.perf_counter(), float(restart.t), _steps(restart.history),
                      tuple(restart.state.p.shape), str(restart.state.p.dtype)))
        if len(marks) == 3:
            raise _Probed

    t0 = time.perf_counter()
    try:
        spec.solve(params, None, chunk=_PROBE_CHUNK, on_chunk=probe)
    except _Probed:
        pass
    if len(marks) < 3:
        return "the run is shorter than the probe (three chunks): it finishes in about the time of the probe, " \
               f"{time.perf_counter() - t0:.1f} s"
    (w1, t1, n1, shape, dtype), (w2, t2, n2, _, _), (w3, t3, n3, _, _) = marks
    per_step = (w3 - w2) / (n3 - n2)
    dt = (t3 - t2) / (n3 - n2)
    t_end = float(params["t_end"])
    steps = n3 + max(0.0, t_end - t3) / dt
    cells = int(np.prod(shape))
    grid = " x ".join(str(n) for n in shape)
    return (f"grid        {grid} cells ({cells:,}), {dtype}, {len(shape)}D\n"
            f"time        dt = {dt:.4g} after the start (the CFL limit, chosen again each chunk), about "
            f"{steps:,.0f} steps to t = {t_end:g}\n"
            f"estimate    {1e3 * per_step:.1f} ms per step ({n3 - n2} steps timed; {per_step / cells * 1e9:.0f} "
            f"ns/cell/step), set-up and compiling {w2 - t0:.1f} s; the run: about "
            f"{_clock(steps * per_step + (w2 - t0))}")


def _runner(spec: _Flow):
    def run(out_dir: Path, params: dict | None, progress: bool = True, resume: bool = False,
            snapshots: int | None = None) -> dict:
        """Run (or, ``resume``, continue from the folder's checkpoint) and report; ``snapshots``:
        that many field snapshots at evenly spaced times (:class:`_Outputs`; the flows with a
        field, which then run in shorter chunks, :func:`snapshot_chunk`)."""
        import signal

        from finray.errors import RunInterrupted
        from finray.runner import _Stop, _StopFlag, _stop_on_signals

        out = Path(out_dir)
        restart, written = {}, []
        if snapshots is not None and (not spec.fields or snapshots < 1):
            raise CaseError(f"case {spec.name!r}: --snapshots does not apply (this flow writes no fields)"
                            if not spec.fields else f"--snapshots must be at least 1, got {snapshots}")
        if not resume:  # a fresh run: a stale checkpoint in the folder must not be resumed later
            (out / CHECKPOINT).unlink(missing_ok=True)
            chunk = snapshot_chunk(params, snapshots or 0)
        else:
            start, meta = load_restart(out)
            params, snapshots, written, chunk = (meta["params"], meta.get("snapshots") or 0,
                                                 meta.get("written") or [], meta.get("chunk"))
            restart["start"] = start
            if progress:
                print(f"finray: resuming {spec.name} at t = {start.t:.6g} "
                      f"({sum(meta['chunks'])} steps done) -> {out}", file=sys.stderr)
        if chunk is not None:
            restart["chunk"] = chunk
        flag = _StopFlag()
        saver = (_Outputs(out, spec.name, params, flag, spec.table, snapshots or 0, written, chunk)
                 if spec.restartable else None)
        if saver is not None:
            if resume:
                saver.prune()
            else:
                _remove_snapshots(out)
            restart["on_chunk"] = saver
        line = ProgressLine(spec.name) if progress else None
        t0 = time.perf_counter()
        try:
            with _stop_on_signals(flag, progress):
                result = spec.solve(params, line, **restart)
        except (_Stop, KeyboardInterrupt) as exc:
            if saver is None or saver.saved is None:
                raise RunInterrupted(f"{spec.name} interrupted before its first checkpoint; run it again",
                                     flag.signum or signal.SIGINT) from None
            t, steps = saver.saved
            how = "checkpoint written" if isinstance(exc, _Stop) else "the last checkpoint"
            raise RunInterrupted(f"{spec.name} interrupted at t = {t:.6g} ({steps} steps; {how}); continue "
                                 f"with: finray resume {out}", flag.signum or signal.SIGINT, steps) from None
        finally:
            if line is not None:
                line.close()
        series = result.pop("series", None)
        field = result.pop("field", None)
        data = summary(spec.name, params, result, time.perf_counter() - t0)
        data["reference"] = REFERENCES.get(spec.name, {})
        out.mkdir(parents=True, exist_ok=True)
        if series is not None and spec.table:
            _write_table(out, spec.table, series, spec.name)
        if field is not None:
            _write_image(out / FIELD, _image(field, params))
        write_summary(out, data)
        (out / CHECKPOINT).unlink(missing_ok=True)  # finished: nothing to resume
        data = report(spec.name, out)
        if progress:
            for row in data["comparison"]:
                print(f"finray: {spec.name}: {_describe(row, RANGE_SOURCE.get(spec.name, 'published'))}",
                      file=sys.stderr)
            if "max_dev_u" in data["headline"]:
                print(f"finray: {spec.name}: largest deviation from Ghia et al. (1982): u "
                      f"{data['headline']['max_dev_u']:.4f}, v {data['headline']['max_dev_v']:.4f}", file=sys.stderr)
        return data
    return run


def _dtype(params):
    import jax.numpy as jnp

    return jnp.float64 if params["precision"] == "float64" else jnp.float32


#: how the fixed bodies are penalised (``flow.StepConfig``): "stage", each Runge-Kutta stage
#: imposes the mask's solid fraction (the default); "timed", the band relaxes over ``band_time``
#: (in cell passage times h / U) and each stage penalises towards the pressure gradient its
#: projection subtracts, which makes a steady flow independent of dt (docs/fluid.md)
PENALISATIONS = ("stage", "timed")


def _penalty(p) -> dict:
    """The penalisation keywords of a validation flow from a case's parameters."""
    if p["penalisation"] == "stage":
        return {}
    return {"band_time": p["band_time"] / p["res"], "pressure_guess": True}  # h / U with D = U = 1


def _flows() -> list[_Flow]:
    from finray.fluid import validation as V
    from finray.fluid.advection import SCHEMES
    from finray.fluid.flow import CFL_MAX
    from finray.fluid.immersed import LIFT_ORIGINS

    def tg(fn):
        return lambda p, progress, **_: fn(quick=p["quick"])

    cavity = {"n": 128, "t_end": 20.0, "precision": "float32"}
    cav_check = _check("cavity", positive=("t_end",), whole=("n",), choices={"precision": PRECISIONS})
    pen = {"penalisation": "stage", "band_time": 0.2, "lift_origin": "band"}
    re40 = {"res": 20, "t_end": 30.0, "lx": 16.0, "ly": 12.0, "precision": "float32", **pen}
    re100 = {"res": 20, "t_end": 150.0, "lx": 28.0, "ly": 16.0, "upstream": 12.0, "advection": "central",
             "cfl": 0.3, "precision": "float32", **pen}
    sphere = {"res": 10, "t_end": 25.0, "lx": 10.0, "lyz": 6.0, "upstream": 3.0, "advection": "central",
              "quarter": True, "precision": "float32", **pen}
    _resolved = {"res": (MIN_CELLS_PER_DIAMETER, "cells per diameter: a coarser grid cannot represent the body")}
    return [
        _Flow("taylor-green-2d", "2D Taylor-Green vortex: order of accuracy in space and time, divergence",
              {"quick": False}, {"quick": True}, tg(V.taylor_green_2d), table=None, restartable=False),
        _Flow("taylor-green-3d", "3D decaying Beltrami (ABC) flow, exact solution: order of accuracy in space",
              {"quick": False}, {"quick": True}, tg(V.beltrami_3d), table=None, restartable=False),
        _Flow("cavity-re100", "lid-driven cavity at Re = 100 against Ghia et al. (1982)", cavity, {"n": 32},
              lambda p, progress, **r: V.cavity(100, n=p["n"], t_end=p["t_end"], dtype=_dtype(p), progress=progress,
                                                series=True, **r), "profiles.csv", cav_check),
        _Flow("cavity-re1000", "lid-driven cavity at Re = 1000 against Ghia et al. (1982)", {**cavity, "t_end": 60.0},
              {"n": 32}, lambda p, progress, **r: V.cavity(1000, n=p["n"], t_end=p["t_end"], dtype=_dtype(p),
                                                           progress=progress, series=True, **r), "profiles.csv",
              cav_check),
        _Flow("cylinder-re40", "fixed circular cylinder at Re = 40: drag and recirculation length", re40, {"res": 10},
              lambda p, progress, **r: V.cylinder_re40(res=p["res"], lx=p["lx"], ly=p["ly"], t_end=p["t_end"],
                                                       dtype=_dtype(p), progress=progress, series=True,
                                                       lift_origin=p["lift_origin"], **_penalty(p), **r),
              fields=True,
              validate=_check("cylinder-re40", positive=("t_end", "lx", "ly", "band_time"), whole=("res",),
                              choices={"precision": PRECISIONS, "penalisation": PENALISATIONS,
                                       "lift_origin": LIFT_ORIGINS},
                              at_least=_resolved)),
        _Flow("cylinder-re100", "fixed circular cylinder at Re = 100: Strouhal number, drag, lift", re100,
              {"res": 8, "t_end": 60.0},
              lambda p, progress, **r: V.cylinder_re100(res=p["res"], t_end=p["t_end"], lx=p["lx"], ly=p["ly"],
                                                        upstream=p["upstream"], advection=p["advection"],
                                                        cfl=p["cfl"], dtype=_dtype(p), progress=progress,
                                                        series=True, lift_origin=p["lift_origin"], **_penalty(p),
                                                        **r),
              fields=True,
              validate=_check("cylinder-re100", positive=("t_end", "lx", "ly", "upstream", "cfl", "band_time"),
                              whole=("res",),
                              choices={"precision": PRECISIONS, "advection": SCHEMES, "penalisation": PENALISATIONS,
                                       "lift_origin": LIFT_ORIGINS},
                              at_most={"cfl": CFL_MAX}, at_least=_resolved)),
        _Flow("sphere-re100", "fixed sphere at Re = 100 (3D): drag against the Clift-Grace-Weber correlation "
              "(computed in a quarter of the domain, two symmetry planes)", sphere, {"res": 6, "t_end": 15.0},
              lambda p, progress, **r: V.sphere_re100(res=p["res"], t_end=p["t_end"], lx=p["lx"], lyz=p["lyz"],
                                                      upstream=p["upstream"], advection=p["advection"],
                                                      quarter=p["quarter"], dtype=_dtype(p), progress=progress,
                                                      series=True, lift_origin=p["lift_origin"], **_penalty(p),
                                                      **r),
              fields=True,
              validate=_check("sphere-re100", positive=("t_end", "lx", "lyz", "upstream", "band_time"),
                              whole=("res",),
                              choices={"precision": PRECISIONS, "advection": SCHEMES, "penalisation": PENALISATIONS,
                                       "lift_origin": LIFT_ORIGINS},
                              at_least=_resolved)),
    ]


#: what each parameter of the validation flows is (the comments of their parameter files)
NOTES = {
    "res": "cells per diameter D (at least 4)",
    "n": "cells per side of the cavity",
    "t_end": "simulated time, in D/U",
    "lx": "domain length along the flow, in D",
    "ly": "domain width across the flow, in D (slip walls)",
    "lyz": "domain width and height across the flow, in D (slip walls)",
    "upstream": "fluid ahead of the body's centre, in D",
    "advection": "convection scheme: quick (limited), central or upwind",
    "cfl": "Courant number of the time step, chosen again each chunk (at most 1)",
    "quarter": "compute the quarter y, z >= 0 only (two symmetry planes; the drag of the whole)",
    "precision": "float32 or float64",
    "penalisation": "stage (each stage imposes the solid fraction) or timed (a steady state independent of dt)",
    "band_time": "with penalisation = timed: the interface band's relaxation time, in h/U",
    "lift_origin": ("where the surface-stress drag samples the fluid: band (2, 3, 4 cells out from each band cell) "
                    "or surface (as far out from the surface; docs/power.md)"),
    "quick": "the coarse, short version of the convergence study",
}
_CAVITY_NOTES = {"t_end": "simulated time, in side lengths / lid speed"}


def _register():
    for spec in _flows():
        register(Case(spec.name, spec.description, spec.defaults, spec.quick, _runner(spec),
                      reporter=lambda out, name=spec.name: report(name, out), validate=spec.validate,
                      estimator=lambda params, spec=spec: estimate(spec, params),
                      notes={k: v for k, v in {**NOTES, **(_CAVITY_NOTES if spec.name.startswith("cavity")
                                                                      else {})}.items() if k in spec.defaults}))


_register()
