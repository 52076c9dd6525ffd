"""Gradients through the coupled solver: how far the three-link swimmer goes per period, and
how that distance changes with the phase lag between its hinges.

The paper's gait (eq. 16) is theta_1 = sin t, theta_2 = sin(t - phi) with phi = pi/2. This
script takes ``jax.value_and_grad`` of the reference body's x displacement after one period
with respect to phi, through the whole coupled run (masks, penalisation, the tree's momentum
projection, pressure projections, MBD), checks it against a central difference, times the
gradient against the forward run, prints the compiled memory of the gradient with and without
``remat`` (``jax.checkpoint`` per step), and takes a few steps of gradient ascent on phi.

Set-up: Eldredge's three links (aspect 10, gap 0.2a) at Re = 200, density ratio 1, in a
periodic 6a x 4a box at a/24 (the links 2.4 cells thick), dt = T/500, float64 (for the
finite-difference check), starting from rest.
Run: ``python benchmarks/coupled_gradient.py [--cells-per-a 24] [--periods 1] [--iterations 3]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from _derivatives import header  # noqa: E402
from finray import coupling, swimmers  # noqa: E402
from finray.bodies import geometry as geo  # noqa: E402
from finray.bodies import window as win  # noqa: E402
from finray.fluid import flow  # noqa: E402
from finray.fluid.grid import Grid  # noqa: E402
from finray.mbd import initial_state  # noqa: E402


def make_problem(cells_per_a: int, periods: float, steps_per_period: int = 500):
    """``displacement(phi, remat)``: x of B0 after ``periods`` periods, and the pieces it uses."""
    n = int(cells_per_a)
    grid = Grid((6 * n, 4 * n), 1.0 / n, [("periodic", "periodic")] * 2, origin=(-3.0, -2.0),
                dtype=jnp.float64)
    prm = flow.params(grid, nu=1.0 / 200.0)  # Re = theta_dot_max a^2 / nu = 200 (eq. 17)
    shapes = tuple(geo.Ellipse(1.0, 0.1) for _ in range(3))
    plan = win.plan_windows(grid, shapes)
    model0 = swimmers.three_link()
    n_steps = int(round(periods * steps_per_period))
    dt = 2 * math.pi / steps_per_period
    ratios = coupling.density_ratios(model0)

    def displacement(phi, remat=True):
        laws = list(model0.laws)
        laws[2] = dataclasses.replace(laws[2], phase=-phi)  # theta_2 = sin(t - phi)
        model = dataclasses.replace(model0, laws=tuple(laws))
        cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid), jnp.zeros(2))
        cs, _ = coupling.run_coupled(cs, dt, model, shapes, grid, prm, n_steps, density_ratio=ratios,
                                     windows=plan, remat=remat)
        return cs.mbd.position[0]

    return displacement, grid, n_steps


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return out, time.perf_counter() - t0


def _temp_mib(fn, *args) -> float:
    mem = jax.jit(fn).lower(*args).compile().memory_analysis()
    return float("nan") if mem is None else mem.temp_size_in_bytes / 2 ** 20


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cells-per-a", type=int, default=24)
    p.add_argument("--periods", type=float, default=1.0)
    p.add_argument("--iterations", type=int, default=3, help="gradient-ascent steps on phi (0: none)")
    p.add_argument("--step", type=float, default=0.3, help="largest change of phi per ascent step (rad)")
    args = p.parse_args(argv)

    displacement, grid, n_steps = make_problem(args.cells_per_a, args.periods)
    print(header())
    print(f"three-link, Re 200, periodic 6a x 4a box at a/{args.cells_per_a} ({grid.shape[0]} x {grid.shape[1]} "
          f"cells), {n_steps} steps of T/500, float64")

    phi0 = math.pi / 2
    forward = jax.jit(lambda f: displacement(f))
    grad = jax.jit(jax.value_and_grad(lambda f: displacement(f)))
    _timed(forward, phi0)  # compile
    x0, t_fwd = _timed(forward, phi0)
    _timed(grad, phi0)
    (x1, g), t_grad = _timed(grad, phi0)
    eps = 1e-3
    fd = (float(forward(phi0 + eps)) - float(forward(phi0 - eps))) / (2 * eps)
    print(f"X(T) at phi = pi/2: {float(x0):+.6f} a; dX/dphi reverse mode {float(g):+.6f} a/rad, "
          f"central difference (step {eps:g}) {fd:+.6f}: relative difference {abs(float(g) - fd) / abs(fd):.1e}")
    print(f"time: forward {t_fwd:.2f} s, value and gradient {t_grad:.2f} s ({t_grad / t_fwd:.2f}x the forward run; "
          f"remat recomputes each step once in the backward pass)")

    small, _, k = make_problem(args.cells_per_a, 50 / 500)
    with_remat = _temp_mib(jax.grad(lambda f: small(f, True)), phi0)
    without = _temp_mib(jax.grad(lambda f: small(f, False)), phi0)
    print(f"compiled temporary memory of the gradient over {k} steps: {with_remat:.1f} MiB with remat, "
          f"{without:.1f} MiB without ({grid.ncells} cells; without remat it grows with every step's "
          f"intermediates, with remat with the state per step)")

    phi = phi0
    for it in range(args.iterations):
        (x, g), t = _timed(grad, phi)
        dphi = float(np.clip(2.0 * float(g), -args.step, args.step))
        print(f"ascent {it}: phi = {phi:.4f} rad ({math.degrees(phi):.1f} deg), X(T) = {float(x):+.5f} a, "
              f"dX/dphi = {float(g):+.5f} a/rad ({t:.1f} s)")
        phi += dphi
    if args.iterations:
        print(f"ascent end: phi = {phi:.4f} rad, X(T) = {float(forward(phi)):+.5f} a")


if __name__ == "__main__":
    main()
