"""State of the multibody system (eq. 14) and the prescribed degrees of freedom.

The state collects the reference body's pose and velocity in world axes
(``position``, ``orientation``, ``velocity = [omega; v_O]``) and every hinge's
angle and rate. Orientation is singularity-free: an angle in 2D, a unit
quaternion ``(w, x, y, z)`` in 3D. Entries of prescribed hinges and prescribed or
fixed base DoFs are overwritten from their laws by :func:`impose_prescribed`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.mbd import spatial
from finray.mbd.model import Model
from finray.mbd.motion import evaluate

__all__ = ["State", "initial_state", "impose_prescribed", "base_rotation", "base_pose"]


class State(NamedTuple):
    t: Any  # ()
    position: Any  # (d,) base origin, world
    orientation: Any  # () angle (2D) or (4,) quaternion (3D)
    velocity: Any  # (n,) base [omega; v_O] in world axes
    q: Any  # (N,) hinge angles (root entry unused)
    qd: Any  # (N,) hinge rates


def base_rotation(model: Model, orientation):
    if model.dim == 2:
        return spatial.rot_2d(orientation)
    return spatial.quat_to_rot(orientation)


def base_pose(model: Model, state: State):
    return spatial.pose(base_rotation(model, state.orientation), state.position)


def _axis_quat(angle, axis):
    e = jnp.zeros(3).at[axis].set(1.0)
    return jnp.concatenate([jnp.array([jnp.cos(angle / 2)]), jnp.sin(angle / 2) * e])


def _prescribed_rotation_3d(model: Model, t):
    """Quaternion, world angular velocity and its rate for R = Rz(rz) Ry(ry) Rx(rx)."""

    def angles(s):
        return jnp.stack([model.base_laws[i](s) for i in range(3)])

    def omega(s):
        a, ad = jax.jvp(angles, (s,), (jnp.ones_like(s),))
        Rz = spatial.rot_z(a[2])
        Rzy = Rz @ spatial.rot_y(a[1])
        return ad[2] * jnp.array([0.0, 0.0, 1.0]) + ad[1] * Rz[:, 1] + ad[0] * Rzy[:, 0]

    a = angles(t)
    quat = spatial.quat_multiply(
        spatial.quat_multiply(_axis_quat(a[2], 2), _axis_quat(a[1], 1)), _axis_quat(a[0], 0)
    )
    w, wd = jax.jvp(omega, (t,), (jnp.ones_like(t),))
    return quat, w, wd


def impose_prescribed(model: Model, state: State):
    """Overwrite prescribed entries from their laws at ``state.t``.

    Returns ``(state, qdd, base_acc)``: the state with prescribed hinge angles and
    rates and prescribed/fixed base components set, the prescribed hinge
    accelerations (zero for free hinges) and the base generalized acceleration of
    the constrained components (zero for free ones).
    """
    state = State(*(jnp.asarray(x, dtype=float) for x in state))
    t = state.t
    n = model.n_bodies
    q, qd = state.q, state.qd
    qdd = jnp.zeros(n)
    presc = model.prescribed_hinges
    if presc:  # stack and select (no scatter: cheap under vmap)
        zero = jnp.zeros(3)
        vals = jnp.stack([jnp.stack(evaluate(model.laws[j], t)) if j in presc else zero for j in range(n)])
        mask = np.zeros(n, dtype=bool)
        mask[list(presc)] = True
        q = jnp.where(mask, vals[:, 0], q)
        qd = jnp.where(mask, vals[:, 1], qd)
        qdd = jnp.where(mask, vals[:, 2], qdd)

    pos, ori, vel = state.position, state.orientation, state.velocity
    acc = jnp.zeros(model.nv)
    na = 1 if model.dim == 2 else 3
    for i, mode in enumerate(model.base_mode):
        if mode == "free":
            continue
        if mode == "fixed":
            vel = vel.at[i].set(0.0)
            continue
        if model.dim == 3 and i < 3:
            continue  # rotations handled together below
        x, xd, xdd = evaluate(model.base_laws[i], t)
        if i < na:
            ori = x
        else:
            pos = pos.at[i - na].set(x)
        vel, acc = vel.at[i].set(xd), acc.at[i].set(xdd)
    if model.dim == 3 and model.base_mode[0] == "prescribed":
        ori, w, wd = _prescribed_rotation_3d(model, t)
        vel, acc = vel.at[:3].set(w), acc.at[:3].set(wd)
    return State(t, pos, ori, vel, q, qd), qdd, acc


def initial_state(
    model: Model, t0: float = 0.0, position=None, orientation=None, velocity=None, q=None, qd=None
) -> State:
    """A state at rest (unless given otherwise) with prescribed entries from their laws."""
    d, n, nv = model.dim, model.n_bodies, model.nv

    def arr(x, shape, name):
        if x is None:
            return jnp.zeros(shape)
        x = jnp.asarray(x, dtype=float)
        if x.shape != shape:
            raise ModelError(f"initial {name} must have shape {shape}, got {x.shape}")
        if not bool(jnp.all(jnp.isfinite(x))):
            raise ModelError(f"initial {name} must be finite")
        return x

    if orientation is None:
        ori = jnp.zeros(()) if d == 2 else jnp.array([1.0, 0.0, 0.0, 0.0])
    elif d == 2:
        ori = arr(orientation, (), "orientation")
    else:
        ori = arr(orientation, (4,), "orientation (quaternion w, x, y, z)")
        nrm = float(np.linalg.norm(np.asarray(ori)))
        if nrm == 0:
            raise ModelError("initial orientation quaternion is zero")
        ori = ori / nrm
    state = State(
        jnp.asarray(float(t0)),
        arr(position, (d,), "position"),
        ori,
        arr(velocity, (nv,), "velocity"),
        arr(q, (n,), "hinge angles q"),
        arr(qd, (n,), "hinge rates qd"),
    )
    return _imposed(model, state)


@jax.jit
def _imposed(model: Model, state: State) -> State:
    """:func:`impose_prescribed`'s state as one compiled program (op by op, each of the laws'
    small operations was compiled on its own)."""
    return impose_prescribed(model, state)[0]
