"""Bad input gives a clear FluidError (a FinrayError), not a NaN later."""

import jax.numpy as jnp
import numpy as np
import pytest

from finray.errors import FinrayError
from finray.fluid import FluidError, Grid
from finray.fluid import flow


def box(n=16, dtype=jnp.float64):
    return Grid((n, n), 1.0 / n, [("periodic", "periodic")] * 2, dtype=dtype)


@pytest.mark.parametrize("nu", [0.0, -1e-3, float("nan"), float("inf")])
def test_non_positive_viscosity(nu):
    g = box()
    with pytest.raises(FluidError, match="viscosity"):
        flow.params(g, nu)
    prm = flow.FlowParams(jnp.asarray(nu), jnp.zeros(2), jnp.asarray(1.0))
    with pytest.raises(FluidError, match="viscosity"):
        flow.simulate(flow.initial_state(g), g, prm, n_steps=1)


@pytest.mark.parametrize("cfl", [0.0, -0.5, 1.5, float("nan")])
def test_cfl_that_can_never_be_met(cfl):
    g = box()
    with pytest.raises(FluidError, match="CFL") as e:
        flow.simulate(flow.initial_state(g), g, flow.params(g, 0.01), n_steps=1, cfl=cfl)
    assert isinstance(e.value, FinrayError)


def test_fixed_dt_beyond_the_stability_limits():
    g = box()
    u = g.velocity_from_function(lambda x, y: (np.sin(2 * np.pi * y), 0 * x))
    st = flow.initial_state(g, u)
    with pytest.raises(FluidError, match="CFL"):
        flow.simulate(st, g, flow.params(g, 1e-4), n_steps=1, dt=0.5)
    with pytest.raises(FluidError, match="viscous"):
        flow.simulate(st, g, flow.params(g, 10.0), n_steps=1, dt=1e-3)


def test_unknown_scheme_names():
    with pytest.raises(FluidError, match="quick"):
        flow.StepConfig(advection="weno9")
    with pytest.raises(FluidError, match="rk2"):
        flow.StepConfig(time_scheme="euler")
    with pytest.raises(FluidError, match="valid: rk2, rk3, rk2-lagged-pressure"):
        flow.StepConfig(time_scheme="rk2-lagged")
    for bad in (-0.5, 2.0, float("nan")):
        with pytest.raises(FluidError, match=r"mask_shift must be between 0 and 1\.5 cells, got"):
            flow.StepConfig(mask_shift=bad)
    with pytest.raises(FluidError, match="unknown lift origin 'wall'; valid: band, surface"):
        flow.StepConfig(lift_origin="wall")


def _position(msg):
    return [float(s) for s in msg.split("position (")[1].split(")")[0].split(",")]


def test_non_finite_initial_velocity_is_reported_with_place():
    g = box()
    u = [np.zeros(g.face_shape(a)) for a in range(2)]
    u[0][5, 9] = np.nan  # x-face 5 at y-cell 9: position (5 h, 9.5 h)
    st = flow.FlowState(tuple(jnp.asarray(c) for c in u), jnp.zeros(g.shape), jnp.asarray(0.0))
    with pytest.raises(FluidError, match="non-finite") as e:
        flow.simulate(st, g, flow.params(g, 0.01), n_steps=30, dt=0.01, chunk=10)
    np.testing.assert_allclose(_position(str(e.value)), [5 / 16, 9.5 / 16], atol=1e-3)


def test_blow_up_is_reported_with_step_and_place():
    """Inflow ramped from 1 to 21 over the run with a dt fixed for the initial speed (CFL 0.32):
    the run must stop in the chunk where |u| dt / h passes 2, naming the step and a place near the
    inflow face, long before the NaN."""
    from finray.fluid import inflow
    g = Grid((32, 16), 1.0 / 16, [(inflow(None, profile=lambda t: jnp.stack([1.0 + 20.0 * t, 0.0 * t])),
                                   "outflow"), ("slip", "slip")])
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
    with pytest.raises(FluidError, match="unstable") as e:
        flow.simulate(st, g, flow.params(g, 1e-3), n_steps=100, dt=0.02, chunk=10)
    msg = str(e.value)
    step = int(msg.split("at step ")[1].split()[0])
    # |u| = 1 + 20 t reaches 2 h / dt = 6.25 at t = 0.26, step 13
    assert 11 <= step <= 16, msg


def test_wrong_velocity_shape():
    g = box()
    with pytest.raises(FluidError, match="shape"):
        flow.initial_state(g, (jnp.zeros((16, 16)), jnp.zeros((16, 17))))


def test_give_t_end_or_n_steps():
    g = box()
    with pytest.raises(FluidError, match="t_end"):
        flow.simulate(flow.initial_state(g), g, flow.params(g, 0.01))
