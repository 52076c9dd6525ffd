"""The run driver: a :class:`~finray.setup.CoupledSetup` -> a run folder that survives interruption.

:func:`run_setup` runs the set-up in chunks (:func:`finray.coupling.simulate_coupled`,
one compiled ``lax.scan`` per chunk) and after every chunk

1. appends one row per step to ``timeseries.csv`` (flushed and fsync-ed), from the
   column providers in :data:`COLUMNS`, and the same rows to ``timeseries.h5`` (units as
   attributes, :mod:`finray.io.hdf5`; rebuilt from the CSV on resume if it is unreadable);
2. saves the fluid fields as VTK image data when a snapshot is due
   (``fields/step_NNNNNN.vti``, listed with their times in ``fields.pvd``);
3. writes a checkpoint of the complete coupled state every ``checkpoint_every``
   chunks or ``checkpoint_seconds`` of wall time, and at the end (``checkpoint.npz``,
   atomic: a crash while writing keeps the previous one);
4. updates the progress line on stderr and ``run.json`` (status, steps written, step of the
   last checkpoint, wall time).

Ctrl-C or SIGTERM stops the run at the end of the current chunk, after a final
checkpoint; :func:`resume_setup` (``finray resume DIR``) continues from the last
checkpoint, first dropping the rows and snapshots written after it, so that the
resumed outputs equal those of an uninterrupted run. ``kill -9`` loses at most the
work since the last checkpoint. A run that blows up keeps its outputs up to the last
good chunk and says when and where it failed.

The run folder is all a report needs (``finray plot DIR``): ``run.json``,
``timeseries.csv``, ``fields.pvd`` and the snapshots, ``checkpoint.npz`` (``timeseries.h5``
is a copy of the CSV with units, for other tools).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from functools import partial
from pathlib import Path
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

import finray
from finray import coupling
from finray.bodies.raster import body_masks
from finray.errors import FinrayError, ModelError, RunInterrupted
from finray.fluid import diagnostics
from finray.fluid.grid import face_name
from finray.io import vtk
from finray.io.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from finray.io.hdf5 import H5_ERRORS, TimeSeriesH5
from finray.io.output import atomic_write_text, write_json
from finray.mbd.kinematics import centres_of_mass, forward_kinematics
from finray.setup import CoupledSetup

__all__ = ["run_setup", "resume_setup", "read_run", "RunResult", "RunInterrupted", "ChunkProgress",
           "COLUMNS", "record_columns", "power_step_columns", "snapshot_fields", "grid_origin", "initial_coupled_state", "snapshot_steps",
           "RUN_JSON", "CHECKPOINT", "TIMESERIES", "TIMESERIES_H5", "PVD"]

RUN_JSON = "run.json"
CHECKPOINT = "checkpoint.npz"
TIMESERIES = "timeseries.csv"
TIMESERIES_H5 = "timeseries.h5"
PVD = "fields.pvd"
FIELDS = "fields"

#: run.json keys the driver owns; the caller's ``metadata`` must not use them
_OWN_KEYS = ("finray_version", "device", "name", "dt", "n_steps", "chunk", "t_start", "t_end", "period",
             "body_length", "grid", "options", "status", "step", "t", "checkpoint_step", "wall_time_s", "message",
             "files")


# --------------------------------------------------------------------------- time-series columns


def record_columns(setup: CoupledSetup, info) -> dict[str, np.ndarray]:
    """Pose, velocities, hinge angles and torques, centre of mass (README, ``timeseries.csv``)."""
    from finray.cases.vacuum import records_table

    st = info.state
    com = np.asarray(centres_of_mass(setup.model, jax.tree_util.tree_map(jnp.asarray, st)))
    names, rows = records_table(setup.model, st, com, info.torque)
    return {n: rows[:, i] for i, n in enumerate(names)}


def power_step_columns(setup: CoupledSetup, info) -> dict[str, np.ndarray]:
    """Powers (eq. 34, ``P_h``), per-body forces and moments, hinge hydrodynamic torques
    (:func:`finray.power.step_columns`; units and names in :func:`finray.power.power_columns`)."""
    from finray.power import step_columns

    return step_columns(setup.model, setup.shapes, info, body_length=setup.body_length)


#: Column providers of ``timeseries.csv``: ``provider(setup, info) -> {name: (n,) array}``,
#: ``info`` the chunk's :class:`~finray.coupling.CoupledInfo` stacked over its ``n`` steps
#: (host arrays). Columns appear in this order; add providers here (e.g. power).
COLUMNS: list[Callable[[CoupledSetup, Any], dict[str, np.ndarray]]] = [record_columns, power_step_columns]


def _chunk_columns(setup, info, providers) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    n = int(np.shape(info.umax)[0])
    for provider in providers:
        for name, values in provider(setup, info).items():
            if name in out:
                raise ValueError(f"time-series column {name!r} is given by two providers")
            v = np.asarray(values, dtype=float).reshape(-1)
            if v.shape[0] != n:
                raise ValueError(f"column {name!r} has {v.shape[0]} values for a chunk of {n} steps")
            out[name] = v
    return out


class _TimeSeries:
    """``timeseries.csv``, appended chunk by chunk; one row per step (row k is step k).

    ``h5`` gets the same rows; when it cannot be written the run goes on with the CSV alone.
    """

    def __init__(self, path: Path, h5: TimeSeriesH5 | None = None):
        self.path = path
        self.h5 = h5

    def _mirror(self, op: str, *args) -> None:
        if self.h5 is None:
            return
        try:
            getattr(self.h5, op)(*args)
        except H5_ERRORS as exc:
            path, self.h5 = self.h5.path, None
            with contextlib.suppress(OSError):
                path.unlink(missing_ok=True)
            sys.stderr.write(f"\nfinray: warning: {path.name} not written ({type(exc).__name__}: {exc}); "
                             f"{self.path.name} is complete; finray resume {path.parent} rebuilds it\n")
            sys.stderr.flush()

    def append(self, cols: dict[str, np.ndarray]) -> None:
        names = list(cols)
        rows = np.stack([cols[n] for n in names], axis=1)
        new = not self.path.exists()
        if not new:
            header = self.header()
            if header != names:
                raise CheckpointError(_column_mismatch(self.path, header, names))
        cells = [[f"{v:.12g}" for v in r] for r in rows]
        text = "".join(",".join(r) + "\n" for r in cells)
        with open(self.path, "a", encoding="utf-8") as f:
            if new:
                f.write(",".join(names) + "\n")
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        values = np.array(cells, dtype=float).reshape(len(cells), len(names))  # the CSV's values
        self._mirror("append", {n: values[:, i] for i, n in enumerate(names)})

    def header(self) -> list[str]:
        with open(self.path, encoding="utf-8") as f:
            return f.readline().rstrip("\n").split(",")

    def truncate(self, n_rows: int) -> None:
        """Keep the header and the first ``n_rows`` complete rows (drop what follows a checkpoint)."""
        if n_rows == 0 and not self.path.exists():
            self._mirror("restore", self.path, 0)
            return
        if not self.path.exists():
            raise CheckpointError(f"{self.path} is missing; the checkpoint is at step {n_rows}")
        with open(self.path, encoding="utf-8") as f:
            lines = f.readlines()
        if not lines:
            raise CheckpointError(f"{self.path} is empty; the checkpoint is at step {n_rows}")
        width = lines[0].count(",")
        body = [ln for ln in lines[1:n_rows + 1] if ln.endswith("\n") and ln.count(",") == width]
        if len(body) < n_rows:
            raise CheckpointError(f"{self.path} has {len(body)} complete rows, the checkpoint is at step {n_rows}")
        kept = lines[0] + "".join(body)
        if kept != "".join(lines):
            atomic_write_text(self.path, kept)
        self._mirror("restore", self.path, n_rows)


# --------------------------------------------------------------------------- fields


def initial_coupled_state(setup: CoupledSetup) -> coupling.CoupledState:
    """The coupled state a fresh run starts from; its tree structure is the checkpoints' template.

    The fluid is at rest, except in the masks of a tree whose free degrees of freedom are given
    initial velocities (:func:`finray.coupling.initial_fluid`)."""
    fluid = coupling.initial_fluid(setup.model, setup.shapes, setup.grid, setup.state,
                                   mask_shift=setup.config.mask_shift)
    return coupling.CoupledState(setup.state, fluid)


def snapshot_fields(setup: CoupledSetup, cs) -> dict[str, np.ndarray]:
    """Cell-centred fields of a coupled state for VTK: velocity (3 components), pressure,
    vorticity (z component in 2D, vector in 3D), the Q-criterion (Hunt, Wray & Moin 1988: the
    vortex cores, for ParaView's contours; inside a rotating body it is positive too) and the
    solid mask of all bodies."""
    frame = getattr(cs, "frame", None)
    uc, p, w, q, solid = _snapshot_arrays(setup.grid, setup.model, setup.shapes, cs.fluid, cs.mbd, frame,
                                          shift=float(setup.config.mask_shift))
    f32 = np.float32
    return {"velocity": np.asarray(uc).astype(f32), "pressure": np.asarray(p).astype(f32),
            "vorticity": np.asarray(w).astype(f32), "q_criterion": np.asarray(q).astype(f32),
            "solid": np.asarray(solid).astype(f32)}


@partial(jax.jit, static_argnames=("shift",))
def _snapshot_arrays(grid, model, shapes, fluid, mbd, frame, shift: float):
    """The snapshot's fields as one compiled program (``frame``: masks on a grid that moved
    with the frame)."""
    velocity, w, q = diagnostics.snapshot_fields(fluid.u, grid)
    poses = forward_kinematics(model, mbd).poses
    if frame is not None:
        poses = coupling.grid_poses(model, poses, frame)
    chi = body_masks(grid, shapes, poses, mbd.t, shift=shift)
    return velocity, fluid.p, w, q, jnp.max(chi, axis=0)


def grid_origin(setup: CoupledSetup, cs) -> tuple[float, ...]:
    """Lab position of the grid's corner: the origin plus the frame displacement (moving frame)."""
    frame = getattr(cs, "frame", None)
    shift = np.zeros(setup.grid.ndim) if frame is None else np.asarray(frame, float)
    return tuple(float(o + x) for o, x in zip(setup.grid.origin, shift))


def snapshot_steps(n_steps: int, snapshots: int, period_snapshots: int = 0,
                   steps_per_period: float | None = None) -> list[int]:
    """Steps at which fields are due: ``snapshots`` evenly spaced ones, always the last step,
    and ``period_snapshots`` evenly spaced over the last period of ``steps_per_period`` steps
    (the last of them at the end; none when the run is not periodic).

    A snapshot is taken at the first chunk end at or after its step.
    """
    k = max(int(snapshots), 1)
    due = {int(round(n_steps * i / k)) for i in range(1, k + 1)} | {n_steps}
    return sorted(due | set(_period_steps(n_steps, period_snapshots, steps_per_period)))


def _period_steps(n_steps: int, period_snapshots: int, steps_per_period: float | None) -> list[int]:
    """The steps of the last period's ``period_snapshots`` snapshots, the last at the end (none
    when the run is not periodic)."""
    m = int(period_snapshots)
    if m <= 0 or not steps_per_period:
        return []
    span = min(float(steps_per_period), float(n_steps))
    return sorted({max(int(round(n_steps - span * j / m)), 1) for j in range(m)})


def period_snapshot_note(n_steps: int, chunk: int, period_snapshots: int, steps_per_period: float | None) -> str | None:
    """A line for the user when the last period's snapshots (:func:`snapshot_steps`) do not fall
    on chunk ends, where they are taken: the phases ``t/T`` they get, and the chunk that would
    make them exact. None when they are exact (or there are none)."""
    due = _period_steps(n_steps, period_snapshots, steps_per_period)
    taken = [min(-(-s // chunk) * chunk, n_steps) for s in due]
    if taken == due:
        return None
    m = len(due)
    spacing = min(float(steps_per_period), float(n_steps)) / m
    whole = abs(spacing - round(spacing)) < 1e-6 * max(spacing, 1.0)  # period / dt is a float
    fit = next((c for c in range(int(chunk), 0, -1) if int(round(spacing)) % c == 0), None) if whole else None
    phases = ", ".join(f"{s / steps_per_period:.3g}" for s in taken)
    hint = f"; chunks of {fit} steps (time.chunk) would make them exact" if fit else ""
    return (f"the last period's {m} snapshots are taken at chunk ends ({chunk} steps): t/T = {phases} "
            f"instead of every {spacing:g} steps{hint}")


# --------------------------------------------------------------------------- progress


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


class ProgressLine:
    """``progress(t, t_end, steps)`` for a run without a checkpoint (the fluid validation flows, the
    oscillating cylinder, each stiffness of the flapping plate): one ``\\r`` line on stderr with the
    simulated time, a bar, steps per second and the ETA. The first chunk includes compiling the
    step, so the rate and the ETA are measured from its end on (``--:--`` until then)."""

    def __init__(self, name: str, stream=None):
        self.name, self.stream = name, stream or sys.stderr
        self.first = None  # (wall, t, steps) at the end of the first chunk
        self.shown = False

    def __call__(self, t: float, t_end: float, steps: int) -> None:
        now = time.perf_counter()
        frac = min(1.0, max(0.0, t / t_end)) if t_end > 0 else 1.0
        rate, eta = "", math.inf
        if self.first is None:
            self.first = (now, t, steps)
        elif now > self.first[0] and t > self.first[1]:
            w0, t0, s0 = self.first
            rate = f"  {(steps - s0) / (now - w0):7.0f} steps/s"
            eta = (now - w0) / (t - t0) * max(0.0, t_end - t)
        n = min(20, int(20 * frac + 1e-3))
        self.stream.write(f"\r  {self.name} t = {t:.3f} / {t_end:.3f} [{'#' * n}{'.' * (20 - n)}] "
                          f"{100 * frac:5.1f}%{rate}  ETA {_clock(eta)} ")
        self.stream.flush()
        self.shown = True

    def chunk_callback(self, t_end: float):
        """A :func:`finray.coupling.simulate_coupled` callback that shows the line after each chunk."""
        done = [0]

        def callback(cs, info):
            t = np.asarray(info.state.t)
            done[0] += t.shape[0]
            self(float(t[-1]), t_end, done[0])

        return callback

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


class _Progress:
    """One ``\\r`` line on stderr: simulated time, bar, %, steps/s, ETA, swimming velocity (of a
    tree whose base has a free degree of freedom; a towed or tethered one's is prescribed).

    The velocity is shown by its signed world components, ``U = (+0.228, -0.001) L/s``: a
    swimmer that drifts backwards or sinks shows it (the shipped eel and pufferfish head along -x).

    The rate is that of the last ``RATE_WINDOW`` chunks, measured from the end of the first
    one: the first chunk includes the compilation (often most of a short run's wall time),
    so until a second chunk is done the rate counts it and the ETA shows ``--:--``.
    """

    RATE_WINDOW = 20

    def __init__(self, setup: CoupledSetup, step0: int, enabled: bool, stream=None):
        self.setup, self.step0, self.enabled = setup, step0, enabled
        self.stream = stream or sys.stderr
        self.wall0 = time.perf_counter()
        self.track: deque = deque()
        self.marks: deque = deque(maxlen=self.RATE_WINDOW + 1)  # (wall, step) of recent updates
        self.shown = False
        self.swims = bool(setup.model.free_base_dofs)
        self.width = 0  # the longest line written (a shorter one is padded to cover it)

    def _write(self, line: str) -> None:
        self.stream.write("\r" + line.ljust(self.width))
        self.stream.flush()
        self.width = max(self.width, len(line))
        self.shown = True

    def start(self, step: int, t: float) -> None:
        """The line shown until the first chunk is done: on a fine grid, planning the bodies'
        windows and compiling the step take minutes before any step is counted."""
        if not self.enabled:
            return
        s = self.setup
        frac = step / s.n_steps
        self._write(f"  {s.name} t = {t:.3f} / {s.t_end:.3f} [{'.' * 20}] {100 * frac:5.1f}%  preparing: planning "
                    f"the bodies' windows and compiling the step (the first chunk includes it)")

    def velocity(self, t, pos) -> np.ndarray:
        """Mean velocity of the reference body over the last period (or the last chunk)."""
        for ti, pi in zip(t, pos):
            self.track.append((float(ti), np.asarray(pi, float)))
        window = self.setup.period
        if window:
            while len(self.track) > 2 and self.track[-1][0] - self.track[1][0] >= window - 1e-12:
                self.track.popleft()
        else:
            while len(self.track) > len(t) + 1:
                self.track.popleft()
        (ta, pa), (tb, pb) = self.track[0], self.track[-1]
        return (pb - pa) / (tb - ta) if tb > ta else np.zeros_like(pb)

    def rate(self, step: int, wall: float) -> tuple[float, bool]:
        """Steps per second and whether the rate excludes the first chunk (the compilation)."""
        self.marks.append((wall, step))
        if len(self.marks) >= 2:
            (wa, sa), (wb, sb) = self.marks[0], self.marks[-1]
            if wb > wa:
                return (sb - sa) / (wb - wa), True
        el = wall - self.wall0
        return ((step - self.step0) / el if el > 0 else 0.0), False

    def update(self, step: int, info) -> None:
        st = info.state
        if not self.enabled:
            return
        u = self.velocity(np.asarray(st.t), np.asarray(st.position)) if self.swims else None
        s = self.setup
        rate, steady = self.rate(step, time.perf_counter())
        frac = step / s.n_steps
        eta = (s.n_steps - step) / rate if rate > 0 and steady else float("inf")
        t = float(np.asarray(st.t)[-1])
        width = 20
        fill = int(round(width * frac))
        if u is None:
            speed = ""
        elif s.body_length:
            speed = "U = (" + ", ".join(f"{v + 0.0:+.3f}" for v in u / s.body_length) + ") L/s "
        else:
            speed = "U = (" + ", ".join(f"{v + 0.0:+.3g}" for v in u) + ") "
        self._write(f"  {s.name} t = {t:.3f} / {s.t_end:.3f} [{'#' * fill}{'.' * (width - fill)}] "
                    f"{100 * frac:5.1f}%  {rate:7.1f} steps/s  ETA {_clock(eta)}  {speed}")

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


# --------------------------------------------------------------------------- interruption


def _column_mismatch(path: Path, header: list[str], names: list[str]) -> str:
    """The message for a time series whose columns are not the ones the run writes (a folder
    written by another version of finray, or a case changed under it): what differs, briefly."""
    missing = [n for n in names if n not in header]
    extra = [n for n in header if n not in names]

    def few(xs):
        return ", ".join(xs[:6]) + (f" and {len(xs) - 6} more" if len(xs) > 6 else "")

    parts = []
    if missing:
        parts.append(f"the run writes {len(missing)} column(s) it lacks ({few(missing)})")
    if extra:
        parts.append(f"it has {len(extra)} column(s) the run does not write ({few(extra)})")
    if not parts:
        parts.append("its columns are in another order")
    return (f"{path} does not match this run: {'; '.join(parts)}. It was written by another version of "
            f"finray or for another case; run the case again into a new folder")


class _Stop(Exception):
    pass


@dataclasses.dataclass
class _StopFlag:
    signum: int | None = None
    requested: bool = False


@contextlib.contextmanager
def _stop_on_signals(flag: _StopFlag, verbose: bool):
    """SIGINT/SIGTERM set ``flag``; a second Ctrl-C aborts at once (KeyboardInterrupt)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if flag.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        flag.signum, flag.requested = signum, True
        if verbose:
            sys.stderr.write(f"\nfinray: {signal.Signals(signum).name} received: stopping at the end of this chunk "
                             "(Ctrl-C again to abort without a checkpoint)\n")
            sys.stderr.flush()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


# --------------------------------------------------------------------------- the driver


@dataclasses.dataclass(frozen=True)
class ChunkProgress:
    """What an ``on_chunk`` hook sees after each chunk; returning True stops the run there."""

    step: int
    n_steps: int
    t: float
    state: Any  # the CoupledState at the end of the chunk


@dataclasses.dataclass(frozen=True)
class RunResult:
    out_dir: Path
    status: str  # "complete"
    step: int
    n_steps: int
    t: float
    wall_time_s: float
    state: Any  # the final CoupledState


def read_run(out_dir: Path) -> dict:
    """The ``run.json`` of a run folder (raises :class:`CheckpointError` if there is none)."""
    import json

    p = Path(out_dir) / RUN_JSON
    if not p.exists():
        raise CheckpointError(f"{out_dir} is not a run folder: it has no {RUN_JSON}")
    return json.loads(p.read_text(encoding="utf-8"))


def _device() -> str:
    return str(jax.devices()[0])


def _h5_file(setup: CoupledSetup, out: Path, meta: dict) -> TimeSeriesH5:
    """``timeseries.h5`` with the run's attributes; ``unit_system`` from the caller's metadata,
    else the set-up's ``units`` ("SI", or "case": the case's own units)."""
    g = setup.grid
    attrs = {"title": f"finray time series: {setup.name}", "case": str(meta.get("case", setup.name)),
             "name": setup.name, "dt": setup.dt, "n_steps": setup.n_steps, "t_start": meta.get("t_start"),
             "period": setup.period, "body_length": setup.body_length, "grid_shape": list(g.shape),
             "grid_spacing": g.h, "grid_origin": list(g.origin)}
    return TimeSeriesH5(out / TIMESERIES_H5, attrs, dim=setup.model.dim,
                        unit_system=str(meta.get("unit_system", setup.units)))


class _Run:
    def __init__(self, setup: CoupledSetup, out_dir: Path, meta: dict, columns, progress: bool, on_chunk,
                 step: int = 0, wall_before: float = 0.0, snapshots: list | None = None):
        self.setup, self.out, self.meta = setup, Path(out_dir), meta
        opts = meta["options"]
        self.checkpoint_every = int(opts["checkpoint_every"])
        self.checkpoint_seconds = float(opts["checkpoint_seconds"])
        spp = setup.period / setup.dt if setup.period else None
        self.targets = snapshot_steps(setup.n_steps, int(opts["snapshots"]), int(opts.get("period_snapshots", 0)), spp)
        self.columns = list(COLUMNS if columns is None else columns)
        self.series = _TimeSeries(self.out / TIMESERIES, _h5_file(setup, self.out, meta))
        self.progress = _Progress(setup, step, progress)
        self.verbose = progress
        self.on_chunk = on_chunk
        self.step = self.ckpt_step = self.step0 = step
        self.wall_before = wall_before
        self.wall0 = time.perf_counter()
        self.ckpt_wall = self.wall0
        self.chunks_since = 0
        self.snapshots = list(snapshots or [])
        self.follow_state: dict = {}  # the follow filter (coupling.simulate_coupled), saved with checkpoints
        self.flag = _StopFlag()
        self.cs = None
        self.t = float(np.asarray(setup.state.t)) + step * setup.dt

    # -- bookkeeping ----------------------------------------------------------------------
    @property
    def wall(self) -> float:
        return self.wall_before + time.perf_counter() - self.wall0

    def write_meta(self, status: str, message: str | None = None) -> None:
        self.meta.update(status=status, step=self.step, t=self.t, checkpoint_step=self.ckpt_step,
                         wall_time_s=self.wall, message=message, device=_device())
        write_json(self.out / RUN_JSON, self.meta)

    def checkpoint(self, status: str = "running") -> None:
        save_checkpoint(self.out / CHECKPOINT, self.cs,
                        {"step": self.step, "t": self.t, "wall_time_s": self.wall, "snapshots": self.snapshots,
                         "finray_version": finray.__version__, "name": self.setup.name,
                         "follow": self.follow_state})
        self.ckpt_step, self.ckpt_wall, self.chunks_since = self.step, time.perf_counter(), 0
        self.write_meta(status)

    def snapshot(self, kind: str) -> None:
        if self.snapshots and self.snapshots[-1]["step"] == self.step:
            return
        rel = f"{FIELDS}/step_{self.step:06d}.vti"
        g = self.setup.grid
        vtk.write_vti(self.out / rel, grid_origin(self.setup, self.cs), g.h, g.shape,
                      snapshot_fields(self.setup, self.cs), time=self.t)
        self.snapshots.append({"step": self.step, "t": self.t, "file": rel, "kind": kind})
        self.write_pvd()

    def write_pvd(self) -> None:
        vtk.write_pvd(self.out / PVD, [(e["t"], e["file"]) for e in self.snapshots])

    def prune_fields(self) -> None:
        """Delete snapshot files the checkpoint does not list (written after it)."""
        vtk.prune_snapshots(self.out, FIELDS, "step_*.vti", self.snapshots, PVD)

    # -- the chunk callback -----------------------------------------------------------------
    def after_chunk(self, cs, info) -> None:
        info = jax.device_get(info)
        n = int(np.shape(info.umax)[0])
        self.series.append(_chunk_columns(self.setup, info, self.columns))
        self.cs, self.step = cs, self.step + n
        self.t = float(np.asarray(info.state.t)[-1])
        self.chunks_since += 1
        self.write_meta("running")  # the rows on disk
        self.progress.update(self.step, info)
        last_target = max([e["step"] for e in self.snapshots if e["kind"] == "scheduled"], default=0)
        if any(last_target < s <= self.step for s in self.targets):
            self.snapshot("scheduled")
        if self.on_chunk is not None and self.on_chunk(ChunkProgress(self.step, self.setup.n_steps, self.t, cs)):
            self.flag.requested = True
        stop = self.flag.requested and self.step < self.setup.n_steps
        if stop:
            self.snapshot("stop")
        if (stop or self.step >= self.setup.n_steps or self.chunks_since >= self.checkpoint_every
                or time.perf_counter() - self.ckpt_wall >= self.checkpoint_seconds):
            self.checkpoint("interrupted" if stop else "running")
        if stop:
            raise _Stop

    # -- the loop ----------------------------------------------------------------------------
    def drive(self, cs) -> RunResult:
        s = self.setup
        self.cs = cs
        self.write_meta("running")
        try:
            if self.step < s.n_steps:
                self.progress.start(self.step, self.t)
                with _stop_on_signals(self.flag, self.verbose):
                    coupling.simulate_coupled(s.model, s.shapes, s.grid, s.flow, s.state, s.dt, s.n_steps - self.step,
                                              chunk=s.chunk, config=s.config, callback=self.after_chunk, start=cs,
                                              follow=s.follow, follow_time=s.period, follow_state=self.follow_state,
                                              symmetry=s.symmetry)
        except _Stop:
            self.progress.close()
            how = signal.Signals(self.flag.signum).name if self.flag.signum else "request"
            raise RunInterrupted(
                f"interrupted by {how} at step {self.step}/{s.n_steps} (t = {self.t:.6g}); checkpoint written; "
                f"continue with: finray resume {self.out}", self.flag.signum, self.step) from None
        except KeyboardInterrupt:
            self.progress.close()
            self.write_meta("aborted", f"aborted at step {self.step}; last checkpoint at step {self.ckpt_step}")
            raise RunInterrupted(
                f"aborted at step {self.step}/{s.n_steps} without a new checkpoint; the last one is at step "
                f"{self.ckpt_step}: continue with: finray resume {self.out}", signal.SIGINT, self.ckpt_step) from None
        except ModelError as exc:
            self.progress.close()
            if self.step > self.ckpt_step:  # keep the last good chunk
                self.snapshot("stop")
                self.checkpoint("failed")
            kept = (f"; {self.out} holds the outputs up to step {self.step} (t = {self.t:.6g})"
                    if self.step else "")
            if self.step0:
                kept += f" (the step of the failure is counted from the resume at step {self.step0})"
            self.write_meta("failed", str(exc))
            raise ModelError(f"{exc}{kept}") from None
        self.progress.close()
        if self.step >= s.n_steps and not (self.snapshots and self.snapshots[-1]["step"] == self.step):
            self.snapshot("scheduled")
        if self.ckpt_step != self.step or not (self.out / CHECKPOINT).exists():
            self.checkpoint("complete")
        self.write_meta("complete")
        return RunResult(self.out, "complete", self.step, s.n_steps, self.t, self.wall, self.cs)


LOCK = ".run.lock"


def lock_holder(out: Path) -> int | None:
    """The process id of another live process that holds the run folder's lock (None: none does;
    a lock left by a killed run is stale)."""
    try:
        pid = int((Path(out) / LOCK).read_text().strip() or 0)
    except (OSError, ValueError):
        return None
    if pid <= 0 or pid == os.getpid():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass
    return pid


@contextlib.contextmanager
def _exclusive(out: Path):
    """One driver per run folder: a lock file with the writer's process id (stale ones are taken over)."""
    lock = out / LOCK
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            break
        except FileExistsError:
            pid = lock_holder(out)
            if pid is not None:
                raise FinrayError(f"{out} is being written by process {pid}: stop it first (or wait for it)")
            lock.unlink(missing_ok=True)  # left by a killed run
    else:
        raise FinrayError(f"cannot lock {out}")
    try:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        yield
    finally:
        lock.unlink(missing_ok=True)


def _clean(out: Path) -> None:
    """Remove a previous run's driver outputs (a fresh run into the same folder)."""
    for name in (CHECKPOINT, TIMESERIES, TIMESERIES_H5, PVD, RUN_JSON, "summary.json"):
        p = out / name
        if p.exists():
            p.unlink()
    folder = out / FIELDS
    if folder.is_dir():
        for p in folder.glob("step_*.vti"):
            p.unlink()


def run_setup(setup: CoupledSetup, out_dir: Path, *, progress: bool = True, checkpoint_every: int = 10,
              checkpoint_seconds: float = 600.0, snapshots: int = 0, period_snapshots: int = 0,
              metadata: dict | None = None,
              columns: Sequence | None = None, on_chunk: Callable[[ChunkProgress], bool] | None = None) -> RunResult:
    """Run ``setup`` into ``out_dir`` (replacing a previous run's outputs there).

    ``checkpoint_every``: chunks between checkpoints (also one every ``checkpoint_seconds``
    of wall time, and always at the end); ``snapshots``: number of evenly spaced field
    snapshots (the last one at the end; 0 or 1: the end only); ``period_snapshots``: that many
    more over the last gait period (``setup.period``), the last at the end; ``metadata``: what the
    caller needs to rebuild the set-up (e.g. ``{"case": ..., "quick": ..., "params": ...}``),
    stored in ``run.json``; ``columns``: time-series providers (default :data:`COLUMNS`);
    ``on_chunk(ChunkProgress) -> True`` stops the run like Ctrl-C.

    Raises :class:`RunInterrupted` when stopped, :class:`~finray.errors.ModelError` when
    the run is inconsistent or blows up.
    """
    out = Path(out_dir)
    metadata = dict(metadata or {})
    clash = sorted(set(metadata) & set(_OWN_KEYS))
    if clash:
        raise ValueError(f"metadata keys {clash} are reserved for the run driver")
    if int(checkpoint_every) < 1:
        raise FinrayError(f"checkpoint_every must be at least 1 chunk, got {checkpoint_every}")
    if int(snapshots) < 0:
        raise FinrayError(f"snapshots must be 0 or more, got {snapshots}")
    if int(period_snapshots) < 0:
        raise FinrayError(f"period_snapshots must be 0 or more, got {period_snapshots}")
    if not (np.isfinite(float(checkpoint_seconds)) and float(checkpoint_seconds) > 0):
        raise FinrayError(f"checkpoint_seconds must be a positive number of seconds, got {checkpoint_seconds}")
    out.mkdir(parents=True, exist_ok=True)
    g = setup.grid
    meta = {**metadata, "finray_version": finray.__version__, "device": _device(), "name": setup.name,
            "dt": setup.dt, "n_steps": setup.n_steps, "chunk": setup.chunk, "t_start": float(np.asarray(setup.state.t)),
            "t_end": setup.t_end, "period": setup.period, "body_length": setup.body_length, "units": setup.units,
            "grid": {"shape": list(g.shape), "h": g.h, "origin": list(g.origin), "dtype": str(g.dtype),
                     "symmetry": [f if isinstance(f, str) else face_name(*f) for f in setup.symmetry]},
            "options": {"checkpoint_every": int(checkpoint_every), "checkpoint_seconds": float(checkpoint_seconds),
                        "snapshots": int(snapshots), "period_snapshots": int(period_snapshots)},
            "files": {"timeseries": TIMESERIES, "timeseries_h5": TIMESERIES_H5, "checkpoint": CHECKPOINT,
                      "fields": PVD}}
    with _exclusive(out):
        _clean(out)
        run = _Run(setup, out, meta, columns, progress, on_chunk)
        note = period_snapshot_note(setup.n_steps, setup.chunk, period_snapshots,
                                    setup.period / setup.dt if setup.period else None)
        if note and progress:
            sys.stderr.write(f"finray: note: {note}\n")
        return run.drive(initial_coupled_state(setup))


def _check_same_run(meta: dict, setup: CoupledSetup, out: Path, extend: bool = False) -> None:
    """The set-up must be the run's (``extend``: the same but for more steps)."""
    diffs = []
    if not math.isclose(float(meta["dt"]), setup.dt, rel_tol=1e-12):
        diffs.append(f"dt {meta['dt']!r} vs {setup.dt!r}")
    if extend and setup.n_steps < int(meta["n_steps"]):
        raise CheckpointError(f"{out} runs {meta['n_steps']} steps; a run is extended, not shortened "
                              f"(the longer set-up has {setup.n_steps})")
    if int(meta["n_steps"]) != setup.n_steps and not extend:
        diffs.append(f"n_steps {meta['n_steps']} vs {setup.n_steps}")
    if int(meta.get("chunk", setup.chunk)) != setup.chunk:
        diffs.append(f"chunk {meta['chunk']} vs {setup.chunk}")
    if list(meta["grid"]["shape"]) != list(setup.grid.shape):
        diffs.append(f"grid {meta['grid']['shape']} vs {list(setup.grid.shape)}")
    if diffs:
        raise CheckpointError(f"the set-up does not match the run in {out} (run.json vs set-up): " + "; ".join(diffs))


def resume_setup(setup: CoupledSetup, out_dir: Path, *, progress: bool = True, columns: Sequence | None = None,
                 on_chunk: Callable[[ChunkProgress], bool] | None = None, extend: dict | None = None) -> RunResult:
    """Continue the run in ``out_dir`` from its last checkpoint (the set-up rebuilt as it was).

    Rows of ``timeseries.csv`` (and ``timeseries.h5``) and snapshots written after the
    checkpoint are dropped first. Without a checkpoint the run starts again from the beginning.

    ``extend``: ``setup`` is the run's set-up made longer (more steps, the rest the same), and
    this dict's entries replace those of ``run.json`` (the case's parameters). A finished run
    goes on from its final checkpoint; since nothing in a step depends on the number of steps,
    the longer run's time series is the one a run of that length from the start writes.
    """
    out = Path(out_dir)
    meta = read_run(out)
    _check_same_run(meta, setup, out, extend=extend is not None)
    if extend is not None:
        history = list(meta.get("extended") or []) + [{"from_steps": int(meta["n_steps"]), "to_steps": setup.n_steps}]
        meta.update(extend, n_steps=setup.n_steps, t_end=setup.t_end, extended=history)
    opts = meta["options"]
    if not (out / CHECKPOINT).exists():
        if progress:
            print(f"finray: {out} has no checkpoint yet: starting from the beginning", file=sys.stderr)
        own = {k: v for k, v in meta.items() if k not in _OWN_KEYS}
        return run_setup(setup, out, progress=progress, checkpoint_every=opts["checkpoint_every"],
                         checkpoint_seconds=opts["checkpoint_seconds"], snapshots=opts["snapshots"],
                         period_snapshots=opts.get("period_snapshots", 0), metadata=own,
                         columns=columns, on_chunk=on_chunk)
    with _exclusive(out):
        cs, cmeta = load_checkpoint(out / CHECKPOINT, initial_coupled_state(setup))
        step = int(cmeta["step"])
        kept = [e for e in cmeta.get("snapshots", []) if e["kind"] != "stop"]
        run = _Run(setup, out, meta, columns, progress, on_chunk, step=step,
                   wall_before=float(cmeta["wall_time_s"]), snapshots=kept)
        run.t = float(cmeta["t"])
        run.follow_state = dict(cmeta.get("follow") or {})
        run.series.truncate(step)
        run.prune_fields()
        if progress:
            what = "resuming" if step < setup.n_steps else "already complete:"
            print(f"finray: {what} {out} at step {step}/{setup.n_steps} (t = {run.t:.6g})", file=sys.stderr)
        return run.drive(cs)
