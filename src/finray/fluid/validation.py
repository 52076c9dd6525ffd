"""Validation flows of the fluid solver, as functions returning the numbers they are judged by.

Each function returns a dict with the ``summary.json`` keys of issue 3 where they apply
(``order_space``, ``order_time``, ``max_divergence``, ``cd_mean``, ``recirculation_length``,
``ns_per_cell_step``) plus the raw data, so a CLI case can wrap it in one line.  ``quick=True``
gives the coarse CI resolution; the default is the resolution used in ``benchmarks/``.

Reference data (sources):
* Taylor & Green (1937): u = (sin x cos y, -cos x sin y) e^{-2 nu t} in a 2 pi periodic box.
* Arnold-Beltrami-Childress flow, u = (sin z + cos y, sin x + cos z, sin y + cos x) e^{-nu t}.
* Ghia, Ghia & Shin (1982), J. Comput. Phys. 48, 387, Tables I-II: cavity centreline velocities.
* Cylinder at Re = 40: Cd 1.50-1.58, L_r 2.10-2.35 D (Dennis & Chang 1970; Fornberg 1980;
  Wu & Shu 2009: 1.565, 2.31 D).
"""

from __future__ import annotations

import time
from functools import partial
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from finray.fluid import diagnostics, flow, immersed, poisson
from finray.fluid.control_surface import control_surface_forces
from finray.fluid.grid import FluidError, Grid, inflow, noslip

TWO_PI = 2 * np.pi

GHIA = {
    "y": [1.0, 0.9766, 0.9688, 0.9609, 0.9531, 0.8516, 0.7344, 0.6172, 0.5, 0.4531, 0.2813, 0.1719,
          0.1016, 0.0703, 0.0625, 0.0547, 0.0],
    "x": [1.0, 0.9688, 0.9609, 0.9531, 0.9453, 0.9063, 0.8594, 0.8047, 0.5, 0.2344, 0.2266, 0.1563,
          0.0938, 0.0781, 0.0703, 0.0625, 0.0],
    100: {"u": [1.0, 0.84123, 0.78871, 0.73722, 0.68717, 0.23151, 0.00332, -0.13641, -0.20581,
                -0.2109, -0.15662, -0.1015, -0.06434, -0.04775, -0.04192, -0.03717, 0.0],
          "v": [0.0, -0.05906, -0.07391, -0.08864, -0.10313, -0.16914, -0.22445, -0.24533, 0.05454,
                0.17527, 0.17507, 0.16077, 0.12317, 0.1089, 0.10091, 0.09233, 0.0]},
    1000: {"u": [1.0, 0.65928, 0.57492, 0.51117, 0.46604, 0.33304, 0.18719, 0.05702, -0.0608,
                 -0.10648, -0.27805, -0.38289, -0.2973, -0.2222, -0.20196, -0.18109, 0.0],
           "v": [0.0, -0.21388, -0.27669, -0.33714, -0.39188, -0.5155, -0.42665, -0.31966, 0.02526,
                 0.32235, 0.33075, 0.37095, 0.32627, 0.30353, 0.29012, 0.27485, 0.0]},
}


def _orders(errs):
    return [float(np.log2(errs[i] / errs[i + 1])) for i in range(len(errs) - 1)]


def _max_err(u, v):
    return max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(u, v))


def taylor_green_2d(quick: bool = False, nu: float = 0.05, dtype=jnp.float64):
    """Space order (limited QUICK + RK2 vs the exact decay) and time order (vs the exact decay of
    the discrete mode, central scheme, where the spatial error is zero; see tests/fluid)."""
    ns = (16, 32, 64) if quick else (32, 64, 128, 256)
    errs, divs = [], []
    T = 1.0
    for n in ns:
        g = Grid((n, n), TWO_PI / n, [("periodic", "periodic")] * 2, dtype=dtype)
        u0 = g.velocity_from_function(lambda x, y: (np.sin(x) * np.cos(y), -np.cos(x) * np.sin(y)))
        dt = T / max(200, int(np.ceil(T / (0.8 * flow.FOURIER * g.h ** 2 / (2 * nu)))))
        st, info = flow.run_chunk(flow.initial_state(g, u0), dt, g, flow.params(g, nu), int(round(T / dt)))
        errs.append(_max_err(st.u, tuple(c * np.exp(-2 * nu * T) for c in u0)))
        divs.append(float(jnp.max(info.max_div)))
    n, nu_t, Tt = 16, 1.0, 0.32
    h = TWO_PI / n
    kh2 = (2 / h * np.sin(h / 2)) ** 2
    g = Grid((n, n), h, [("periodic", "periodic")] * 2, dtype=dtype)
    u0 = g.velocity_from_function(lambda x, y: (np.sin(x) * np.cos(y), -np.cos(x) * np.sin(y)))
    terr = []
    dts = (0.04, 0.02, 0.01)
    for dt in dts:
        st, _ = flow.run_chunk(flow.initial_state(g, u0), dt, g, flow.params(g, nu_t), int(round(Tt / dt)),
                               None, flow.StepConfig(advection="central"))
        terr.append(_max_err(st.u, tuple(c * np.exp(-2 * nu_t * kh2 * Tt) for c in u0)))
    return {"order_space": min(_orders(errs)), "order_time": min(_orders(terr)),
            "max_divergence": max(divs), "grids": list(ns), "errors_space": errs, "errors_time": terr,
            "time_steps": list(dts)}


def beltrami_3d(quick: bool = False, nu: float = 0.1, dtype=jnp.float64):
    """3D space order on the ABC (Beltrami) flow, an exact decaying Navier-Stokes solution."""
    ns = (12, 24) if quick else (16, 32, 64)
    errs, divs = [], []
    for n in ns:
        g = Grid((n,) * 3, TWO_PI / n, [("periodic", "periodic")] * 3, dtype=dtype)
        u0 = g.velocity_from_function(
            lambda x, y, z: (np.sin(z) + np.cos(y), np.sin(x) + np.cos(z), np.sin(y) + np.cos(x)))
        st, info = flow.run_chunk(flow.initial_state(g, u0), 0.01, g, flow.params(g, nu), 50)
        errs.append(_max_err(st.u, tuple(c * np.exp(-nu * 0.5) for c in u0)))
        divs.append(float(jnp.max(info.max_div)))
    return {"order_space": min(_orders(errs)), "max_divergence": max(divs), "grids": list(ns),
            "errors_space": errs}


def cavity(re: float = 100.0, quick: bool = False, n: int | None = None, t_end: float | None = None,
           dtype=jnp.float32, progress=None, series: bool = False, start: Restart | None = None,
           on_chunk: Callable | None = None, chunk: int = 400):
    """Lid-driven cavity; centreline profiles against Ghia et al. (1982) at Re = 100 or 1000.

    ``start``, ``on_chunk``: resume from and report a :class:`Restart` (as the other flows).

    ``progress(t, t_end, steps)`` is called after each chunk; ``series``: also return the two
    centreline profiles and Ghia et al.'s points (``"series"``: ``y, u`` on x = 1/2 and ``x, v`` on
    y = 1/2, walls included)."""
    n = n or (32 if quick else 128)
    t_end = t_end or (20.0 if re <= 100 else 60.0)
    g = Grid((n, n), 1.0 / n, [("noslip", "noslip"), ("noslip", noslip((1.0, 0.0)))], dtype=dtype)
    st, hist, wall, run = _simulate(flow.initial_state(g), g, flow.params(g, 1.0 / re), t_end, progress, start,
                                    on_chunk, cfl=0.5, chunk=chunk)
    steps = _steps(hist)
    u = np.asarray(st.u[0])[n // 2, :]
    v = np.asarray(st.u[1])[:, n // 2]
    y = np.concatenate([[0.0], g.coords(1), [1.0]])
    x = np.concatenate([[0.0], g.coords(0), [1.0]])
    u_line, v_line = np.concatenate([[0.0], u, [1.0]]), np.concatenate([[0.0], v, [0.0]])
    du = np.interp(GHIA["y"], y, u_line) - GHIA[int(re)]["u"]
    dv = np.interp(GHIA["x"], x, v_line) - GHIA[int(re)]["v"]
    out = {"max_dev_u": float(np.max(np.abs(du))), "max_dev_v": float(np.max(np.abs(dv))),
           "max_divergence": max(float(np.max(i.max_div)) for i in hist), "n": n, "steps": steps,
           "ns_per_cell_step": wall / max(run, 1) / g.ncells * 1e9}
    if series:
        out["series"] = {"y": y, "u": u_line, "x": x, "v": v_line, "ghia_y": np.asarray(GHIA["y"]),
                         "ghia_u": np.asarray(GHIA[int(re)]["u"]), "ghia_x": np.asarray(GHIA["x"]),
                         "ghia_v": np.asarray(GHIA[int(re)]["v"])}
    return out


def cylinder_re40(quick: bool = False, res: int | None = None, lx: float = 16.0, ly: float = 12.0,
                  t_end: float = 30.0, dtype=jnp.float32, progress=None, series: bool = False,
                  band_time: float | None = None, pressure_guess: bool = False, start: Restart | None = None,
                  on_chunk: Callable | None = None, chunk: int = 200, lift_origin: str = "band"):
    """Fixed cylinder D = 1, uniform inflow U = 1 at Re = 40; steady drag and recirculation length.

    Inflow on x-, convective outflow on x+, slip walls on y+- (blockage D/ly); cylinder at
    (0.3 lx, ly/2).  Returns the surface-stress drag split in pressure and viscous parts, the
    momentum-exchange drag, lift and L_r / D.  ``progress(t, t_end, steps)`` is called after each
    chunk; ``series``: also the drag coefficients of every step (:func:`_force_series`) and the final
    flow (``"field"``, :func:`final_field`). ``cd_control_surface``: the final flow's drag through
    the parallel surface 2 cells outside the body (:mod:`finray.fluid.control_surface`; a steady flow).
    ``band_time``, ``pressure_guess``: the penalisation options of ``flow.StepConfig`` that make
    this steady flow independent of ``dt`` (docs/fluid.md). ``on_chunk(Restart, ChunkOutputs)`` is called after
    each chunk; ``start``, a :class:`Restart` of the same set-up, resumes the run from it.
    ``lift_origin``: where the surface stress's lift distances start (``flow.StepConfig``).
    """
    res = res or (10 if quick else 20)
    D, h = 1.0, 1.0 / res
    g = Grid((int(lx * res), int(ly * res)), h, [(inflow((1.0, 0.0)), "outflow"), ("slip", "slip")],
             dtype=dtype)
    xc = (0.3 * lx, 0.5 * ly)
    X, Y = g.cell_centers()
    chi = immersed.mask_from_sdf(jnp.sqrt((X - xc[0]) ** 2 + (Y - xc[1]) ** 2) - D / 2, h)
    b = immersed.make_bodies(g, [chi], [g.zeros_velocity()], [xc])
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
    config = flow.StepConfig(band_time=band_time, pressure_guess=pressure_guess, lift_origin=lift_origin)
    series_of = partial(_drag_series, scale=0.5 * D)
    st, hist, wall, run = _simulate(st, g, flow.params(g, 1.0 / 40.0), t_end, progress, start, on_chunk,
                                    series_of, partial(final_field, g=g, chi=chi), cfl=0.3, chunk=chunk, bodies=b,
                                    config=config)
    steps = _steps(hist)
    F = hist[-1].forces
    k = min(50, F.pressure.shape[0])
    cd = {name: 2.0 * float(np.mean(np.asarray(getattr(F, name))[-k:, 0, 0]))
          for name in ("pressure", "viscous", "penalty")}
    cl = 2.0 * float(np.mean(np.asarray(F.pressure + F.viscous)[-k:, 0, 1]))
    u = np.asarray(st.u[0])
    j = int(round(xc[1] / h))
    uc = 0.5 * (u[:, j - 1] + u[:, j])
    xf = g.coords(0, staggered=True)
    i0 = np.searchsorted(xf, xc[0] + D / 2)
    i = i0 + int(np.argmax(uc[i0:] > 0))
    xr = xf[i - 1] - uc[i - 1] * (xf[i] - xf[i - 1]) / (uc[i] - uc[i - 1])
    # the final flow's load through the parallel surface 2 cells out (stress and momentum flux)
    f_cs, _, _ = control_surface_forces(st.u, st.p, jnp.sqrt((X - xc[0]) ** 2 + (Y - xc[1]) ** 2) - D / 2, xc, g,
                                        1.0 / 40.0, delta=2.0)
    out = {"cd_mean": cd["pressure"] + cd["viscous"], "cd_pressure": cd["pressure"],
           "cd_viscous": cd["viscous"], "cd_momentum_exchange": cd["penalty"],
           "cd_control_surface": 2.0 * float(f_cs[0]) / D, "cl_mean": cl,
           "recirculation_length": float((xr - xc[0] - D / 2) / D), "res": res, **_penalisation(config),
           "lift_origin": lift_origin,
           "steps": steps,
           "max_divergence": max(float(np.max(i.max_div)) for i in hist),
           "ns_per_cell_step": wall / max(run, 1) / g.ncells * 1e9}
    if series:
        out["series"] = series_of(hist)
        out["field"] = final_field(st, g, chi)
    return out


def best_time(fn, repeats: int) -> float:
    """The shortest of ``repeats`` wall times of ``fn()`` (seconds, until its result is ready)."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def _cost_grid(shape, bcs, dtype) -> Grid:
    """The unit box of ``shape`` cells; by default a lid-driven cavity (walls, the lid moving)."""
    d = len(shape)
    if bcs is None:
        bcs = [("noslip", "noslip")] * (d - 1) + [("noslip", noslip((1.0,) + (0.0,) * (d - 1)))]
    return Grid(shape, 1.0 / shape[0], bcs, dtype=dtype)


def compiled_bytes(compiled):
    """Buffer bytes of a compiled program: temporaries + arguments + outputs, less the aliased
    ones, or ``None`` where the backend gives no memory analysis."""
    mem = compiled.memory_analysis()
    if mem is None:
        return None
    return (mem.temp_size_in_bytes + mem.argument_size_in_bytes + mem.output_size_in_bytes
            - getattr(mem, "alias_size_in_bytes", 0))


def step_cost(shape, bcs=None, dtype=jnp.float32, n_steps: int = 20, repeats: int = 3,
              config: flow.StepConfig = flow.StepConfig()):
    """Nanoseconds per cell per step (RK2: two stages, each with an exact projection; in float32
    by default warm-started from the previous pressure, ``flow.stage_projection``) and compiled
    bytes per cell."""
    g = _cost_grid(shape, bcs, dtype)
    key = jax.random.PRNGKey(0)
    u = tuple(0.1 * jax.random.normal(jax.random.fold_in(key, a), g.face_shape(a), dtype) for a in range(g.ndim))
    st = flow.initial_state(g, u)
    prm = flow.params(g, 1e-3)
    dt = 0.2 * g.h
    compiled = flow.run_chunk.lower(st, dt, g, prm, n_steps, None, config).compile()
    nbytes = compiled_bytes(compiled)
    st = compiled(st, dt, g, prm, None)[0]  # timed from a running state: warm starts have a pressure
    jax.block_until_ready(st)
    best = best_time(lambda: compiled(st, dt, g, prm, None), repeats)
    return {"shape": list(shape), "cells": g.ncells, "refine": config.refine,
            "ns_per_cell_step": best / n_steps / g.ncells * 1e9,
            "bytes_per_cell": None if nbytes is None else nbytes / g.ncells,
            "device": str(jax.devices()[0])}


def solve_cost(shape, bcs=None, dtype=jnp.float32, repeats: int = 5):
    """Nanoseconds per cell of one exact pressure solve (``poisson.solve_poisson``: the spectral
    transforms and the division by the eigenvalues) on the grid of :func:`step_cost`, best of
    ``repeats``. A step with ``k`` projections costs at least ``k`` of these: the floor the
    transforms set under ``ns_per_cell_step``."""
    g = _cost_grid(shape, bcs, dtype)
    f = jax.random.normal(jax.random.PRNGKey(1), g.shape, dtype)
    solve = jax.jit(lambda f: poisson.solve_poisson(f, g)).lower(f).compile()
    jax.block_until_ready(solve(f))
    best = best_time(lambda: solve(f), repeats)
    return {"shape": list(shape), "cells": g.ncells, "ns_per_cell_solve": best / g.ncells * 1e9,
            "device": str(jax.devices()[0])}


def _disk_or_ball(g: Grid, center, radius, shift: float = 0.0):
    xs = g.cell_centers()
    r2 = sum((x - c) ** 2 for x, c in zip(xs, center))
    return immersed.mask_from_sdf(jnp.sqrt(r2) - radius, g.h, shift=shift)


class Restart(NamedTuple):
    """Where a validation run stands after a chunk: the flow, the per-chunk records so far and
    the host time (float64). Given back as ``start``, the run goes on from there as it would
    have without the interruption (``flow.simulate``'s ``history`` and ``t_start``)."""

    state: flow.FlowState
    history: list
    t: float


class ChunkOutputs(NamedTuple):
    """What ``on_chunk`` can write after a chunk, computed only when called: ``series()`` the
    run's per-step table so far, ``field()`` the flow now (:func:`final_field`); each None where
    the flow has none."""

    series: Callable | None
    field: Callable | None


def _simulate(st, g: Grid, prm, t_end: float, progress, start: Restart | None, on_chunk: Callable | None,
              series_of: Callable | None = None, field_of: Callable | None = None, **kw):
    """``flow.simulate`` to ``t_end`` from ``st`` or from ``start``, with the progress callback;
    ``on_chunk(Restart, ChunkOutputs)`` after each chunk, the outputs from ``series_of(history)``
    and ``field_of(state)``. Returns ``(state, history, wall, steps)``: the wall time and the
    number of steps of this call (not of the chunks it resumed from)."""
    prior = [] if start is None else list(start.history)
    extra = {} if start is None else {"history": prior, "t_start": start.t}

    def hook(state, hist, t):
        hist = list(hist)
        on_chunk(Restart(state, hist, t), ChunkOutputs(None if series_of is None else (lambda: series_of(hist)),
                                                       None if field_of is None else (lambda: field_of(state))))

    t0 = time.perf_counter()
    st, hist = flow.simulate(st if start is None else start.state, g, prm, t_end=t_end,
                             callback=_chunk_progress(progress, t_end, _steps(prior)),
                             on_chunk=None if on_chunk is None else hook, **extra, **kw)
    return st, hist, time.perf_counter() - t0, _steps(hist) - _steps(prior)


def _steps(hist) -> int:
    return sum(len(i.t) for i in hist)


def _chunk_progress(progress, t_end, steps: int = 0):
    """A ``flow.simulate`` callback that calls ``progress(t, t_end, steps)`` after each chunk
    (nothing when ``progress`` is None); ``steps``: those run before (a resumed run)."""
    steps_done = [steps]

    def callback(state, info):
        steps_done[0] += len(info.t)
        if progress is not None:
            progress(float(state.t), t_end, steps_done[0])

    return callback


def _penalisation(config: flow.StepConfig) -> dict:
    """How the bodies were penalised, for a run's headline: ``"stage"`` (each stage imposes the
    solid fraction) or ``"timed"`` (a fixed ``band_time`` and/or the pressure guess)."""
    if not config.prescribed_only:
        return {"penalisation": "stage"}
    return {"penalisation": "timed", "band_time": config.band_time, "pressure_guess": config.pressure_guess}


def _force_series(hist, scale: float) -> dict:
    """Time series of a body's force coefficients from ``flow.simulate``'s per-chunk records:
    ``F / scale`` (``scale`` = 1/2 rho U^2 times the frontal length or area) of the surface
    stress along x (drag, and its viscous part) and y (lift), and of the momentum exchange."""
    t = np.concatenate([np.asarray(i.t) for i in hist])

    def part(fn, axis):
        return np.concatenate([np.asarray(fn(i.forces))[:, 0, axis] for i in hist]) / scale

    return {"t": t, "cd": part(lambda f: f.pressure + f.viscous, 0), "cd_viscous": part(lambda f: f.viscous, 0),
            "cl": part(lambda f: f.pressure + f.viscous, 1), "cd_momentum_exchange": part(lambda f: f.penalty, 0),
            "cl_momentum_exchange": part(lambda f: f.penalty, 1)}


def final_field(st: flow.FlowState, g: Grid, chi) -> dict:
    """The flow at the end of a run as cell arrays (for a VTK snapshot and a vorticity picture):
    ``velocity`` (cell averages; three components in 2D too, the third zero), ``pressure``,
    ``vorticity`` (one component in 2D, three in 3D), ``q_criterion`` and ``solid`` (the body
    mask), with the grid's ``origin``, ``spacing``, ``shape`` and the time."""
    velocity, w, q = diagnostics.snapshot_fields(st.u, g)
    arrays = {"velocity": velocity, "pressure": st.p, "vorticity": w, "q_criterion": q, "solid": chi}
    return {"origin": g.origin, "spacing": g.h, "shape": g.shape, "time": float(st.t),
            "arrays": {k: np.asarray(v) for k, v in arrays.items()}}


def _drag_series(hist, scale: float) -> dict:
    """The drag columns of :func:`_force_series` (a steady, symmetric flow: no lift to show)."""
    f = _force_series(hist, scale)
    return {k: f[k] for k in ("t", "cd", "cd_viscous", "cd_momentum_exchange")}


def cylinder_re100(quick: bool = False, res: int | None = None, lx: float = 28.0, ly: float = 16.0,
                   t_end: float | None = None, dtype=jnp.float32, mask_shift: float = 0.0,
                   upstream: float = 12.0, advection: str = "central", cfl: float = 0.3, progress=None,
                   series: bool = False, band_time: float | None = None, pressure_guess: bool = False,
                   start: Restart | None = None, on_chunk: Callable | None = None, chunk: int = 400,
                   lift_origin: str = "band"):
    """Vortex shedding behind a fixed cylinder at Re = 100: Strouhal number, mean drag, lift amplitude.

    References (cases.md): mean Cd 1.33-1.40, lift amplitude 0.30-0.35, St 0.164-0.169 (Wu & Shu
    2009: 1.364, +-0.344; Williamson 1988 fit St = -3.3265/Re + 0.1816 + 1.6e-4 Re = 0.165).
    The domain is ``lx x ly`` diameters, the cylinder ``upstream`` diameters behind the inflow
    and on the midline, slip walls on y+-.  Shedding is triggered by a small transverse velocity
    bump behind the cylinder at t = 0.  Statistics over the last third of the run.
    ``mask_shift``: the mask's transition moved inward by that many cells (docs/coupling.md,
    "Mask shift"); ``advection``: the convection scheme (``flow.StepConfig``).  The defaults,
    12 D of fluid ahead of the cylinder and central differences, are the validation set-up of
    docs/fluid.md ("Cylinder at Re 100: domain and convection scheme"): with the inflow 8 D
    ahead the lift is 5% higher, and the limited QUICK, the solver's default for under-resolved
    flows, thickens the boundary layer at these grids (viscous drag 0.30 against 0.36 at D/16).
    ``progress(t, t_end, steps)`` is called after each chunk; ``series``: also the force
    coefficients of every step (:func:`_force_series`) and the final flow (``"field"``,
    :func:`final_field`). ``band_time``, ``pressure_guess``: the
    penalisation options of ``flow.StepConfig`` that make a steady flow independent of ``dt``.
    ``on_chunk(Restart, ChunkOutputs)`` is called after each chunk; ``start``, a :class:`Restart` of the same
    set-up, resumes the run from it. ``lift_origin``: where the surface stress's lift distances
    start (``flow.StepConfig``; ``"surface"`` measures them from the mask's 1/2 level, which
    ``mask_shift`` moves inward).
    """
    res = res or (8 if quick else 20)
    t_end = t_end or (60.0 if quick else 150.0)
    if not 1.0 <= upstream <= lx - 2.0:
        raise FluidError(f"upstream must be between 1 and lx - 2 = {lx - 2.0:g} diameters, got {upstream:g}")
    D, h = 1.0, 1.0 / res
    g = Grid((int(lx * res), int(ly * res)), h, [(inflow((1.0, 0.0)), "outflow"), ("slip", "slip")],
             dtype=dtype)
    xc = (upstream, 0.5 * ly)
    b = immersed.make_bodies(g, [_disk_or_ball(g, xc, D / 2, mask_shift)], [g.zeros_velocity()], [xc])
    X, Y = g.face_centers(1)
    bump = 0.2 * jnp.exp(-((X - xc[0] - 1.5) ** 2 + (Y - xc[1]) ** 2))
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), bump))
    config = flow.StepConfig(advection=advection, band_time=band_time, pressure_guess=pressure_guess,
                             lift_origin=lift_origin)
    st, hist, wall, run = _simulate(st, g, flow.params(g, 1.0 / 100.0), t_end, progress, start, on_chunk,
                                    partial(_force_series, scale=0.5 * D), partial(final_field, g=g, chi=b.chi[0]),
                                    cfl=cfl, chunk=chunk, bodies=b, config=config)
    f = _force_series(hist, 0.5 * D)
    t, fy, fpen_y = f["t"], f["cl"], f["cl_momentum_exchange"]
    m = t > t_end * 2.0 / 3.0
    cl = fy[m] - fy[m].mean()
    cl_x = fpen_y[m] - fpen_y[m].mean()
    up = np.where((cl[:-1] < 0) & (cl[1:] >= 0))[0]
    tz = t[m][up] - cl[up] * (t[m][up + 1] - t[m][up]) / (cl[up + 1] - cl[up])
    st_num = float(D / np.mean(np.diff(tz))) if len(tz) > 2 else float("nan")
    steps = len(t)
    out = {"cd_mean": float(f["cd"][m].mean()), "cd_viscous": float(f["cd_viscous"][m].mean()),
           "cd_momentum_exchange": float(f["cd_momentum_exchange"][m].mean()),
           "cl_amplitude": float(0.5 * (cl.max() - cl.min())),
           "cl_amplitude_momentum_exchange": float(0.5 * (cl_x.max() - cl_x.min())),
           "strouhal": st_num, "res": res, "domain": [lx, ly], "upstream": upstream,
           "advection": advection, **_penalisation(config), "lift_origin": lift_origin, "steps": steps,
           "max_divergence": max(float(np.max(i.max_div)) for i in hist),
           "ns_per_cell_step": wall / max(run, 1) / g.ncells * 1e9}
    if series:
        out["series"] = f
        out["field"] = final_field(st, g, b.chi[0])
    return out


def sphere_re100(quick: bool = False, res: int | None = None, lx: float = 10.0, lyz: float = 6.0,
                 t_end: float | None = None, dtype=jnp.float32, quarter: bool = False, progress=None,
                 upstream: float = 3.0, advection: str = "central", series: bool = False,
                 band_time: float | None = None, pressure_guess: bool = False, start: Restart | None = None,
                 on_chunk: Callable | None = None, chunk: int = 200, lift_origin: str = "band"):
    """Fixed sphere at Re = 100 (steady axisymmetric wake): drag against the correlation of Clift,
    Grace & Weber (1978), Cd = 24/Re (1 + 0.1935 Re^0.6305) = 1.087 for 20 <= Re <= 260.

    The domain is ``lx x lyz x lyz`` diameters, the inflow ``upstream`` diameters ahead of the
    centre, slip side walls.
    ``quarter=True`` computes only the quarter ``y, z >= 0`` of it: the sphere's centre lies on
    the slip faces ``y-`` and ``z-``, which are mirror planes of the discrete flow
    (``immersed.symmetry_faces``), so the flow is the full domain's wherever the full domain's
    centre lies on a cell face (``res * lyz`` even), at a quarter of the cost; the drag is four
    times the quarter's x force.  This holds at Re = 100, whose wake is steady and axisymmetric
    (up to Re of about 210; Johnson & Patel 1999); an unsteady wake would break the symmetry.
    ``advection``: the convection scheme (``flow.StepConfig``); central differences by default,
    as for :func:`cylinder_re100`: with the limited QUICK the drag at D/20 is 1.064 instead of
    1.100, most of the difference in the viscous part (docs/fluid.md, "Sphere: grid and domain").
    ``progress(t, t_end, steps)`` is called after each chunk; ``series``: also the force
    coefficients of every step (:func:`_force_series`, on the whole sphere's frontal area) and
    the final flow of the computed box (``"field"``, :func:`final_field`).
    ``band_time``, ``pressure_guess``: the penalisation options of ``flow.StepConfig``;
    ``start``, ``on_chunk``: resume from and report a :class:`Restart` (:func:`cylinder_re100`);
    ``lift_origin``: where the surface stress's lift distances start (``flow.StepConfig``).
    """
    res = res or (6 if quick else 10)
    t_end = t_end or (15.0 if quick else 25.0)
    D, h = 1.0, 1.0 / res
    width = 0.5 * lyz if quarter else lyz  # of the computed box, in y and z
    n = tuple(int(round(length * res)) for length in (lx, width, width))
    xc = (upstream, width - 0.5 * lyz, width - 0.5 * lyz)  # a quarter's: on its cut faces y- and z-
    symmetry, copies = (("y-", "z-"), 4) if quarter else ((), 1)
    g = Grid(n, h, [(inflow((1.0, 0.0, 0.0)), "outflow"), ("slip", "slip"), ("slip", "slip")], dtype=dtype)
    b = immersed.make_bodies(g, [_disk_or_ball(g, xc, D / 2)], [g.zeros_velocity()], [xc])
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1)),
                                jnp.zeros(g.face_shape(2))))
    config = flow.StepConfig(advection=advection, band_time=band_time, pressure_guess=pressure_guess,
                             lift_origin=lift_origin)
    area = np.pi * D ** 2 / 4 / copies
    series_of = partial(_drag_series, scale=0.5 * area)  # cd only: a quarter's y force is not a lift
    st, hist, wall, run = _simulate(st, g, flow.params(g, 1.0 / 100.0), t_end, progress, start, on_chunk,
                                    series_of, partial(final_field, g=g, chi=b.chi[0]), cfl=0.3, chunk=chunk,
                                    bodies=b, symmetry=symmetry, config=config)
    steps = _steps(hist)
    F = hist[-1].forces
    k = min(50, F.pressure.shape[0])
    cd = float(np.mean(np.asarray(F.pressure + F.viscous)[-k:, 0, 0])) / (0.5 * area)
    cdp = float(np.mean(np.asarray(F.pressure)[-k:, 0, 0])) / (0.5 * area)
    cdx = float(np.mean(np.asarray(F.penalty)[-k:, 0, 0])) / (0.5 * area)
    ref = 24.0 / 100.0 * (1 + 0.1935 * 100.0 ** 0.6305)
    # the surface-stress drag at the end of each chunk, to show how far it has settled
    history = [[float(np.asarray(i.t)[-1]),
                float(np.asarray(i.forces.pressure + i.forces.viscous)[-1, 0, 0]) / (0.5 * area)] for i in hist]
    out = {"cd_mean": cd, "cd_by_time": history, "cd_pressure": cdp, "cd_viscous": cd - cdp,
           "cd_momentum_exchange": cdx, "cd_clift_grace_weber": ref, "res": res, "domain": [lx, lyz, lyz],
           "upstream": upstream, "quarter": quarter, "advection": advection, **_penalisation(config),
           "lift_origin": lift_origin,
           "cells": g.ncells, "steps": steps, "max_divergence": max(float(np.max(i.max_div)) for i in hist),
           "ns_per_cell_step": wall / max(run, 1) / g.ncells * 1e9}
    if series:
        out["series"] = series_of(hist)
        out["field"] = final_field(st, g, b.chi[0])
    return out
