"""3D coupling: a rigid body with a deforming caudal fin (fin-ray model) in a periodic box."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from finray import coupling
from finray.bodies import geometry as geo
from finray.bodies.deform import FinRays, RayPolynomial
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd import Body, Hinge, build_model, inertia, initial_state


def test_deforming_fin_swimmer_conserves_momentum_3d():
    body = inertia.ellipsoid(0.5, 0.15, 0.12, 1.0)
    fin_props = inertia.box(0.3, 0.1, 0.4, 1.0)
    deg = math.pi / 180
    fin = FinRays(theta_chord=jnp.array([-37.5, 37.5]) * deg, chord=jnp.array([0.35, 0.35]),
                  amplitude=RayPolynomial((16.0, -0.4677, 0.0068), degrees=True),  # case 3 law (eq. 25)
                  phase=RayPolynomial((0.0,)), omega=2 * math.pi, thickness=0.1)
    model = build_model([Body("body", body), Body("caudal", fin_props)], [-1, 0],
                        [None, Hinge.at([-0.5, 0.0, 0.0], angle=math.pi, mode="fixed")], dim=3)
    shapes = (geo.Ellipsoid(0.5, 0.15, 0.12), fin)
    n = 20
    grid = Grid((3 * n, 30, 30), 1 / n, [("periodic", "periodic")] * 3, origin=(-1.5, -0.75, -0.75),
                dtype=jnp.float64)
    prm = flow.params(grid, nu=0.01)
    cs, hist = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), 0.01, 40, chunk=40)
    u = cs.fluid.u
    total = [float(jnp.sum(c)) for c in u]
    scale = sum(float(jnp.sum(jnp.abs(c))) for c in u)
    assert scale > 1e-2  # the fin has set the fluid moving
    assert max(abs(x) for x in total) < 1e-10 * scale
    assert float(np.max(np.asarray(hist[-1].max_div))) < 1e-10
    # the body recoils laterally (y) from the beating fin and stays finite
    assert np.all(np.isfinite(np.asarray(cs.mbd.velocity)))
    assert abs(float(cs.mbd.velocity[4])) > 1e-5
