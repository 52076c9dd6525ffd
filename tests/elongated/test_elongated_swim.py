"""A swim in the reduced-order fluid: gradients with respect to the gait, and the energy theorem."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import pytest

from finray import elongated, swimmers
from finray.mbd import initial_state


def test_gradient_of_the_distance_swum_with_respect_to_the_wave_amplitude_matches_finite_differences():
    length, period = 0.08, 1.2
    eel = swimmers.carling_eel(length=length, n_segments=4, period=period, ramp=None)
    body = elongated.elongated_body(eel, [(f"S{j}", 0.0, length / 4) for j in range(4)],
                                    lambda s: 0.0064 - 0.6 * s**2, rho=1000.0, c_n=1.0, c_t=0.018)
    eel = elongated.with_section_masses(eel, body, 1000.0)
    state = initial_state(eel)

    def distance(amplitude):
        laws = tuple(dataclasses.replace(law, amplitude=amplitude) if hasattr(law, "amplitude") else law
                     for law in eel.laws)
        model = eel.replace(laws=laws)
        _, rec = elongated.swim(model, body, state, period / 60, n_outputs=2, steps_per_output=60)
        return (rec.com[0, 0] - rec.com[-1, 0]) / length  # body lengths swum towards -x in two periods

    a = 0.125
    value, grad = jax.value_and_grad(distance)(jnp.asarray(a))
    step = 1e-4
    fd = (distance(jnp.asarray(a + step)) - distance(jnp.asarray(a - step))) / (2 * step)
    assert float(value) > 0.01  # it swims
    assert float(grad) > 0  # a larger wave swims farther here
    assert float(grad) == pytest.approx(float(fd), rel=1e-5)


def test_actuator_power_balances_the_energy_of_body_and_added_fluid_and_the_explicit_fluid_power():
    """The tree's energy theorem with the added mass inside: ``d/dt (KE + KE_added) = P_in + P_tail + P_drag``,
    ``P_in = sum tau qdot`` (eq. 34) from the torques the swim records; over the first period from rest."""
    from finray.mbd.kinematics import forward_kinematics, world_twists

    length, period = 0.08, 1.2
    eel = swimmers.carling_eel(length=length, period=period, ramp=period)
    body = elongated.elongated_body(eel, [(f"S{j}", 0.0, length / 8) for j in range(8)],
                                    lambda s: 0.0064 - 0.6 * s**2, rho=1000.0, c_n=1.0, c_t=0.018)
    eel = elongated.with_section_masses(eel, body, 1000.0)
    aug = elongated.with_added_mass(eel, body)
    _, rec = elongated.swim(eel, body, initial_state(eel), period / 200, n_outputs=200, steps_per_output=1)
    wrench = elongated.fluid_wrench(body)

    def explicit_power(state):
        nu = world_twists(aug, forward_kinematics(aug, state))
        return jnp.sum(wrench(aug, state) * nu)

    p_fluid = jax.jit(jax.vmap(explicit_power))(rec.state)
    p_in = jnp.sum(rec.torque * rec.state.qd, axis=1)
    t = rec.state.t
    total = p_in + p_fluid
    work = float(jnp.sum(0.5 * (total[1:] + total[:-1]) * jnp.diff(t)))
    gained = float(rec.energy[-1] - rec.energy[0])
    scale = float(jnp.sum(0.5 * (jnp.abs(p_in[1:]) + jnp.abs(p_in[:-1])) * jnp.diff(t)))
    assert gained > 0 and scale > 0
    # measured: 2.1e-4 of the input work apart (trapezoid rule at T/200); the energy gained is 0.53 of it
    assert abs(work - gained) < 1e-3 * scale, (work, gained, scale)
