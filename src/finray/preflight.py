"""A coupled run checked and sized before it is started (``finray run ... --dry-run``).

:func:`preflight` makes the host-side checks that :func:`finray.coupling.simulate_coupled`
makes before it compiles anything (:func:`finray.coupling.check_coupled_run`: the swimmer on
the grid, the time step against the viscous limit, the followed axes against the symmetry
planes) and describes the run: grid, bodies and how many cells each is thick, time stepping,
the windows the bodies are evaluated in. Nothing is written and nothing is run.

With ``estimate=True`` it also compiles one chunk of the run's coupled step (``lax.scan`` over
``min(chunk, 10)`` steps), runs it twice from the run's initial state and times the second
run (from a running state, as most of the run's chunks are): the seconds per step on this
machine, the compile time, the compiled chunk's buffer bytes (temporaries + arguments +
outputs) and the wall time the whole run would take at that rate: its start (checks, initial
state, compilation) plus its steps, without the outputs written between chunks (time series,
checkpoints, snapshots), which add a few per cent on most runs and more on small grids. On a
machine shared with other work the rate is a snapshot, not a promise.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from finray import coupling
from finray.fluid import flow
from finray.fluid.grid import face_name
from finray.fluid.validation import compiled_bytes
from finray.setup import CoupledSetup

__all__ = ["Preflight", "preflight", "describe"]


@dataclasses.dataclass(frozen=True)
class Preflight:
    """What :func:`preflight` found: sizes of the run and, with ``estimate``, its measured cost.

    ``thickness_cells``: each shaped body's smallest thickness in cells, where the shape gives it
    in closed form (None otherwise); ``window_cells``: the cells of all the bodies' windows
    together (they may overlap), against ``cells`` of the grid. The estimate fields are None
    without ``estimate``: ``compile_s`` (compiling one chunk), ``step_s`` (one coupled step),
    ``chunk_bytes`` (the compiled chunk's buffers), ``start_s`` (the checks, the initial state and
    the compilation: what a run does before its first step), ``run_s`` (``start_s`` +
    ``n_steps`` steps; the outputs written between chunks are not counted).
    """

    name: str
    dim: int
    shape: tuple
    h: float
    dtype: str
    boundaries: dict
    bodies: tuple
    thickness_cells: tuple
    dt: float
    n_steps: int
    chunk: int
    t_start: float
    t_end: float
    period: float | None
    dt_viscous: float
    window_size: tuple
    window_cells: int
    band: int
    follow: tuple | None
    symmetry: tuple
    device: str
    compile_s: float | None = None
    step_s: float | None = None
    timed_steps: int | None = None
    chunk_bytes: int | None = None
    start_s: float | None = None
    run_s: float | None = None

    @property
    def cells(self) -> int:
        return int(np.prod(self.shape))

    def as_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["cells"] = self.cells
        return out


def preflight(setup: CoupledSetup, estimate: bool = False, steps: int = 10) -> Preflight:
    """Check ``setup`` as a run would before it starts and describe it (see the module).

    Raises :class:`~finray.errors.ModelError` with the run's own message where the run would
    stop before its first step. ``estimate``: also compile and time ``min(chunk, steps)`` steps.
    """
    from finray.errors import FinrayError
    from finray.runner import initial_coupled_state

    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise FinrayError(f"preflight: steps is the number of steps to time, a whole number >= 1, got {steps!r}")
    s = setup
    g = s.grid
    t_begin = time.perf_counter()
    plan = coupling.check_coupled_run(s.model, s.shapes, g, s.flow, s.state, s.dt, s.config, follow=s.follow,
                                      follow_time=s.period, symmetry=s.symmetry)
    dt_visc = float(flow.viscous_dt(g, s.flow.nu))
    shaped = [j for j, sh in enumerate(s.shapes) if sh is not None]
    thick = []
    for j in shaped:
        th = coupling._min_thickness(s.shapes[j])
        thick.append(None if th is None else float(th) / g.h)
    bounds = {face_name(a, side): g.kind(a, side) for a in range(g.ndim) for side in (0, 1)}
    t0 = float(np.asarray(s.state.t))
    pf = Preflight(
        name=s.name, dim=g.ndim, shape=tuple(int(n) for n in g.shape), h=float(g.h), dtype=str(np.dtype(g.dtype)),
        boundaries=bounds, bodies=tuple(s.model.names[j] for j in shaped), thickness_cells=tuple(thick),
        dt=float(s.dt), n_steps=int(s.n_steps), chunk=int(s.chunk), t_start=t0, t_end=float(s.t_end),
        period=None if s.period is None else float(s.period), dt_viscous=dt_visc,
        window_size=tuple(int(n) for n in plan.size), window_cells=int(plan.count * np.prod(plan.size)),
        band=int(plan.band), follow=None if s.follow is None else tuple(bool(f) for f in s.follow),
        symmetry=tuple(str(x) if isinstance(x, str) else face_name(*x) for x in s.symmetry),
        device=str(jax.devices()[0]))
    if not estimate:
        return pf
    n = max(1, min(int(s.chunk), int(steps), int(s.n_steps)))  # a run of fewer steps times them all
    cs = initial_coupled_state(s)
    checks_s = time.perf_counter() - t_begin
    if cs.frame is None:
        cs = cs._replace(frame=jnp.zeros((g.ndim,)))
    ratios = coupling.density_ratios(s.model)
    t_c = time.perf_counter()
    compiled = coupling._run_chunk.lower(cs, s.dt, s.model, tuple(s.shapes), g, s.flow, n, s.config, ratios,
                                         plan).compile()
    compile_s = time.perf_counter() - t_c
    nbytes = compiled_bytes(compiled)
    warm = jax.block_until_ready(compiled(cs, s.dt, s.model, tuple(s.shapes), g, s.flow, ratios)[0])
    t_r = time.perf_counter()
    jax.block_until_ready(compiled(warm, s.dt, s.model, tuple(s.shapes), g, s.flow, ratios))
    step_s = (time.perf_counter() - t_r) / n
    return dataclasses.replace(pf, compile_s=compile_s, step_s=step_s, timed_steps=n,
                               chunk_bytes=None if nbytes is None else int(nbytes), start_s=checks_s + compile_s,
                               run_s=checks_s + compile_s + step_s * s.n_steps)


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    if seconds < 60:
        return f"{seconds:.1f} s"
    m, sec = divmod(int(round(seconds)), 60)
    hrs, m = divmod(m, 60)
    return f"{hrs} h {m:02d} min" if hrs else f"{m} min {sec:02d} s"


def _bytes(n: int) -> str:
    for unit, f in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= f:
            return f"{n / f:.1f} {unit}"
    return f"{n} B"


def describe(pf: Preflight) -> str:
    """The lines ``finray run --dry-run`` prints."""
    cells = pf.cells
    x = " x ".join(str(n) for n in pf.shape)
    lines = [f"grid        {x} cells ({cells:,}), h = {pf.h:.4g}, {pf.dtype}, {pf.dim}D"]
    faces = [f"{'xyz'[a]}: {pf.boundaries[face_name(a, 0)]} / {pf.boundaries[face_name(a, 1)]}" for a in range(pf.dim)]
    lines.append(f"boundaries  {'; '.join(faces)}"
                 + (f"; symmetry planes {', '.join(pf.symmetry)}" if pf.symmetry else "")
                 + (f"; frame follows the swimmer along {''.join('xyz'[a] for a, f in enumerate(pf.follow) if f)}"
                    if pf.follow and any(pf.follow) else ""))
    th = [(b, c) for b, c in zip(pf.bodies, pf.thickness_cells) if c is not None]
    thin = min(th, key=lambda bc: bc[1]) if th else None
    lines.append(f"bodies      {len(pf.bodies)} with a shape ({', '.join(pf.bodies)})"
                 + (f"; thinnest {thin[1]:.1f} cells ({thin[0]})" if thin else ""))
    span = pf.t_end - pf.t_start
    periods = span / pf.period if pf.period else 0.0
    per = (f" ({periods:g} period{'' if periods == 1 else 's'}, {pf.period / pf.dt:.0f} steps each)"
           if pf.period else "")
    lines.append(f"time        dt = {pf.dt:.4g} (viscous limit {pf.dt_viscous:.4g}), {pf.n_steps:,} steps to "
                 f"t = {pf.t_end:.6g}{per}, chunks of {pf.chunk}")
    w = " x ".join(str(n) for n in pf.window_size)
    lines.append(f"windows     {len(pf.bodies)} of {w} cells ({pf.window_cells / cells:.0%} of the grid's cells), "
                 f"interface band of {pf.band} cells each")
    if pf.step_s is not None:
        mem = (f"; compiled chunk {_bytes(pf.chunk_bytes)} ({pf.chunk_bytes / cells:.0f} B/cell)"
               if pf.chunk_bytes is not None else "")
        lines.append(f"estimate    {pf.step_s * 1e3:.3g} ms per step on {pf.device} ({pf.timed_steps} steps timed, "
                     f"compiled in {_clock(pf.compile_s)}){mem}; the run: about {_clock(pf.run_s)} "
                     f"({_clock(pf.start_s)} to start, outputs not counted)")
    return "\n".join(lines)
