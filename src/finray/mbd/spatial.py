"""Spatial algebra in 2D and 3D: poses, motion transforms, cross products, inertias.

Conventions (Featherstone, *Rigid Body Dynamics Algorithms*, 2008):

* spatial motion vectors are angular-first, ``v = [omega; v_O]`` (3D: 6 entries;
  2D: ``[omega_z; v_x; v_y]``, 3 entries), expressed in a body frame with ``v_O``
  the velocity of the material point at that frame's origin;
* spatial force vectors are ``f = [n_O; f]`` (moment about the origin first);
* ``X = motion_transform(T)`` with ``T`` the pose of frame B in frame A maps motion
  coordinates from A to B (``^B X_A``); forces map back with ``X.T``.

Dictionary to the reference paper (which orders twists linear-first, eq. 3):
the adjoint map ``Ad_{j g_i}`` is ``^j X_i``, the twist ``eta`` is ``v`` with its
halves swapped, and the inertia tensor of eq. 5 is ``spatial_inertia`` permuted.

Every function takes ``dim`` (2 or 3) where the shape cannot tell; poses are
homogeneous matrices of size ``dim + 1``.
"""

from __future__ import annotations

import jax.numpy as jnp


def motion_size(dim: int) -> int:
    """Number of components of a spatial vector: 3 in the plane, 6 in space."""
    return 3 if dim == 2 else 6


def skew(p):
    """3x3 matrix ``p^`` with ``p^ x = p x x``."""
    return jnp.array(
        [[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]], dtype=p.dtype
    )


def rot_x(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_2d(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s], [s, c]])


def pose(R, p):
    """Homogeneous matrix of a rotation ``R`` (dim x dim) and a translation ``p``."""
    dim = R.shape[0]
    top = jnp.concatenate([R, jnp.reshape(p, (dim, 1))], axis=1)
    bottom = jnp.concatenate([jnp.zeros((1, dim)), jnp.ones((1, 1))], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def pose_rotation(T):
    d = T.shape[0] - 1
    return T[:d, :d]


def pose_translation(T):
    d = T.shape[0] - 1
    return T[:d, d]


def hinge_pose(theta, dim: int):
    """Pose of a revolute hinge rotated by ``theta`` about its local z axis (eq. 2)."""
    R = rot_2d(theta) if dim == 2 else rot_z(theta)
    return pose(R, jnp.zeros(dim))


def pose_inverse(T):
    R, p = pose_rotation(T), pose_translation(T)
    return pose(R.T, -R.T @ p)


def motion_transform(T):
    """``^B X_A`` from the pose ``T`` of frame B expressed in frame A (eq. 3).

    3D: ``[[R^T, 0], [-R^T p^, R^T]]``; 2D: Featherstone's ``Xpln``.
    """
    dim = T.shape[0] - 1
    R, p = pose_rotation(T), pose_translation(T)
    Rt = R.T
    if dim == 2:
        top = jnp.array([[1.0, 0.0, 0.0]])
        col = mv(Rt, jnp.array([-p[1], p[0]]))
        bottom = jnp.concatenate([col[:, None], Rt], axis=1)
        return jnp.concatenate([top, bottom], axis=0)
    z = jnp.zeros((3, 3))
    top = jnp.concatenate([Rt, z], axis=1)
    bottom = jnp.concatenate([-mm(Rt, skew(p)), Rt], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def crm(v):
    """Spatial cross product for motion vectors, ``v x`` (Featherstone eq. 2.31)."""
    if v.shape[0] == 3:
        return jnp.array(
            [[0.0, 0.0, 0.0], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]], dtype=v.dtype
        )
    w, u = v[:3], v[3:]
    z = jnp.zeros((3, 3), dtype=v.dtype)
    return jnp.block([[skew(w), z], [skew(u), skew(w)]])


def crf(v):
    """Spatial cross product for force vectors, ``v x* = -(v x)^T``."""
    return -crm(v).T


def hinge_axis(dim: int):
    """Motion subspace of a revolute hinge about the local z axis."""
    if dim == 2:
        return jnp.array([1.0, 0.0, 0.0])
    return jnp.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


def spatial_inertia(mass, com, inertia_com):
    """Spatial inertia about the frame origin (eq. 5, angular-first).

    ``com`` is the centre of mass in the body frame, ``inertia_com`` the rotational
    inertia about the centre of mass (3x3 in 3D, a scalar ``I_zz`` in 2D).
    3D: ``[[I_c + m c^ c^T, m c^], [m c^T, m 1]]``.
    """
    mass = jnp.asarray(mass, dtype=float)
    com = jnp.asarray(com, dtype=float)
    if com.shape[0] == 2:
        cx, cy = com[0], com[1]
        izz = jnp.asarray(inertia_com, dtype=float).reshape(())
        return jnp.array(
            [
                [izz + mass * (cx**2 + cy**2), -mass * cy, mass * cx],
                [-mass * cy, mass, 0.0],
                [mass * cx, 0.0, mass],
            ]
        )
    C = skew(com)
    Ic = jnp.asarray(inertia_com, dtype=float)
    return jnp.block([[Ic + mass * C @ C.T, mass * C], [mass * C.T, mass * jnp.eye(3)]])


def world_axes_transform(R):
    """``blockdiag(R, R)``: rotates spatial vectors from body axes to world axes.

    It keeps the reference point (the body origin) and only changes the axes.
    In 2D the angular component is a scalar and stays unchanged.
    """
    dim = R.shape[0]
    n = motion_size(dim)
    out = jnp.zeros((n, n))
    if dim == 2:
        out = out.at[0, 0].set(1.0)
        return out.at[1:, 1:].set(R)
    out = out.at[:3, :3].set(R)
    return out.at[3:, 3:].set(R)


def cross2(a, b):
    """z component of the cross product of two planar vectors."""
    return a[0] * b[1] - a[1] * b[0]


def quat_to_rot(q):
    """Rotation matrix of a unit quaternion ``q = (w, x, y, z)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_multiply(a, b):
    """Hamilton product ``a * b`` of quaternions ``(w, x, y, z)``."""
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    w = aw * bw - jnp.dot(av, bv)
    v = aw * bv + bw * av + jnp.cross(av, bv)
    return jnp.concatenate([jnp.array([w]), v])


def quat_rate(q, omega_world):
    """Time derivative of a unit quaternion for a world-frame angular velocity."""
    return 0.5 * quat_multiply(jnp.concatenate([jnp.zeros(1), omega_world]), q)


def rot_to_quat(R):
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix (Shepperd's method).

    Host-side helper (NumPy-like branching on values): use it for set-up, not in a step.
    """
    import numpy as np

    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q) * (1.0 if q[0] >= 0 else -1.0)


def mdh_pose(alpha=0.0, d=0.0, q=0.0, r=0.0):
    """Modified Denavit-Hartenberg placement, eq. 1 (Khalil-Kleinfinger).

    ``rot(x, alpha) trans(x, d) rot(z, q) trans(z, r)``, returned as the two
    constant halves around the hinge rotation of eq. 2:
    ``(rot(x, alpha) trans(x, d) rot(z, q), trans(z, r))``.
    """
    P = pose(rot_x(alpha), jnp.zeros(3)) @ pose(jnp.eye(3), jnp.array([d, 0.0, 0.0]))
    P = P @ pose(rot_z(q), jnp.zeros(3))
    Q = pose(jnp.eye(3), jnp.array([0.0, 0.0, r]))
    return P, Q


# Small dense products written as broadcast-multiply-sum: XLA fuses them into one
# loop instead of calling a matrix kernel per 6x6 product, which is what dominates the
# cost of a tree recursion on the CPU.


def mv(A, x):
    """``A @ x`` for a small matrix (batched over leading axes)."""
    return jnp.sum(A * x[..., None, :], axis=-1)


def mtv(A, x):
    """``A.T @ x``."""
    return jnp.sum(A * x[..., :, None], axis=-2)


def mm(A, B):
    """``A @ B``."""
    return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)


def congruence(X, I):
    """``X.T @ I @ X`` (an inertia carried across a joint)."""
    return mm(jnp.swapaxes(X, -1, -2), mm(I, X))


def spd_solve(M, b):
    """Solve ``M x = b`` for a small symmetric positive definite ``M`` (unrolled Cholesky).

    Written with scalar operations so that it fuses and vectorises under ``vmap``
    (a batched LAPACK call per 6x6 system is far slower on the CPU).
    """
    n = M.shape[-1]
    L = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = M[..., i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = jnp.sqrt(s) if i == j else s / L[j][j]
    y = [None] * n
    for i in range(n):
        s = b[..., i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return jnp.stack(x, axis=-1)
