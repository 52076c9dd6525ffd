"""Vacuum invariants, analytic rigid-body solutions, RK4 order and reference-body choice."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from finray import swimmers
from finray.mbd import (
    Body,
    Hinge,
    build_model,
    forward_kinematics,
    inertia,
    initial_state,
    momentum,
    rerooted_state,
    simulate,
    zero_momentum_velocity,
)
from finray.mbd.kinematics import world_twists
from finray.mbd.motion import Sinusoid

from trees import random_mass, random_pose


def _start_at_rest(model):
    s = initial_state(model)
    return s._replace(velocity=zero_momentum_velocity(model, s))


def _momentum_scale(model, recs):
    """Sum over bodies of |m_j v_j| at each output, max over time: the momentum scale."""
    lin = np.abs(np.asarray(recs.momentum)).max()  # total, ~0
    states = recs.state
    n_out = np.asarray(states.t).shape[0]
    scale = 0.0
    for k in range(0, n_out, max(1, n_out // 20)):
        s = type(states)(*[np.asarray(x)[k] for x in states])
        kin = forward_kinematics(model, s)
        tw = np.asarray(world_twists(model, kin))
        d = model.dim
        v = tw[:, -d:]
        scale = max(scale, float(np.sum(np.asarray(model.mass) * np.linalg.norm(v, axis=1))))
    return lin, scale


def _tree10_3d():
    rng = np.random.default_rng(10)
    parent = [-1, 0, 1, 2, 0, 4, 0, 6, 7, 7]  # three branches off B0, one forked
    bodies = [Body(f"b{j}", random_mass(rng, 3, f"b{j}")) for j in range(10)]
    hinges = [None] + [
        Hinge(parent_pose=random_pose(rng, 3), child_pose=random_pose(rng, 3), mode="prescribed",
              law=Sinusoid(rng.uniform(0.3, 1.0), 1.0, rng.uniform(0, 6)))
        for _ in range(9)
    ]
    return build_model(bodies, parent, hinges, dim=3)


CASES = {
    # name: (model factory, period, steps per period). RK4 keeps the invariants to its
    # truncation error: the fast, large-amplitude random 3D tree needs T/1000 for 1e-9.
    "three-link planar": (lambda: swimmers.three_link(), 2 * math.pi, 500),
    "10-body 3D tree": (_tree10_3d, 2 * math.pi, 1000),
    "pufferfish-like tree": (lambda: swimmers.pufferfish_tree(), 2 * math.pi / 32.8, 500),
}


@pytest.mark.parametrize("name", list(CASES))
def test_vacuum_momentum_and_centre_of_mass_conserved(name):
    """Prescribed hinges, no external wrench: momentum and CoM constant (issue 2, <= 1e-9 rel)."""
    factory, period, n_per = CASES[name]
    model = factory()
    state = _start_at_rest(model)
    _, recs = simulate(model, state, period / n_per, n_outputs=100, steps_per_output=n_per // 10)
    h = np.asarray(recs.momentum)
    total, scale = _momentum_scale(model, recs)
    assert scale > 0
    assert np.abs(h - h[0]).max() <= 1e-9 * scale, (np.abs(h - h[0]).max(), scale)
    com = np.asarray(recs.com)
    size = float(np.abs(np.asarray(recs.poses)[:, :, : model.dim, model.dim] - com[:, None, :]).max())
    assert np.abs(com - com[0]).max() <= 1e-9 * size
    # the swimmer itself does move: the reference body rotates and translates
    assert np.ptp(np.asarray(recs.state.position), axis=0).max() > 1e-4 * size


def test_torque_free_precession_axisymmetric():
    """Euler's equations, I1 = I2: body-frame omega precesses at (I3 - I1)/I1 * w3."""
    m, I1, I3 = 2.0, 0.5, 0.8
    model = build_model([Body("b", inertia.direct(m, np.zeros(3), np.diag([I1, I1, I3])))], [-1], [None], dim=3)
    w0 = np.array([0.3, 0.0, 2.0])  # body = world at t = 0
    state = initial_state(model, velocity=np.concatenate([w0, [0.1, -0.2, 0.05]]))
    dt = 1e-3
    _, recs = simulate(model, state, dt, n_outputs=40, steps_per_output=100)
    t = np.asarray(recs.state.t)
    R = np.asarray(recs.poses)[:, 0, :3, :3]
    w_world = np.asarray(recs.state.velocity)[:, :3]
    w_body = np.einsum("kji,kj->ki", R, w_world)
    Om = (I3 - I1) / I1 * w0[2]
    exact = np.stack([0.3 * np.cos(Om * t), 0.3 * np.sin(Om * t), np.full_like(t, 2.0)], axis=1)
    assert np.abs(w_body - exact).max() < 1e-9
    # centre of mass (at the origin) moves uniformly
    pos = np.asarray(recs.state.position)
    assert np.abs(pos - (np.array([0.1, -0.2, 0.05])[None] * t[:, None])).max() < 1e-12


def test_triaxial_body_conserves_energy_and_angular_momentum():
    model = build_model([Body("b", inertia.box(1.0, 0.6, 0.3, 10.0))], [-1], [None], dim=3)
    state = initial_state(model, velocity=[1.0, 2.0, 0.5, 0.0, 0.0, 0.0])
    _, recs = simulate(model, state, 1e-3, n_outputs=50, steps_per_output=100)
    h, e = np.asarray(recs.momentum), np.asarray(recs.energy)
    assert np.abs(h - h[0]).max() < 1e-8 * np.abs(h[0]).max()
    assert np.abs(e - e[0]).max() < 1e-8 * e[0]


def test_constant_force_uniform_acceleration():
    """A constant world force at the centre of mass: p = p0 + v0 t + F t^2 / 2m."""
    for dim in (2, 3):
        props = inertia.ellipse(1.0, 0.4, 3.0) if dim == 2 else inertia.ellipsoid(0.5, 0.3, 0.2, 3.0)
        model = build_model([Body("b", props)], [-1], [None], dim=dim)
        F = np.arange(1, dim + 1, dtype=float)
        f = np.concatenate([np.zeros(model.nv - dim), F])[None]
        w0 = np.zeros(model.nv - dim)
        w0[-1] = 0.7  # spinning about z: the force stays a world-fixed force
        v0 = np.linspace(-0.5, 0.5, dim)
        state = initial_state(model, velocity=np.concatenate([w0, v0]))
        _, recs = simulate(model, state, 1e-2, n_outputs=20, steps_per_output=10, f_ext=jnp.asarray(f))
        t = np.asarray(recs.state.t)[:, None]
        exact = v0 * t + F / props.mass * t**2 / 2
        assert np.abs(np.asarray(recs.state.position) - exact).max() < 1e-11


def test_passive_spring_hinge_frequency():
    """Two free bodies joined by a torsional spring oscillate at the reduced-system frequency.

    With zero total momentum, linearised about the straight configuration:
    omega^2 = k (J1 + J2 + 2c) / (J1 J2 - c^2), J_i = I_i + mu r_i^2, c = mu r1 r2,
    mu = m1 m2 / (m1 + m2), r_i the distance from each centre of mass to the hinge.
    """
    a, k = 1.0, 3.0
    p1 = inertia.ellipse(a, 0.1 * a, 1.0)
    p2 = inertia.ellipse(0.6 * a, 0.2 * a, 2.0)
    r1, r2 = 0.5 * a, 0.3 * a
    model = build_model(
        [Body("left", p1), Body("right", p2)], [-1, 0],
        [None, Hinge.at([r1, 0.0], [r2, 0.0], mode="passive", stiffness=k)], dim=2,
    )
    amp = 1e-3
    state = initial_state(model, q=[0.0, amp])
    mu = p1.mass * p2.mass / (p1.mass + p2.mass)
    J1, J2, c = float(p1.inertia) + mu * r1**2, float(p2.inertia) + mu * r2**2, mu * r1 * r2
    omega = math.sqrt(k * (J1 + J2 + 2 * c) / (J1 * J2 - c * c))
    period = 2 * math.pi / omega
    n_per = 200
    _, recs = simulate(model, state, period / n_per, n_outputs=5 * n_per, steps_per_output=1)
    q = np.asarray(recs.state.q)[:, 1]
    t = np.asarray(recs.state.t)
    # upward zero crossings, linearly interpolated
    idx = np.where((q[:-1] < 0) & (q[1:] >= 0))[0]
    tc = t[idx] - q[idx] * (t[idx + 1] - t[idx]) / (q[idx + 1] - q[idx])
    measured = np.mean(np.diff(tc))
    assert len(tc) >= 4
    # interpolation error O(dt^2) and the O(amp^2) nonlinearity are far below 1e-4
    assert abs(measured - period) / period < 1e-4, (measured, period)


def test_rk4_fourth_order_on_prescribed_gait():
    model = swimmers.three_link()
    state = _start_at_rest(model)
    T = 2 * math.pi

    def final(n):
        fin, _ = simulate(model, state, T / n, n_outputs=1, steps_per_output=n)
        return np.concatenate([np.asarray(fin.position), [float(fin.orientation)], np.asarray(fin.velocity)])

    ref = final(1600)
    ns = [25, 50, 100]
    errs = [np.abs(final(n) - ref).max() for n in ns]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(ns) - 1)]
    assert min(orders) > 3.8, (errs, orders)


def _tree5_2d_with_passive():
    rng = np.random.default_rng(5)
    parent = [-1, 0, 1, 0, 3]
    bodies = [Body(f"b{j}", random_mass(rng, 2, f"b{j}")) for j in range(5)]
    hinges = [None,
              Hinge(parent_pose=random_pose(rng, 2), child_pose=random_pose(rng, 2), mode="prescribed",
                    law=Sinusoid(0.8, 1.3, 0.2)),
              Hinge(parent_pose=random_pose(rng, 2), child_pose=random_pose(rng, 2), mode="passive",
                    stiffness=2.0, damping=0.1, rest_angle=0.3),
              Hinge(parent_pose=random_pose(rng, 2), child_pose=random_pose(rng, 2), mode="prescribed",
                    law=Sinusoid(0.5, 2.0, 1.0, 0.2)),
              Hinge(parent_pose=random_pose(rng, 2), child_pose=random_pose(rng, 2), mode="passive",
                    stiffness=1.0)]
    return build_model(bodies, parent, hinges, dim=2)


@pytest.mark.parametrize("factory,new_root", [
    (_tree5_2d_with_passive, "b2"),
    (_tree10_3d, "b9"),
    (lambda: swimmers.pufferfish_tree(), "caudal"),
])
def test_reference_body_choice_does_not_change_the_motion(factory, new_root):
    model = factory()
    s = _start_at_rest(model)
    if model.dim == 2:
        s = s._replace(velocity=s.velocity + jnp.array([0.3, 0.1, -0.2]), qd=s.qd.at[2].set(0.5))
    other = model.rerooted(new_root)
    s2 = rerooted_state(model, other, s)
    period = 2 * math.pi if model.dim == 2 or new_root != "caudal" else 2 * math.pi / 32.8
    # both formulations solve the same ODE; their RK4 truncation errors differ, so a fine
    # step (T/2000, errors ~1e-11) over half a period makes the comparison meaningful
    _, r1 = simulate(model, s, period / 2000, n_outputs=10, steps_per_output=100)
    _, r2 = simulate(other, s2, period / 2000, n_outputs=10, steps_per_output=100)
    P1, P2 = np.asarray(r1.poses), np.asarray(r2.poses)
    assert np.abs(P1 - P2).max() < 1e-9, np.abs(P1 - P2).max()
    h1, h2 = np.asarray(r1.momentum), np.asarray(r2.momentum)
    assert np.abs(h1 - h2).max() < 1e-9 * max(1.0, np.abs(h1).max())


def test_momentum_of_the_rerooted_state_is_unchanged():
    model = _tree10_3d()
    s = initial_state(model, velocity=np.arange(6) * 0.1)
    other = model.rerooted("b5")
    s2 = rerooted_state(model, other, s)
    h1 = momentum(model, forward_kinematics(model, s))
    h2 = momentum(other, forward_kinematics(other, s2))
    assert np.allclose(h1, h2, atol=1e-12)
