"""Gradients through a swim in the reduced-order fluid: the distance swum against a gait parameter."""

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
