"""Choosing another reference body for the same mechanism.

The dynamics of a tree does not depend on which body is B0 (section 2.1.1): this
module rebuilds a model with another root so that tests can check it.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.mbd import spatial
from finray.mbd.kinematics import forward_kinematics, world_twists
from finray.mbd.model import Model, _topological_order
from finray.mbd.motion import Constant, ConstantTorque, NegatedTorque, Scaled
from finray.mbd.state import State, initial_state

__all__ = ["reroot", "rerooted_state"]


def _path_to_root(model: Model, j: int) -> list[int]:
    path = [j]
    while model.parent[path[-1]] != -1:
        path.append(model.parent[path[-1]])
    return path


def reroot(model: Model, new_root) -> Model:
    j_new = model.index(new_root) if isinstance(new_root, str) else int(new_root)
    if any(m != "free" for m in model.base_mode):
        raise ModelError("rerooting needs a model whose base DoFs are all free")
    path = _path_to_root(model, j_new)
    parent = list(model.parent)
    P = np.array(model.parent_pose)
    Q = np.array(model.child_pose)
    k, c, rest = np.array(model.stiffness), np.array(model.damping), np.array(model.rest_angle)
    laws, tlaws, modes = list(model.laws), list(model.torque_laws), list(model.hinge_mode)
    old = (P.copy(), Q.copy(), k.copy(), c.copy(), rest.copy(), list(laws), list(tlaws), list(modes))
    for child, par in zip(path[:-1], path[1:]):
        oP, oQ, ok, oc, orest, olaws, otl, omodes = old
        parent[par] = child
        P[par] = np.asarray(spatial.pose_inverse(jnp.asarray(oQ[child])))
        Q[par] = np.asarray(spatial.pose_inverse(jnp.asarray(oP[child])))
        k[par], c[par], rest[par] = ok[child], oc[child], -orest[child]
        laws[par] = Scaled(olaws[child], -1.0)
        tlaws[par] = NegatedTorque(otl[child])
        modes[par] = omodes[child]
    parent[j_new] = -1
    eye = np.eye(model.dim + 1)
    P[j_new], Q[j_new] = eye, eye
    k[j_new] = c[j_new] = rest[j_new] = 0.0
    laws[j_new], tlaws[j_new], modes[j_new] = Constant(0.0), ConstantTorque(0.0), "root"
    order = _topological_order(parent, model.names)
    return model.replace(
        parent_pose=jnp.asarray(P), child_pose=jnp.asarray(Q), stiffness=jnp.asarray(k),
        damping=jnp.asarray(c), rest_angle=jnp.asarray(rest), laws=tuple(laws),
        torque_laws=tuple(tlaws), parent=tuple(parent), order=order, hinge_mode=tuple(modes),
    )


def rerooted_state(old: Model, new: Model, state: State) -> State:
    """The state of ``new`` (from :func:`reroot`) describing the same configuration."""
    kin = forward_kinematics(old, state)
    tw = world_twists(old, kin)
    r = new.root
    T = np.asarray(kin.poses[r])
    d = old.dim
    if d == 2:
        ori = float(np.arctan2(T[1, 0], T[0, 0]))
    else:
        ori = spatial.rot_to_quat(T[:3, :3])
    q, qd = np.array(state.q), np.array(state.qd)
    nq, nqd = q.copy(), qd.copy()
    path = _path_to_root(old, r)
    for child, par in zip(path[:-1], path[1:]):
        nq[par], nqd[par] = -q[child], -qd[child]
    nq[r] = nqd[r] = 0.0
    return initial_state(
        new, float(state.t), position=T[:d, d], orientation=ori, velocity=np.asarray(tw[r]), q=nq, qd=nqd
    )
