"""Random trees for the oracle tests (planar and spatial), and their Pinocchio twin."""

from __future__ import annotations

import numpy as np

from finray.mbd import inertia, spatial
from finray.mbd.model import Hinge, build_model, Body
from finray.mbd.motion import ConstantTorque, Sinusoid


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return np.asarray(spatial.quat_to_rot(q)), q


def random_pose(rng, dim, scale=0.5):
    if dim == 2:
        R = np.asarray(spatial.rot_2d(rng.uniform(-np.pi, np.pi)))
    else:
        R, _ = random_rotation(rng)
    return np.asarray(spatial.pose(R, rng.normal(scale=scale, size=dim)))


def random_mass(rng, dim, name):
    m = rng.uniform(0.2, 2.0)
    com = rng.normal(scale=0.3, size=dim)
    if dim == 2:
        return inertia.direct(m, com, m * rng.uniform(0.01, 0.3))
    # principal moments of a random box: always physical
    a, b, c = rng.uniform(0.1, 1.0, size=3)
    R, _ = random_rotation(rng)
    Ip = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return inertia.direct(m, com, R @ Ip @ R.T)


def random_tree(rng, dim, n, modes=("prescribed", "passive", "torque"), gravity=True):
    """A random tree with labels permuted (parents need not come first)."""
    topo_parent = [-1] + [int(rng.integers(0, j)) for j in range(1, n)]
    perm = rng.permutation(n)  # label of topological node k is perm[k]
    parent = [0] * n
    for k in range(n):
        parent[perm[k]] = -1 if topo_parent[k] == -1 else int(perm[topo_parent[k]])
    bodies, hinges = [], []
    for j in range(n):
        bodies.append(Body(f"b{j}", random_mass(rng, dim, f"b{j}")))
        if parent[j] == -1:
            hinges.append(None)
            continue
        mode = modes[int(rng.integers(0, len(modes)))]
        kw = dict(parent_pose=random_pose(rng, dim), child_pose=random_pose(rng, dim), mode=mode)
        if mode == "prescribed":
            kw["law"] = Sinusoid(rng.uniform(0.2, 1.5), rng.uniform(0.5, 3.0), rng.uniform(0, 6), rng.normal())
        elif mode == "passive":
            kw.update(stiffness=rng.uniform(0, 5), damping=rng.uniform(0, 1), rest_angle=rng.normal())
        else:
            kw.update(torque=ConstantTorque(rng.normal()), damping=rng.uniform(0, 0.5))
        hinges.append(Hinge(**kw))
    g = rng.normal(size=dim) * 3 if gravity else None
    return build_model(bodies, parent, hinges, dim=dim, gravity=g)


def pinocchio_twin(model):
    """The same tree in Pinocchio: free-flyer (3D) or planar (2D) root, RZ hinges."""
    import pinocchio as pin

    d = model.dim
    pm = pin.Model()
    pm.gravity = pin.Motion(np.concatenate([_lift(np.asarray(model.gravity), d), np.zeros(3)]))
    jid = {}

    def se3(T):
        T = np.asarray(T)
        if d == 2:
            M = np.eye(4)
            M[:2, :2] = T[:2, :2]
            M[:2, 3] = T[:2, 2]
            return pin.SE3(M[:3, :3], M[:3, 3])
        return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())

    def body_inertia(j):
        m = float(model.mass[j])
        com = _lift(np.asarray(model.com[j]), d)
        I6 = np.asarray(model.inertia[j])
        if d == 2:
            izz = I6[0, 0] - m * (com[0] ** 2 + com[1] ** 2)
            Ic = np.diag([1e-3, 1e-3, izz])  # out-of-plane moments never act in a planar motion
        else:
            C = np.asarray(spatial.skew(com))
            Ic = I6[:3, :3] - m * C @ C.T
        return pin.Inertia(m, com, Ic)

    r = model.root
    root_joint = pin.JointModelPlanar() if d == 2 else pin.JointModelFreeFlyer()
    jid[r] = pm.addJoint(0, root_joint, pin.SE3.Identity(), "root")
    pm.appendBodyToJoint(jid[r], body_inertia(r), pin.SE3.Identity())
    # Pinocchio needs every subtree contiguous in its joint order: depth-first
    dfs, stack = [], [r]
    while stack:
        k = stack.pop()
        dfs.append(k)
        stack.extend(reversed(model.children(k)))
    for j in dfs[1:]:
        a = model.parent[j]
        place = se3(model.child_pose[a]) * se3(model.parent_pose[j]) if a != r else se3(model.parent_pose[j])
        jid[j] = pm.addJoint(jid[a], pin.JointModelRZ(), place, f"h{j}")
        Qj = se3(model.child_pose[j])
        pm.appendBodyToJoint(jid[j], Qj.act(body_inertia(j)), pin.SE3.Identity())
    return pm, jid


def _lift(x, d):
    return np.concatenate([x, [0.0]]) if d == 2 else x
