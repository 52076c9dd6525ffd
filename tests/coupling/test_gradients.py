"""Gradients through the coupled solver: ``jax.grad`` of a swimmer's motion against finite differences.

The coupled chunk (``coupling.run_coupled``: masks, penalisation, momentum projection of the
tree, pressure projection, MBD step) is one pure function of the model, the shapes and the
flow parameters, so reverse-mode derivatives of a swimmer's displacement with respect to its
gait, or of a passive hinge's response with respect to its stiffness or the viscosity, go back
through the fluid and the tree. Each test compares them with central differences of the same
float64 run; ``remat=True`` (``jax.checkpoint`` per step) must give the same gradient. The same
purity lets ``jax.vmap`` run a batch of gaits as one computation.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray import ModelError, coupling, swimmers
from finray.bodies import geometry as geo
from finray.bodies import window as win
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd import Body, Hinge, build_model, inertia, initial_state
from finray.mbd.model import Base
from finray.mbd.motion import Sinusoid
from finray.mbd.spatial import spatial_inertia


def _periodic_grid(nx, ny, h, origin):
    return Grid((nx, ny), h, [("periodic", "periodic"), ("periodic", "periodic")], origin=origin,
                dtype=jnp.float64)


@functools.cache
def _aspect5_three_link():
    # the builder works on the host: when first called inside a trace (a test run on its own,
    # under jit or vmap), its jnp operations are still evaluated now, not staged
    with jax.ensure_compile_time_eval():
        return swimmers.three_link(aspect=5.0)


def _three_link_motion(amplitude, remat=False):
    """B0's x and rotation after 20 steps of T/100 from rest: the self-propelled three-link with
    aspect-5 links (2.4 cells thick) and gait amplitude ``amplitude``, Re 200, periodic box."""
    n = 12
    grid = _periodic_grid(6 * n, 4 * n, 1 / n, (-3.0, -2.0))
    base_model = _aspect5_three_link()
    laws = tuple(dataclasses.replace(law, amplitude=amplitude) if isinstance(law, Sinusoid) else law
                 for law in base_model.laws)
    model = dataclasses.replace(base_model, laws=laws)
    cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
    cs, _ = coupling.run_coupled(cs, 2 * math.pi / 100, model, tuple(geo.Ellipse(1.0, 0.2) for _ in range(3)),
                                 grid, flow.params(grid, nu=1 / 200), 20, remat=remat)
    return jnp.stack([cs.mbd.position[0], cs.mbd.orientation.reshape(())])


def test_gradient_of_three_link_displacement_wrt_gait_amplitude_matches_finite_difference():
    """d x_B0 / dA and d alpha / dA by reverse mode against central differences (step 1e-4).

    Measured: agreement to 5e-5 (x) and 3e-6 (alpha) relative; the limited QUICK scheme is only
    piecewise smooth, so the tolerance is 1e-3.
    """
    motion = _three_link_motion
    a0, eps = 1.0, 1e-4
    jac = np.asarray(jax.jacrev(motion)(a0))
    fd = (np.asarray(motion(a0 + eps)) - np.asarray(motion(a0 - eps))) / (2 * eps)
    assert abs(fd[0]) > 1e-2 and abs(fd[1]) > 1e-1  # the gait moves and turns the swimmer
    np.testing.assert_allclose(jac, fd, rtol=1e-3)
    jac_remat = np.asarray(jax.jacrev(lambda a: motion(a, remat=True))(a0))
    np.testing.assert_allclose(jac_remat, jac, rtol=1e-10)


def test_gradient_of_passive_hinge_response_wrt_stiffness_and_viscosity_matches_finite_difference():
    """A plate on a torsional spring, heaved at its leading edge (the flapping-plate set-up at
    c/12 in a periodic box): the pitch after 30 steps is driven by the fluid alone, and its
    derivatives with respect to the spring stiffness (a model leaf) and the viscosity (a flow
    parameter) by reverse mode match central differences. Measured: 1e-9 relative."""
    omega = 2 * math.pi
    base = Base(modes={"x": "fixed", "angle": "fixed", "y": "prescribed"},
                laws={"y": Sinusoid(0.25, omega, 0.0)})
    bodies = [Body("driver", inertia.direct(1e-3, [0.0, 0.0], [[1e-6]])),
              Body("plate", inertia.ellipse(1.0, 0.2, 1.0))]
    hinges = [None, Hinge.at([0.0, 0.0], [0.5, 0.0], mode="passive", stiffness=3.0)]
    model0 = build_model(bodies, [-1, 0], hinges, base=base, dim=2, law_horizon=1.0)
    shapes = (None, geo.Ellipse(1.0, 0.2))
    n = 12
    grid = _periodic_grid(4 * n, 3 * n, 1 / n, (-1.5, -1.5))

    def pitch(k, nu):
        model = dataclasses.replace(model0, stiffness=model0.stiffness.at[1].set(k))
        cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
        cs, _ = coupling.run_coupled(cs, 0.01, model, shapes, grid, flow.params(grid, nu=nu), 30)
        return cs.mbd.q[1]

    k0, nu0 = 3.0, 0.02
    assert abs(float(pitch(k0, nu0))) > 0.1  # the fluid has pitched the plate
    gk, gnu = (float(g) for g in jax.grad(pitch, argnums=(0, 1))(k0, nu0))
    ek, enu = 1e-5, 1e-7
    fdk = (float(pitch(k0 + ek, nu0)) - float(pitch(k0 - ek, nu0))) / (2 * ek)
    fdnu = (float(pitch(k0, nu0 + enu)) - float(pitch(k0, nu0 - enu))) / (2 * enu)
    assert abs(fdk) > 1e-3 and abs(fdnu) > 1e-2
    np.testing.assert_allclose([gk, gnu], [fdk, fdnu], rtol=1e-5)


def test_a_batch_of_gaits_under_vmap_equals_the_separate_runs():
    """Two gait amplitudes as one ``vmap``-ed coupled chunk (the windows' starts become batched
    indices): each swimmer's displacement and rotation equal those of its own run to 1e-12."""
    amplitudes = [0.6, 1.0]
    batch = np.asarray(jax.jit(jax.vmap(_three_link_motion))(jnp.asarray(amplitudes)))
    single = np.stack([np.asarray(_three_link_motion(a)) for a in amplitudes])
    assert abs(single[1, 1] - single[0, 1]) > 0.1  # the two gaits turn the swimmer differently
    np.testing.assert_allclose(batch, single, rtol=1e-12, atol=1e-14)


def test_gradient_wrt_link_width_goes_through_the_masks_and_the_inertia():
    """The links' width as one parameter of the shapes (the masks) and of the inertia
    (``inertia.ellipse``): d alpha / d width after 20 steps by reverse mode against a central
    difference (measured: 4e-5 relative). The windows are planned once from concrete shapes; a
    coupled run asked to plan them from traced shapes says how to do it instead."""
    n = 12
    grid = _periodic_grid(6 * n, 4 * n, 1 / n, (-3.0, -2.0))
    prm = flow.params(grid, nu=1 / 200)
    base_model = swimmers.three_link(aspect=5.0)
    plan = win.plan_windows(grid, tuple(geo.Ellipse(1.0, 0.2) for _ in range(3)))

    def rotation(width, windows=plan):
        a, b = 0.5, 0.5 * width
        mass = jnp.pi * a * b  # density ratio 1
        inertia = spatial_inertia(mass, jnp.zeros(2), mass * (a * a + b * b) / 4.0)  # inertia.ellipse, traced
        model = dataclasses.replace(base_model, inertia=jnp.stack([inertia] * 3), mass=jnp.full(3, mass))
        shapes = tuple(geo.Ellipse(1.0, width) for _ in range(3))
        cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
        cs, _ = coupling.run_coupled(cs, 2 * math.pi / 100, model, shapes, grid, prm, 20, windows=windows,
                                     density_ratio=jnp.ones(3))
        return cs.mbd.orientation.reshape(())

    np.testing.assert_allclose(np.asarray(rotation(0.2)), np.asarray(
        coupling.run_coupled(coupling.CoupledState(initial_state(base_model), flow.initial_state(grid)),
                             2 * math.pi / 100, base_model, tuple(geo.Ellipse(1.0, 0.2) for _ in range(3)),
                             grid, prm, 20)[0].mbd.orientation), rtol=1e-12)  # the same model as three_link()
    w0, eps = 0.2, 1e-4
    g = float(jax.grad(rotation)(w0))
    fd = (float(rotation(w0 + eps)) - float(rotation(w0 - eps))) / (2 * eps)
    assert abs(fd) > 1e-2
    np.testing.assert_allclose(g, fd, rtol=1e-3)
    with pytest.raises(ModelError, match="planned from concrete shapes"):
        jax.grad(lambda w: rotation(w, windows=None))(w0)


def test_remat_that_is_not_a_bool_is_refused_before_compiling():
    model = swimmers.three_link()
    grid = _periodic_grid(24, 16, 1 / 4, (-3.0, -2.0))
    cs = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
    with pytest.raises(ModelError, match="remat must be True or False, got 'yes'"):
        coupling.run_coupled(cs, 0.01, model, tuple(geo.Ellipse(1.0, 0.5) for _ in range(3)), grid,
                             flow.params(grid, nu=0.01), 1, remat="yes")
