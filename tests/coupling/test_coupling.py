"""Coupled fluid-tree step: rest stays rest, momentum conservation, stability at density ratio 1."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from finray import coupling, swimmers
from finray.bodies import geometry as geo
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd import Body, build_model, inertia, initial_state


def _periodic_grid(nx, ny, h, origin):
    return Grid((nx, ny), h, [("periodic", "periodic"), ("periodic", "periodic")], origin=origin,
                dtype=jnp.float64)


def test_neutrally_buoyant_body_at_rest_stays_at_rest():
    """Issue 4: drift below 1e-6 body lengths over 1,000 steps (free base, fluid at rest)."""
    model = build_model([Body("b", inertia.ellipse(1.0, 0.3, 1.0))], [-1], [None], dim=2)
    shapes = (geo.Ellipse(1.0, 0.3),)
    grid = _periodic_grid(48, 32, 1 / 16, (-1.5, -1.0))
    prm = flow.params(grid, nu=0.01)
    cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
    cs, info = coupling.run_coupled(cs, 0.01, model, shapes, grid, prm, 1000)
    assert np.abs(np.asarray(cs.mbd.position)).max() < 1e-6
    assert abs(float(cs.mbd.orientation)) < 1e-6
    assert max(float(jnp.abs(c).max()) for c in cs.fluid.u) < 1e-10


def test_swimmer_conserves_total_momentum_in_a_periodic_box():
    """Prescribed hinges at density ratio 1: fluid + bodies share one momentum field, whose
    total is conserved by penalisation-with-projection and by the pressure projection."""
    model = swimmers.three_link()
    shapes = tuple(geo.Ellipse(1.0, 0.1) for _ in range(3))
    n = 24  # 2.4 cells across each ellipse: coarse, but enough for conservation
    grid = _periodic_grid(6 * n, 4 * n, 1 / n, (-3.0, -2.0))
    prm = flow.params(grid, nu=1 / 200)
    cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
    dt = 2 * math.pi / 500
    cs, info = coupling.run_coupled(cs, dt, model, shapes, grid, prm, 100)
    u = cs.fluid.u
    total = [float(jnp.sum(c)) for c in u]
    scale = sum(float(jnp.sum(jnp.abs(c))) for c in u)
    assert scale > 1.0  # the swimmer has set the fluid in motion
    assert max(abs(x) for x in total) < 1e-10 * scale
    assert float(np.max(np.asarray(info.max_div))) < 1e-10
    # the reference body is driven by the fluid: it rotates (paper Fig. 5: alpha down to about -0.8)
    assert float(cs.mbd.orientation) < -0.1
    assert np.all(np.isfinite(np.asarray(info.torque)))
