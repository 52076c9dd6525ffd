"""The momentum-exchange force (``power.momentum_exchange_force``: the fluid force the coupled
dynamics feels, ``dP/dt - F_c`` per body) against Stokes' exact oscillating cylinder, and its
consistency with the base constraint force of a towed body."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from finray import coupling, power
from finray.bodies import geometry as geo
from finray.cases.oscillating_cylinder import _fit, stokes_coefficients
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd import Body, build_model, inertia, initial_state
from finray.mbd.model import Base
from finray.mbd.motion import Sinusoid


def test_oscillating_cylinder_added_mass_and_damping_from_the_momentum_exchange():
    """Stokes (1851): beta = D^2 f / nu = 10 gives C_a = 1.718, C_v = 0.836 (KC = 0.5, a linear
    regime). D/12 in a 12 D box, as the quick oscillating-cylinder case: the momentum route must
    give C_a within 6% and C_v within 25% (the projection route of that case measured +3.5% and
    +22% at D/12, first-order in h), and equal the base-constraint route to 1%."""
    beta, kc, D, nu = 10.0, 0.5, 1.0, 0.01
    f = beta * nu / D ** 2
    T, omega = 1.0 / f, 2 * math.pi * f
    amp = kc * D / (2 * math.pi)
    base = Base(modes={"x": "prescribed", "y": "fixed", "angle": "fixed"}, laws={"x": Sinusoid(amp, omega, -math.pi / 2)})
    model = build_model([Body("cylinder", inertia.ellipse(D, D, 1.0))], [-1], [None], base=base, dim=2,
                        law_horizon=T)
    n = 12
    grid = Grid((12 * n, 12 * n), D / n, [("noslip", "noslip")] * 2, origin=(-6.0, -6.0), dtype=jnp.float64)
    prm = flow.params(grid, nu=nu)
    steps = 200
    dt = T / steps
    shapes = (geo.Circle(D / 2),)
    _, infos = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), dt, 3 * steps, chunk=steps)
    cols = power.step_columns(model, shapes, infos)
    info = power.stack_infos(infos)
    t = np.asarray(info.state.t)
    cols["t"] = t
    fm = power.momentum_exchange_force(cols, "cylinder", "x")
    dudt = amp * omega ** 2 * np.cos(omega * t)
    u = amp * omega * np.sin(omega * t)
    m = t > t[-1] - 2 * T + 1e-9
    a, b, _ = _fit(t[m], u[m], dudt[m], fm[m])
    md = math.pi * (D / 2) ** 2
    ca, cv = a / md, b / (md * omega)
    ca_ref, cv_ref = stokes_coefficients(beta)
    print(f"momentum route: C_a {ca:.4f} (Stokes {ca_ref:.4f}), C_v {cv:.4f} (Stokes {cv_ref:.4f})")
    assert abs(ca / ca_ref - 1) < 0.06, (ca, ca_ref)
    assert abs(cv / cv_ref - 1) < 0.25, (cv, cv_ref)
    # the same force from the base constraint: m a - F_base with the grid's mask mass
    grid_mass = float(np.asarray(info.momentum)[m, 0, 0].std() / u[m].std())
    f_base = grid_mass * dudt - np.asarray(info.base_force)[:, 1]
    assert np.sqrt(np.mean((fm[m] - f_base[m]) ** 2)) < 0.01 * np.sqrt(np.mean(fm[m] ** 2))


def _accelerating_cylinder_added_mass(mask_shift, n=16, L=8.0):
    """Momentum-route added-mass coefficient of a disk (D = 1) pushed from rest by its prescribed
    base, x = -cos t (acceleration cos t ~ 1 at early times), in fluid at rest in an L x L box
    with slip walls, at t = 0.05 (10 steps of 0.005)."""
    base = Base(modes={"x": "prescribed", "y": "fixed", "angle": "fixed"}, laws={"x": Sinusoid(1.0, 1.0, -math.pi / 2)})
    model = build_model([Body("cylinder", inertia.ellipse(1.0, 1.0, 1.0))], [-1], [None], base=base, dim=2)
    grid = Grid((int(L * n),) * 2, 1.0 / n, [("slip", "slip")] * 2, origin=(-L / 2 + 1.1, -L / 2), dtype=jnp.float64)
    prm = flow.params(grid, nu=1e-3)
    shapes = (geo.Circle(0.5),)
    config = flow.StepConfig(mask_shift=mask_shift)
    _, infos = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), 0.005, 10, chunk=10,
                                         config=config)
    cols = power.step_columns(model, shapes, infos)
    t = np.asarray(power.stack_infos(infos).state.t)
    cols["t"] = t
    fm = power.momentum_exchange_force(cols, "cylinder", "x")
    return -float(fm[-2]) / (math.pi * 0.25 * math.cos(t[-2]))


def test_mask_shift_offsets_the_thickness_of_the_penalised_band():
    """The penalised body acts about a cell thicker than its mask's 1/2 level (docs/fluid.md note
    2), which raises the momentum-route added mass of an accelerating disk above the potential
    flow value (pi R^2 rho k, k = 1.025 for the confining box, Newman 1977 sec. 4.13; Brennen
    1982): 1.39 at D/16 in the fluid-only test of tests/fluid/test_immersed.py. Moving the mask's
    transition one cell inward (StepConfig.mask_shift = 1) must bring it within 10% of 1.025."""
    ca0 = _accelerating_cylinder_added_mass(0.0)
    ca1 = _accelerating_cylinder_added_mass(1.0)
    print(f"added mass, momentum route at D/16: mask_shift 0 {ca0:.3f}, 1 {ca1:.3f} (potential flow 1.025)")
    assert ca0 > 1.25, ca0
    assert abs(ca1 / 1.025 - 1) < 0.10, ca1
