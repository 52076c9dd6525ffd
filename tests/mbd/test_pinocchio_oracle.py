"""Hybrid dynamics and inverse dynamics against Pinocchio on random trees.

Oracle: Pinocchio's CRBA mass matrix ``M`` and RNEA bias ``b`` (with gravity and
external forces), an independent implementation of the same rigid-body
dynamics. The hybrid problem ``M a + b = tau`` (base: tau = 0; passive and
torque hinges: tau known; prescribed hinges: acceleration known) is solved
densely with NumPy and compared with finray's O(N) recursion.
Tolerance: 1e-8 relative (issue 2, section 3).
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import jax.numpy as jnp  # noqa: E402

from finray.mbd import spatial  # noqa: E402
from finray.mbd.dynamics import base_bias_acceleration, hinge_torques_applied, hybrid_dynamics, inverse_dynamics  # noqa: E402
from finray.mbd.kinematics import base_velocity_map, forward_kinematics  # noqa: E402
from finray.mbd.state import State, impose_prescribed  # noqa: E402

from trees import pinocchio_twin, random_rotation, random_tree  # noqa: E402

RTOL = 1e-8


def _random_state(rng, model):
    d, n = model.dim, model.n_bodies
    if d == 2:
        ori = rng.uniform(-np.pi, np.pi)
    else:
        _, ori = random_rotation(rng)
    s = State(
        jnp.asarray(rng.uniform(0, 5)),
        jnp.asarray(rng.normal(size=d)),
        jnp.asarray(ori),
        jnp.asarray(rng.normal(size=model.nv)),
        jnp.asarray(rng.normal(size=n)),
        jnp.asarray(rng.normal(size=n)),
    )
    return impose_prescribed(model, s)[0]


def _pin_config(model, state, jid, pm):
    d = model.dim
    R = np.asarray(spatial.rot_2d(state.orientation) if d == 2 else spatial.quat_to_rot(state.orientation))
    nu = np.asarray(state.velocity)
    q = np.zeros(pm.nq)
    v = np.zeros(pm.nv)
    if d == 2:
        th = float(state.orientation)
        q[:4] = [state.position[0], state.position[1], np.cos(th), np.sin(th)]
        v[:3] = np.concatenate([R.T @ nu[1:], [nu[0]]])
    else:
        w, x, y, z = np.asarray(state.orientation)
        q[:7] = np.concatenate([np.asarray(state.position), [x, y, z, w]])
        v[:6] = np.concatenate([R.T @ nu[3:], R.T @ nu[:3]])
    for j in model.order[1:]:
        iq, iv = pm.joints[jid[j]].idx_q, pm.joints[jid[j]].idx_v
        q[iq] = state.q[j]
        v[iv] = state.qd[j]
    return q, v


def _pin_fext(model, state, f_world, jid, pm):
    d = model.dim
    kin = forward_kinematics(model, state)
    fext = [pin.Force.Zero() for _ in range(pm.njoints)]
    for j in range(model.n_bodies):
        Rj = np.asarray(kin.poses[j, :d, :d])
        fb = np.asarray(spatial.world_axes_transform(jnp.asarray(Rj)).T @ f_world[j])
        if d == 2:
            n3, f3 = np.array([0, 0, fb[0]]), np.array([fb[1], fb[2], 0.0])
        else:
            n3, f3 = fb[:3], fb[3:]
        Q = np.asarray(model.child_pose[j])
        if d == 2:
            M = np.eye(4)
            M[:2, :2], M[:2, 3] = Q[:2, :2], Q[:2, 2]
            Qse3 = pin.SE3(M[:3, :3], M[:3, 3])
        else:
            Qse3 = pin.SE3(Q[:3, :3].copy(), Q[:3, 3].copy())
        fext[jid[j]] = Qse3.act(pin.Force(f3, n3))
    return fext


def _oracle(model, state, f_world):
    pm, jid = pinocchio_twin(model)
    pd = pm.createData()
    q, v = _pin_config(model, state, jid, pm)
    fext = _pin_fext(model, state, f_world, jid, pm)
    M = pin.crba(pm, pd, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = pin.rnea(pm, pd, q, v, np.zeros(pm.nv), fext)
    nb = 3 if model.dim == 2 else 6
    tau_app = np.asarray(hinge_torques_applied(model, state))
    known_acc = np.zeros(pm.nv)
    tau = np.zeros(pm.nv)
    unknown = list(range(nb))
    qdd_presc = np.asarray(impose_prescribed(model, state)[1])
    for j in model.order[1:]:
        iv = pm.joints[jid[j]].idx_v
        if model.is_free_hinge(j):
            unknown.append(iv)
            tau[iv] = tau_app[j]
        else:
            known_acc[iv] = qdd_presc[j]
    U = np.array(unknown)
    K = np.array([i for i in range(pm.nv) if i not in unknown], dtype=int)
    a = known_acc.copy()
    rhs = tau[U] - b[U] - M[np.ix_(U, K)] @ a[K]
    a[U] = np.linalg.solve(M[np.ix_(U, U)], rhs)
    tau_full = M @ a + b
    return a, tau_full, pm, jid


def _base_acc_body(model, state, dyn):
    R = spatial.rot_2d(state.orientation) if model.dim == 2 else spatial.quat_to_rot(state.orientation)
    return np.asarray(base_velocity_map(model, R) @ dyn.base_acceleration
                      + base_bias_acceleration(model, R, state.velocity))


def _close(a, b, rtol=RTOL):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(np.linalg.norm(b), 1.0)
    return np.linalg.norm(a - b) <= rtol * scale


@pytest.mark.parametrize("dim", [2, 3])
def test_hybrid_dynamics_matches_pinocchio(dim):
    rng = np.random.default_rng(20260 + dim)
    n_trees = 60  # per dimension: 120 random trees in all
    worst = 0.0
    for k in range(n_trees):
        n = int(rng.integers(1, 13))
        model = random_tree(rng, dim, n)
        state = _random_state(rng, model)
        f_world = rng.normal(size=(n, model.nv))
        dyn = hybrid_dynamics(model, state, jnp.asarray(f_world))
        a, tau_full, pm, jid = _oracle(model, state, f_world)
        nb = model.nv
        ours_base = _base_acc_body(model, state, dyn)
        pin_base = a[:nb]
        if dim == 2:  # pinocchio planar: [ax, ay, alpha]
            pin_base = np.array([pin_base[2], pin_base[0], pin_base[1]])
        else:  # pinocchio: [linear; angular]
            pin_base = np.concatenate([pin_base[3:], pin_base[:3]])
        assert _close(ours_base, pin_base), (k, ours_base, pin_base)
        for j in model.order[1:]:
            iv = pm.joints[jid[j]].idx_v
            assert _close(dyn.qdd[j], a[iv]), (k, j, "qdd")
            assert _close(dyn.torque[j], tau_full[iv]), (k, j, "tau")
        worst = max(worst, float(np.linalg.norm(ours_base - pin_base) / max(np.linalg.norm(pin_base), 1)))
    assert worst < RTOL


@pytest.mark.parametrize("dim", [2, 3])
def test_inverse_dynamics_matches_pinocchio_rnea(dim):
    rng = np.random.default_rng(777 + dim)
    for k in range(20):
        n = int(rng.integers(1, 13))
        model = random_tree(rng, dim, n, modes=("prescribed",))
        state = _random_state(rng, model)
        f_world = rng.normal(size=(n, model.nv))
        nu_dot = rng.normal(size=model.nv)
        qdd = rng.normal(size=n)
        base_force, tau = inverse_dynamics(model, state, jnp.asarray(nu_dot), jnp.asarray(qdd), jnp.asarray(f_world))
        pm, jid = pinocchio_twin(model)
        pd = pm.createData()
        q, v = _pin_config(model, state, jid, pm)
        fext = _pin_fext(model, state, f_world, jid, pm)
        dyn_like = type("D", (), {"base_acceleration": jnp.asarray(nu_dot)})
        a_body = _base_acc_body(model, state, dyn_like)
        a = np.zeros(pm.nv)
        if dim == 2:
            a[:3] = [a_body[1], a_body[2], a_body[0]]
        else:
            a[:6] = np.concatenate([a_body[3:], a_body[:3]])
        for j in model.order[1:]:
            a[pm.joints[jid[j]].idx_v] = qdd[j]
        tau_pin = pin.rnea(pm, pd, q, v, a, fext)
        for j in model.order[1:]:
            assert _close(tau[j], tau_pin[pm.joints[jid[j]].idx_v]), (k, j)
        # base: pinocchio's base generalized force in local coordinates maps to ours
        R = np.asarray(spatial.rot_2d(state.orientation) if dim == 2 else spatial.quat_to_rot(state.orientation))
        if dim == 2:
            f_local = np.array([tau_pin[2], tau_pin[0], tau_pin[1]])
        else:
            f_local = np.concatenate([tau_pin[3:6], tau_pin[:3]])
        B = np.asarray(base_velocity_map(model, jnp.asarray(R)))
        assert _close(base_force, B.T @ f_local), k
