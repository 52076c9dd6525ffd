"""Hybrid dynamics of the floating tree (eqs. 4-7) and inverse dynamics.

:func:`hybrid_dynamics` is the Khalil / Boyer-Porez algorithm written with
Featherstone's spatial vectors (``methods.md`` sections 1.2-1.3; Featherstone,
RBDA 2008, section 9.2):

1. forward pass of velocities (eq. 11) and velocity-product accelerations
   ``c_j = v_j x S_j qd_j`` (Boyer's ``zeta_j`` without the ``qdd`` term);
2. backward pass: prescribed hinges accumulate the *composite* inertia
   ``M*_a += Ad^T M*_j Ad`` and bias ``beta*_a += Ad^T (M*_j (S qdd_j + c_j) + beta*_j)``
   (eq. 6, with ``beta_j - F_ext,j`` of eq. 4); free (passive or torque-driven)
   hinges are projected out as in the articulated-body algorithm;
3. base acceleration ``eta_dot_0 = -(M*_0)^{-1} beta*_0`` (eq. 7), generalised to
   base DoFs that are partly prescribed or fixed in world axes: the constrained
   rows are replaced by their known accelerations and the reaction is returned;
4. forward pass of accelerations, free-hinge accelerations and the actuator
   torque of every prescribed hinge ``tau_j = S_j^T (M*_j a_j + beta*_j)``.

External wrenches ``f_ext`` are given per body in **world axes about the body
origin**, ``[moment; force]`` (2D: ``[m_z, f_x, f_y]``); gravity and buoyancy are
added from the model.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from finray.mbd import spatial
from finray.mbd.spatial import congruence, mtv, mv

from finray.mbd.kinematics import (
    base_velocity_map,
    forward_kinematics,
    hinge_subspaces,
)
from finray.mbd.model import Model
from finray.mbd.state import State, impose_prescribed

__all__ = [
    "Dynamics",
    "hybrid_dynamics",
    "inverse_dynamics",
    "gravity_wrenches",
    "hinge_torques_applied",
    "base_bias_acceleration",
    "tree_solve",
]


class Dynamics(NamedTuple):
    base_acceleration: Any  # (n,) d/dt of the base [omega; v_O] in world axes
    qdd: Any  # (N,) hinge accelerations (prescribed and free)
    torque: Any  # (N,) hinge torques: actuator torque (prescribed) or applied torque (free)
    base_reaction: Any  # (n,) generalised force of the base constraints, world axes
    acceleration: Any  # (N, n) spatial acceleration of every body, body axes
    joint_wrench: Any  # (N, n) wrench transmitted by each hinge to its subtree, body axes


def gravity_wrenches(model: Model, poses):
    """Weight at the centre of mass and buoyancy at the centre of buoyancy.

    World axes, moment about each body origin: ``(R c) x (m g) - (R b) x (rho V g)``.
    """
    d = model.dim
    g = model.gravity

    def one(T, m, vol, com, cob):
        R = T[:d, :d]
        w = m * g
        b = -model.fluid_density * vol * g
        rc, rb = R @ com, R @ cob
        if d == 2:
            mom = spatial.cross2(rc, w) + spatial.cross2(rb, b)
            return jnp.concatenate([jnp.array([mom]), w + b])
        return jnp.concatenate([jnp.cross(rc, w) + jnp.cross(rb, b), w + b])

    return jax.vmap(one)(poses, model.mass, model.volume, model.com, model.cob)


def hinge_torques_applied(model: Model, state: State):
    """Torque on every free hinge: spring, damper and torque law (zero elsewhere)."""
    tau = jnp.zeros(model.n_bodies)
    for j in model.free_hinges:
        q, qd = state.q[j], state.qd[j]
        t = -model.stiffness[j] * (q - model.rest_angle[j]) - model.damping[j] * qd
        t = t + model.torque_laws[j](state.t, q, qd)
        tau = tau.at[j].set(t)
    return tau


def base_bias_acceleration(model: Model, R, nu):
    """``c_0 = dB/dt nu``: body-axes base acceleration at zero ``d nu / dt``."""
    v0 = base_velocity_map(model, R) @ nu
    if model.dim == 2:
        w, vx, vy = v0[0], v0[1], v0[2]
        return jnp.array([0.0, w * vy, -w * vx])
    return jnp.concatenate([jnp.zeros(3), -jnp.cross(v0[:3], v0[3:])])


def _body_wrenches(model: Model, kin, f_ext):
    """External plus gravity wrenches in body axes about each body origin."""
    d = model.dim
    fw = gravity_wrenches(model, kin.poses)
    if f_ext is not None:
        fw = fw + jnp.asarray(f_ext, dtype=float)
    Rs = kin.poses[:, :d, :d]
    return jax.vmap(lambda R, f: mtv(spatial.world_axes_transform(R), f))(Rs, fw)


def hybrid_dynamics(model: Model, state: State, f_ext=None) -> Dynamics:
    """Base and free-hinge accelerations, and actuator torques (eqs. 4-7, 11).

    ``f_ext``: (N, n) external wrench per body, world axes, about the body origin.
    Prescribed entries of ``state`` are imposed from their laws first.
    """
    state, qdd_presc, base_acc_presc = impose_prescribed(model, state)
    return hybrid_dynamics_imposed(model, state, qdd_presc, base_acc_presc, f_ext)


def hybrid_dynamics_imposed(model: Model, state: State, qdd_presc, base_acc_presc, f_ext=None) -> Dynamics:
    """:func:`hybrid_dynamics` for a state whose prescribed entries are already imposed."""
    kin = forward_kinematics(model, state)
    r = model.root
    fb = _body_wrenches(model, kin, f_ext)
    tau_free = hinge_torques_applied(model, state)

    S = hinge_subspaces(model)

    def local(I, v, Sj, qdj, f):  # per-body terms, all bodies at once
        return mv(spatial.crm(v), Sj * qdj), mv(spatial.crf(v), mv(I, v)) - f  # beta_j - F_ext (eq. 4)

    c_all, p_all = jax.vmap(local)(model.inertia, kin.v, S, state.qd, fb)
    R0 = kin.poses[r, : model.dim, : model.dim]
    B = base_velocity_map(model, R0)
    c0 = base_bias_acceleration(model, R0, state.velocity)
    return tree_solve(model, kin.X, S, model.inertia, p_all, c_all, tau_free, qdd_presc,
                      B, c0, base_acc_presc)


def tree_solve(model: Model, X, S, inertia, bias, c, tau_free, known, B, c0, base_known,
               extra_D=None) -> Dynamics:
    """The O(N) hybrid recursion shared by dynamics and momentum projection.

    Solves ``f_j = I_j a_j + p_j`` on the tree with ``a_j = X_j a_a + c_j + S_j x_j``:
    ``x_j`` known (``known``) on prescribed hinges, ``S_j^T f_j = tau_free_j`` on free
    hinges, and the base ``a_0 = B xi + c0`` with ``xi`` known on its constrained
    components and ``B^T f_0 = 0`` on its free ones. In acceleration form (eqs. 4-7)
    ``I`` is the body inertia and ``p`` the bias wrench; in impulse form
    (``methods.md`` 2.2) ``I`` is the grid-integrated inertia, ``p = -h`` the mask
    momentum, ``c = 0`` and the unknowns are velocities. ``extra_D`` adds to the
    articulated hinge inertia (implicit damper/spring terms).
    """
    n, r = model.n_bodies, model.root
    IA = [inertia[j] for j in range(n)]
    pA = [bias[j] for j in range(n)]

    U, D, u = {}, {}, {}
    for j in reversed(model.order[1:]):  # backward recursion (eq. 6)
        a = model.parent[j]
        if model.is_free_hinge(j):
            U[j] = mv(IA[j], S[j])
            D[j] = jnp.sum(S[j] * U[j]) + (0.0 if extra_D is None else extra_D[j])
            u[j] = tau_free[j] - jnp.sum(S[j] * pA[j])
            Ia = IA[j] - U[j][:, None] * U[j][None, :] / D[j]
            pa = pA[j] + mv(Ia, c[j]) + U[j] * (u[j] / D[j])
        else:
            Ia = IA[j]
            pa = pA[j] + mv(IA[j], c[j] + S[j] * known[j])
        Xj = X[j]
        IA[a] = IA[a] + congruence(Xj, Ia)
        pA[a] = pA[a] + mtv(Xj, pa)

    # base (eq. 7), in world-axes generalised coordinates xi with a_0 = B xi + c0
    M = B.T @ IA[r] @ B
    b = B.T @ (IA[r] @ c0 + pA[r])
    free = np.asarray(model.free_base_dofs, dtype=int)
    cons = np.asarray(model.constrained_base_dofs, dtype=int)
    if len(cons) == 0:  # fully free base: eq. 7 as it stands
        xi = spatial.spd_solve(M, -b)
        reaction = jnp.zeros_like(b)
    else:
        xi = base_known
        if len(free):
            rhs = -b[free] - M[np.ix_(free, cons)] @ base_known[cons]
            sol = spatial.spd_solve(M[np.ix_(free, free)], rhs)
            pos = {int(i): k for k, i in enumerate(free)}
            xi = jnp.stack([sol[pos[i]] if i in pos else base_known[i] for i in range(model.nv)])
        reaction = M @ xi + b
        free_mask = np.zeros(model.nv, dtype=bool)
        free_mask[free] = True
        reaction = jnp.where(free_mask, 0.0, reaction)

    acc = [None] * n
    acc[r] = B @ xi + c0
    x = [known[j] for j in range(n)]
    tau = [tau_free[j] for j in range(n)]
    wrench = [None] * n
    wrench[r] = IA[r] @ acc[r] + pA[r]
    for j in model.order[1:]:  # forward recursion
        ap = mv(X[j], acc[model.parent[j]]) + c[j]
        if model.is_free_hinge(j):
            x[j] = (u[j] - jnp.sum(U[j] * ap)) / D[j]
        acc[j] = ap + S[j] * x[j]
        wrench[j] = mv(IA[j], acc[j]) + pA[j]
        if not model.is_free_hinge(j):
            tau[j] = jnp.sum(S[j] * wrench[j])
    return Dynamics(xi, jnp.stack(x), jnp.stack(tau), reaction, jnp.stack(acc), jnp.stack(wrench))


def inverse_dynamics(model: Model, state: State, base_acceleration, qdd, f_ext=None):
    """Recursive Newton-Euler: the forces that produce given accelerations.

    Returns ``(base_force, tau)``: the generalised force (world axes, conjugate to
    ``nu``) that must act on the base and the torque at every hinge, for the state
    as given (nothing is imposed) and accelerations ``d nu/dt`` and ``qdd``.
    """
    kin = forward_kinematics(model, state)
    n, r = model.n_bodies, model.root
    fb = _body_wrenches(model, kin, f_ext)
    R0 = kin.poses[r, : model.dim, : model.dim]
    B = base_velocity_map(model, R0)
    acc = [None] * n
    f = [None] * n
    S = hinge_subspaces(model)
    acc[r] = B @ base_acceleration + base_bias_acceleration(model, R0, state.velocity)
    for j in model.order:
        if j != r:
            vj = kin.v[j]
            acc[j] = (
                kin.X[j] @ acc[model.parent[j]]
                + spatial.crm(vj) @ (S[j] * state.qd[j])
                + S[j] * qdd[j]
            )
        vj = kin.v[j]
        f[j] = model.inertia[j] @ acc[j] + spatial.crf(vj) @ (model.inertia[j] @ vj) - fb[j]
    tau = jnp.zeros(n)
    for j in reversed(model.order[1:]):
        tau = tau.at[j].set(S[j] @ f[j])
        a = model.parent[j]
        f[a] = f[a] + kin.X[j].T @ f[j]
    return B.T @ f[r], tau
