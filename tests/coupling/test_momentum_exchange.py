"""The momentum-exchange force (``power.momentum_exchange_force``: the fluid force the coupled
dynamics feels, ``dP/dt - F_c`` per body) against Stokes' exact oscillating cylinder, and its
consistency with the base constraint force of a towed body; the moment of the fluid on a
spinning cylinder against the exact circular Couette flow."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from finray import coupling, power
from finray.bodies import geometry as geo
from finray.cases.oscillating_cylinder import _fit, stokes_coefficients
from finray.fluid import flow, immersed
from finray.fluid.grid import Grid
from finray.mbd import Body, build_model, inertia, initial_state
from finray.mbd.model import Base
from finray.mbd.motion import Linear, Sinusoid


@pytest.mark.optimised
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


def test_torque_on_a_spinning_cylinder_is_the_exact_couette_torque():
    """A cylinder of radius a spun at a constant rate omega (a prescribed base angle, the
    ``linear`` law) in a square box of no-slip walls at +-8 a, Re = omega a^2 / nu = 10, the fluid
    started from the potential vortex u_theta = omega a^2 / r (outside; solid rotation inside).

    Reference: the circular Couette flow between the cylinder and a resting wall of radius R is
    an exact Navier-Stokes solution at every Re, with the torque T = 4 pi mu omega a^2 R^2 / (R^2 - a^2)
    per unit length (e.g. Landau & Lifshitz, Fluid Mechanics, section 18). The square box lies
    between the circles R = 8 a and R = 8 sqrt(2) a: factors 1.0159 and 1.0079 over the unbounded
    4 pi mu omega a^2. That is the box's steady state; the potential vortex the run starts from is
    the exact steady solution of the unbounded problem, and after 5 / omega the walls' boundary
    layers have diffused only 0.7 a in, so the torque should be close to the unbounded 1. The
    bounds below (the box's bracket widened by 0.01) hold either way. The moment the coupled
    dynamics feels (the constraint torque that keeps the rate, by the momentum exchange):
    measured 1.0102 at a/8 after 5 / omega (1.0045 and 1.0018 at a/16 and a/32, docs/power.md);
    the control surface 2 cells outside the body gives 1.0026. The lifted-surface
    moment is low, 0.862 (docs/power.md: its strain-rate samples from the band's inner cells fall
    in the penalised layer, and its extrapolation misses the strain's curvature); only its sign
    and size are checked here, and that the samples taken from the surface
    (``StepConfig.lift_origin = "surface"``) raise it to about 0.9."""
    a, w, re, b, n = 1.0, 1.0, 10.0, 8.0, 8
    nu = w * a * a / re
    base = Base(modes={"x": "fixed", "y": "fixed", "angle": "prescribed"}, laws={"angle": Linear(w)})
    model = build_model([Body("c", inertia.ellipse(2 * a, 2 * a, 1.0))], [-1], [None], base=base, dim=2)
    h = a / n
    cells = int(round(2 * b / h))
    grid = Grid((cells, cells), h, [("noslip", "noslip")] * 2, origin=(-b, -b), dtype=jnp.float64)
    prm = flow.params(grid, nu=nu)

    def turn(axis):  # u_theta / r of the potential vortex outside the body, solid rotation inside
        X, Y = grid.face_centers(axis)
        r2 = X ** 2 + Y ** 2
        f = jnp.where(r2 > a * a, w * a * a / jnp.maximum(r2, 1e-30), w)
        return -Y * f if axis == 0 else X * f

    fluid = flow.initial_state(grid, (turn(0), turn(1)))
    dt = min(0.25 * h / (w * a), 0.9 * float(flow.viscous_dt(grid, prm.nu)))
    steps = int(round(5.0 / (w * dt)))
    cs, infos = coupling.simulate_coupled(model, (geo.Circle(a),), grid, prm, initial_state(model), dt, steps,
                                          chunk=steps, fluid=fluid)
    info = infos[-1]
    exact = 4 * math.pi * nu * a * a * w  # rho = 1, unbounded
    # the constraint torque keeps the rate against the fluid's moment (no angular acceleration)
    held = np.asarray(info.base_force)[-20:, 0].mean() / exact
    assert 1.0079 - 0.01 < held < 1.0159 + 0.01, held
    np.testing.assert_allclose(np.asarray(info.state.velocity)[-1], [w, 0.0, 0.0], atol=1e-12)
    surface = -np.asarray(info.forces.moment_pressure + info.forces.moment_viscous)[-20:, 0].mean() / exact
    assert 0.8 < surface < 1.05, surface
    # the control surface 2 cells outside (fluid.control_surface): the same torque
    from finray.fluid.control_surface import control_surface_forces

    X, Y = grid.cell_centers()
    _, M, _ = control_surface_forces(cs.fluid.u, cs.fluid.p, jnp.hypot(X, Y) - a, (0.0, 0.0), grid, nu, delta=2.0)
    assert 1.0079 - 0.01 < -float(M) / exact < 1.0159 + 0.01, float(M) / exact
    # the lifted surface with its samples taken from the surface instead of from each band cell
    # (StepConfig.lift_origin = "surface"): closer to the exact torque, the rest being the
    # quadratic extrapolation of the strain's 1/r^2 profile (docs/power.md)
    chi = immersed.mask_from_sdf(jnp.hypot(X, Y) - a, h)
    bodies = immersed.make_bodies(grid, [chi], [grid.zeros_velocity()], [(0.0, 0.0)])
    un = immersed.union(bodies, grid)
    torque = {o: -float(sum(immersed.surface_forces(cs.fluid.u, cs.fluid.p, bodies, un, grid, nu,
                                                    lift_origin=o)[2:])[0]) / exact
              for o in immersed.LIFT_ORIGINS}
    assert abs(torque["band"] - surface) < 0.01, (torque, surface)  # the step's own surface integral
    # measured 0.905 against 0.862; the same samples placed with the exact signed distance give
    # 0.904, and the exact strain's quadratic extrapolation from 2, 3, 4 cells to a radius of
    # 8 cells 0.942 (the rest, 4%, is the penalised layer in the samples)
    assert 0.88 < torque["surface"] < 0.93 and torque["surface"] > torque["band"] + 0.03, torque
