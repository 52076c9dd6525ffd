"""Generalised momentum projection: the tree's velocities from the fluid's momentum.

The coupling that is stable for neutrally buoyant bodies (Gazzola et al. 2011,
generalised to a tree in ``methods.md`` section 2.2) needs, once per fluid step,
the admissible velocities closest (in the kinetic-energy metric) to the momentum
the fluid carries inside each body's mask:

    minimise  sum_j  1/2 v_j^T I^W_j v_j - h_j^T v_j   over the free DoFs,

with ``v_j`` the twist of body ``j`` (prescribed hinge rates and prescribed base
components fixed), ``I^W_j`` the grid-integrated inertia of its mask and ``h_j``
the fluid momentum in it. Its normal equations have the structure of hybrid
dynamics with accelerations replaced by velocities and bias forces by momenta, so
they are solved by the same O(N) recursion (:func:`finray.mbd.dynamics.tree_solve`)
in impulse form. Passive springs and dampers, torque laws, gravity, buoyancy and
other external wrenches enter as impulses over ``dt`` (damping implicitly).
The actuator torque of a prescribed hinge is its constraint impulse divided by
``dt`` (``methods.md`` 3.3).

A density ratio ``r_j = rho_body / rho_fluid`` other than 1 uses the
internal-fluid correction ``I = r I^W``, ``p = -(h + (r - 1) I^W v_old)``.
Everything is in body axes about each body's origin, ``[angular; linear]``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from finray.mbd.dynamics import _body_wrenches, hinge_torques_applied, tree_solve
from finray.mbd.kinematics import base_velocity_map, forward_kinematics, hinge_subspaces
from finray.mbd.model import Model
from finray.mbd.spatial import mv
from finray.mbd.state import State, impose_prescribed

__all__ = ["Projection", "momentum_projection"]


class Projection(NamedTuple):
    velocity: Any  # (n,) new base velocity [omega; v_O], world axes
    qd: Any  # (N,) new hinge rates (prescribed as imposed, free from the projection)
    torque: Any  # (N,) actuator torque of prescribed hinges; applied torque of free ones
    base_force: Any  # (n,) generalised force of the base constraints over the step
    twists: Any  # (N, n) new body twists, body axes


def momentum_projection(model: Model, state: State, grid_inertia, grid_momentum, dt,
                        density_ratio=None, f_ext=None) -> Projection:
    """Project the mask momenta onto the tree's admissible velocities (see module doc).

    ``state`` gives the configuration (and, through its laws, the prescribed rates at
    ``state.t``); its free velocities are the previous ones (used for the damper, the
    density correction and nothing else). ``grid_inertia`` (N, n, n) and
    ``grid_momentum`` (N, n) are sums over each body's cells in its body axes.
    ``f_ext`` (N, n) world axes about the body origins, as in ``hybrid_dynamics``.
    """
    state, _, _ = impose_prescribed(model, state)
    kin = forward_kinematics(model, state)
    n, r = model.n_bodies, model.root
    S = hinge_subspaces(model)
    IW = jnp.asarray(grid_inertia)
    h = jnp.asarray(grid_momentum)
    impulse = dt * _body_wrenches(model, kin, f_ext)  # gravity, buoyancy, external
    if density_ratio is None:
        inertia, bias = IW, -(h + impulse)
    else:
        rr = jnp.asarray(density_ratio, dtype=float)[:, None]
        v_old = kin.v
        inertia = rr[:, :, None] * IW
        bias = -(h + impulse + (rr - 1.0) * jax.vmap(mv)(IW, v_old))
    # free hinges: spring and torque law explicit, damper implicit (D += dt c)
    tau = hinge_torques_applied(model, state) + model.damping * state.qd
    tau_free = dt * tau
    extra_D = dt * model.damping
    R0 = kin.poses[r, : model.dim, : model.dim]
    B = base_velocity_map(model, R0)
    zeros = jnp.zeros((n, model.nv))
    sol = tree_solve(model, kin.X, S, inertia, bias, zeros, tau_free, state.qd, B,
                     jnp.zeros(model.nv), state.velocity, extra_D=extra_D)
    free = jnp.asarray([model.is_free_hinge(j) for j in range(n)])
    torque = jnp.where(free, tau - model.damping * sol.qdd, sol.torque / dt)
    return Projection(sol.base_acceleration, sol.qdd, torque, sol.base_reaction / dt, sol.acceleration)
