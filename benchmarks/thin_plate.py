"""Through-flow of a thin penalised plate: how much a body a few cells thick leaks.

A flat plate of chord ``c`` and thickness ``k h`` (``k`` cells) is held fixed across a uniform
stream ``U`` (2D, Re = U c / nu = 100, c / h = 20, a 12 c x 8 c channel with slip walls, the plate
4 c behind the inflow), from rest to t = 8 c / U, float32. Its mask is the smoothed Heaviside of
the rounded box's signed distance, and the step penalises each stage and then projects
(``docs/fluid.md``, "One step"), so that the velocity the projection leaves inside the plate is
``u_s - grad(phi)``: with a pressure jump ``dp`` across a plate ``t`` thick, about
``dt dp / (rho t)`` per step. The benchmark prints the mean normal velocity on the x faces
nearest the plate's mid-plane (over the span, two cells in from each edge) as a fraction of
``U``, its ratio to ``U dt / t`` (a constant if the through-flow is that splitting error), and the
mean drag coefficient by surface stress and by momentum exchange (time mean over the last 40%).
An impermeable plate has no through-flow; the exact scheme with ``dt -> 0`` has none either.

``--sweep V1,V2,...`` compares instead Galilean twins: a plate of chord ``c``, 2 cells thick,
aligned with the stream (Re = 200, c/h = 20, a 12 c x 6 c channel periodic across, the plate
wrapping round it), moving sideways at ``V`` across the fixed grid, against the same plate fixed
on the grid in the oblique stream ``(U, -V)``. The two are the same flow; they differ only by the mask sweeping over the
grid, which resets the faces it newly covers to the plate's velocity each stage. It prints the
mean force coefficients along and across the stream on both routes (means over t = 4-8 c/U).

``--resolve V`` refines instead the fixed twin in the stream ``(U, -V)``: a plate of fixed
thickness ``--thickness`` (a fraction of its chord) with ``--chord-cells`` cells along its chord
(Re = 200). It prints the same coefficients at each resolution: how many cells a plate needs
along its chord before the force of a stream across it acts normal to it, as on a thin plate,
and not along the stream, as on the blunt blob a plate of a few cells is on the grid.

Run: ``python benchmarks/thin_plate.py [--cells 2,3,4,6] [--cfl 0.3,0.15]`` (about 15 s a run
on 2 CPU cores, with compilation); ``--sweep 0.1,0.4,2`` (90 s to 5 min a run); ``--resolve 3
[--chord-cells 8,16,32] [--thickness 0.25]`` (13 s, 40 s and 3 min).
"""

from __future__ import annotations

import argparse
import math
import os
import platform

import jax
import jax.numpy as jnp
import numpy as np

from finray.fluid import flow, immersed
from finray.fluid.grid import Grid, inflow


def box_sdf(dx, dy, half_x: float, half_y: float):
    """Signed distance of a box of half-sides ``half_x``, ``half_y`` at offsets ``dx``, ``dy`` from its centre."""
    qx, qy = jnp.abs(dx) - half_x, jnp.abs(dy) - half_y
    outside = jnp.sqrt(jnp.maximum(qx, 0.0) ** 2 + jnp.maximum(qy, 0.0) ** 2)
    return outside + jnp.minimum(jnp.maximum(qx, qy), 0.0)


def mean_coefficients(hist, q: float, after: float):
    """Time means after ``after`` of the force (x and y) by surface stress and by momentum exchange, over ``q``."""
    t = np.concatenate([np.asarray(k.t) for k in hist])
    fs = np.concatenate([np.asarray(k.forces.pressure + k.forces.viscous)[:, 0] for k in hist]) / q
    fm = np.concatenate([np.asarray(k.forces.penalty)[:, 0] for k in hist]) / q
    m = t > after
    return fs[m].mean(0), fm[m].mean(0)


def run(cells: float, cfl: float = 0.3, res: int = 20, offset: float = 0.0, t_end: float = 8.0,
        re: float = 100.0) -> dict:
    """One plate ``cells`` cells thick, its centre ``offset`` cells off a face along x."""
    c, h, U = 1.0, 1.0 / res, 1.0
    lx, ly = 12.0, 8.0
    g = Grid((int(lx * res), int(ly * res)), h, [(inflow((U, 0.0)), "outflow"), ("slip", "slip")],
             dtype=jnp.float32)
    centre = (4.0 + offset * h, 0.5 * ly)
    X, Y = g.cell_centers()
    chi = immersed.mask_from_sdf(box_sdf(X - centre[0], Y - centre[1], 0.5 * cells * h, 0.5 * c), h)
    bodies = immersed.make_bodies(g, [chi], [g.zeros_velocity()], [centre])
    st = flow.initial_state(g, (jnp.full(g.face_shape(0), U), jnp.zeros(g.face_shape(1))))
    st, hist = flow.simulate(st, g, flow.params(g, U * c / re), t_end=t_end, cfl=cfl, chunk=200,
                             bodies=bodies)
    Xf, Yf = g.face_centers(0)
    xf, yf = np.asarray(Xf[:, 0]), np.asarray(Yf[0, :])
    i = int(np.argmin(np.abs(xf - centre[0])))
    span = np.abs(yf - centre[1]) < 0.5 * c - 2 * h
    through = float(np.mean(np.asarray(st.u[0])[i, span])) / U
    t = np.concatenate([np.asarray(k.t) for k in hist])
    dt = float(np.median(np.diff(t)[t[1:] > 0.6 * t_end]))
    fs, fm = mean_coefficients(hist, 0.5 * U * U * c, 0.6 * t_end)
    return {"cells": cells, "cfl": cfl, "offset": offset, "through_flow": through, "dt": dt,
            "ratio": through / (U * dt / (cells * h)), "cd_surface": float(fs[0]), "cd_momentum": float(fm[0])}


def sweep_twin(V: float, moving: bool, cells: float = 2.0, res: int = 20, t_end: float = 8.0,
               re: float = 200.0):
    """Mean (C_x, C_y) by surface stress and by momentum exchange of a plate aligned with the
    stream, moving sideways at ``V`` (``moving``) or fixed in the stream ``(U, -V)``."""
    c, h, U = 1.0, 1.0 / res, 1.0
    vin = (U, 0.0) if moving else (U, -V)
    ly = 6.0
    g = Grid((int(12 * res), int(ly * res)), h, [(inflow(vin), "outflow"), ("periodic", "periodic")],
             dtype=jnp.float32)
    x0, y0 = 4.0, 0.5 * ly + 0.25 * h
    vs = V if moving else 0.0

    def bodies_fn(t):
        yc = y0 + vs * t
        X, Y = g.cell_centers()
        dy = jnp.mod(Y - yc + 0.5 * ly, ly) - 0.5 * ly  # periodic across the stream
        sdf = box_sdf(X - x0, dy, 0.5 * c, 0.5 * cells * h)
        vel = immersed.rigid_velocity(g, (x0, yc), (0.0, vs))
        centre = jnp.stack([jnp.asarray(x0, g.dtype), jnp.asarray(yc, g.dtype)])
        return immersed.Bodies(immersed.mask_from_sdf(sdf, h)[None], tuple(v[None] for v in vel), centre[None])

    st = flow.initial_state(g, (jnp.full(g.face_shape(0), U), jnp.full(g.face_shape(1), vin[1])))
    st, hist = flow.simulate(st, g, flow.params(g, U * c / re), t_end=t_end, cfl=0.3, chunk=200,
                             bodies_fn=bodies_fn)
    return mean_coefficients(hist, 0.5 * U * U * c, 0.5 * t_end)


def _hardware() -> str:
    """The line's end that names the software and the machine the figures come from."""
    return f"jax {jax.__version__}, {jax.devices()[0].device_kind}, {platform.machine()}, {os.cpu_count()} cores"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cells", default="2,3,4,6", help="plate thicknesses in cells")
    p.add_argument("--cfl", default="0.3,0.15", help="Courant numbers (dt from the CFL limit)")
    p.add_argument("--offsets", default="0,0.5", help="plate centre offsets from a face, in cells")
    p.add_argument("--sweep", default=None, help="sideways speeds V/U: the moving plate against its fixed twin")
    p.add_argument("--resolve", type=float, default=None, metavar="V",
                   help="refine the plate fixed in the stream (U, -V) (--chord-cells, --thickness)")
    p.add_argument("--chord-cells", default="8,16,32", help="with --resolve: cells along the chord")
    p.add_argument("--thickness", type=float, default=0.25, help="with --resolve: thickness / chord")
    a = p.parse_args(argv)
    if a.resolve is not None:
        try:
            resolutions = [int(x) for x in a.chord_cells.split(",")]
        except ValueError:
            p.error(f"--chord-cells expects comma-separated whole numbers, got {a.chord_cells!r}")
        if not (math.isfinite(a.resolve) and a.resolve >= 0):
            p.error(f"--resolve expects a sideways speed V/U >= 0, got {a.resolve}")
        if not all(n >= 4 for n in resolutions):
            p.error(f"--chord-cells must be at least 4, got {a.chord_cells}")
        if not 0 < a.thickness <= 1 or any(a.thickness * n < 1 for n in resolutions):
            p.error(f"--thickness must lie in (0, 1] and give at least one cell at each resolution, got {a.thickness}")
        print(f"plate of thickness {a.thickness:g} c fixed in the stream (U, -{a.resolve:g} U), Re 200; " + _hardware())
        print("c/h   cells thick  Cx surface  Cx momentum  Cy surface  Cy momentum")
        for n in resolutions:
            fs, fm = sweep_twin(a.resolve, False, cells=a.thickness * n, res=n)
            print(f"{n:4d}  {a.thickness * n:11g}  {fs[0]:10.4f}  {fm[0]:11.4f}  {fs[1]:10.4f}  {fm[1]:11.4f}",
                  flush=True)
        return
    try:
        cfls, cells, offsets = ([float(x) for x in getattr(a, k).split(",")] for k in ("cfl", "cells", "offsets"))
    except ValueError:
        p.error("--cells, --cfl and --offsets expect comma-separated numbers")
    if not all(0 < c <= 1 for c in cfls):
        p.error(f"--cfl must lie in (0, 1], got {a.cfl}")
    if not all(k >= 1 for k in cells):
        p.error(f"--cells must be at least 1 (a plate thinner than a cell is not on the grid), got {a.cells}")
    if a.sweep is not None:
        try:
            speeds = [float(x) for x in a.sweep.split(",")]
        except ValueError:
            p.error(f"--sweep expects comma-separated numbers, got {a.sweep!r}")
        if not all(math.isfinite(v) and v > 0 for v in speeds):
            p.error(f"--sweep speeds must be positive, got {a.sweep}")
        print(f"plate along a stream, moving sideways at V against its twin fixed in (U, -V); Re 200, c/h = 20; "
              + _hardware())
        print("V/U   plate     Cx surface  Cx momentum  Cy surface  Cy momentum")
        for v in speeds:
            for moving in (False, True):
                fs, fm = sweep_twin(v, moving)
                print(f"{v:4g}  {'moving' if moving else 'fixed ':6s}  {fs[0]:10.4f}  {fm[0]:11.4f}  {fs[1]:10.4f}  "
                      f"{fm[1]:11.4f}", flush=True)
        return
    print("thin plate across a stream, Re 100, c/h = 20; " + _hardware())
    print("cells  CFL   offset  through-flow/U  ratio to U dt/t  Cd surface  Cd momentum")
    for cfl in cfls:
        for k in cells:
            for off in offsets:
                r = run(k, cfl, offset=off)
                print(f"{k:5g}  {cfl:4g}  {off:6g}  {r['through_flow']:14.4f}  {r['ratio']:15.3f}  "
                      f"{r['cd_surface']:10.3f}  {r['cd_momentum']:11.3f}", flush=True)


if __name__ == "__main__":
    main()
