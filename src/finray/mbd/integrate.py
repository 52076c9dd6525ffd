"""Time integration of the tree: RK4 of the full state (eqs. 8, 14, 15).

:func:`state_derivative` is the right-hand side; :func:`rk4_step` a pure,
jit-able, vmap-able and differentiable step; :func:`simulate` loops with
``lax.scan`` and records :class:`Record` every ``steps_per_output`` steps.

External wrenches are either a constant array over the step (the fluid gives one
wrench per step) or a function ``wrench(model, state) -> (N, n)`` evaluated at
every Runge-Kutta stage (reduced-order fluid models, drag laws).
"""

from __future__ import annotations

from functools import partial
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from finray.mbd import spatial
from finray.mbd.dynamics import Dynamics, hybrid_dynamics, hybrid_dynamics_imposed
from finray.mbd.kinematics import centre_of_mass, forward_kinematics, kinetic_energy, momentum
from finray.mbd.model import Model
from finray.mbd.state import State, impose_prescribed

__all__ = ["state_derivative", "rk4_step", "simulate", "Record", "record"]


def _wrench(f_ext, model, state):
    if f_ext is None:
        return None
    if callable(f_ext):
        return f_ext(model, state)
    return f_ext


def state_derivative(model: Model, state: State, f_ext=None) -> tuple[State, Dynamics]:
    """Time derivative of the state, as a :class:`State` (with ``t`` rate 1)."""
    state, qdd, acc = impose_prescribed(model, state)
    dyn = hybrid_dynamics_imposed(model, state, qdd, acc, _wrench(f_ext, model, state))
    nu = state.velocity
    if model.dim == 2:
        ori_dot = nu[0]
        pos_dot = nu[1:]
    else:
        ori_dot = spatial.quat_rate(state.orientation, nu[:3])
        pos_dot = nu[3:]
    deriv = State(
        jnp.ones_like(state.t), pos_dot, ori_dot, dyn.base_acceleration, state.qd, dyn.qdd
    )
    return deriv, dyn


def _axpy(a, x: State, y: State) -> State:
    return jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)


def rk4_step(model: Model, state: State, dt, f_ext=None) -> State:
    """One classical Runge-Kutta step of size ``dt`` (eq. 15)."""
    k1, _ = state_derivative(model, state, f_ext)
    k2, _ = state_derivative(model, _axpy(dt / 2, k1, state), f_ext)
    k3, _ = state_derivative(model, _axpy(dt / 2, k2, state), f_ext)
    k4, _ = state_derivative(model, _axpy(dt, k3, state), f_ext)
    incr = jax.tree_util.tree_map(lambda a, b, c, d: (a + 2 * b + 2 * c + d) / 6.0, k1, k2, k3, k4)
    new = _axpy(dt, incr, state)
    if model.dim == 3:
        new = new._replace(orientation=new.orientation / jnp.linalg.norm(new.orientation))
    new, _, _ = impose_prescribed(model, new)
    return new


class Record(NamedTuple):
    """What :func:`simulate` stores at each output time."""

    state: State
    poses: Any  # (N, d+1, d+1)
    com: Any  # (d,)
    momentum: Any  # (n,) [angular about world origin; linear], world axes
    energy: Any  # ()
    torque: Any  # (N,) hinge torques
    base_acceleration: Any  # (n,)


def record(model: Model, state: State, f_ext=None) -> Record:
    state, _, _ = impose_prescribed(model, state)
    kin = forward_kinematics(model, state)
    dyn = hybrid_dynamics(model, state, _wrench(f_ext, model, state))
    return Record(
        state,
        kin.poses,
        centre_of_mass(model, kin),
        momentum(model, kin),
        kinetic_energy(model, kin),
        dyn.torque,
        dyn.base_acceleration,
    )


def simulate(
    model: Model,
    state: State,
    dt: float,
    n_outputs: int,
    steps_per_output: int = 1,
    f_ext: Callable | Any = None,
):
    """Integrate ``n_outputs * steps_per_output`` steps; returns ``(final, records)``.

    ``records`` is a :class:`Record` whose leaves have a leading axis of length
    ``n_outputs + 1`` (the initial state first). One jit-compiled ``lax.scan``;
    the compiled program is cached per model topology and chunk shape, so calling
    it again chunk after chunk does not recompile.
    """
    if callable(f_ext):
        return _run(model, state, jnp.asarray(dt, dtype=float), None, n_outputs, steps_per_output, f_ext)
    fx = None if f_ext is None else jnp.asarray(f_ext, dtype=float)
    return _run(model, state, jnp.asarray(dt, dtype=float), fx, n_outputs, steps_per_output, None)


@partial(jax.jit, static_argnums=(4, 5, 6))
def _run(model, state, dt, f_array, n_outputs, steps_per_output, wrench_fn):
    f_ext = wrench_fn if wrench_fn is not None else f_array

    def inner(s, _):
        return rk4_step(model, s, dt, f_ext), None

    def outer(s, _):
        s, _ = jax.lax.scan(inner, s, None, length=steps_per_output)
        return s, record(model, s, f_ext)

    first = record(model, state, f_ext)
    final, recs = jax.lax.scan(outer, state, None, length=n_outputs)
    recs = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, recs)
    return final, recs
