"""Bodies on the grid: masks and solid velocities from MBD poses and twists.

For every body with a shape, the signed distance at the cell centres (in the body
frame) gives its smoothed mask; the union mask is their maximum and every cell and
face belongs to the body with the largest mask there (CUP2D's ownership rule,
``methods.md`` 2.2 pitfall 2). The solid velocity on a face is the rigid velocity of
its owner, ``v_O + omega x (x - p)``, plus the owner's deformation velocity rotated to
world axes: one gather per face, whatever the number of bodies. The fluid layer
receives an :class:`finray.fluid.immersed.Union` and knows nothing about the tree.

Masks are evaluated on the whole grid; restricting them to each body's bounding box
is left for later.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp

from finray.fluid import immersed
from finray.fluid.grid import Grid, divergence, face_average

__all__ = ["body_masks", "union_of", "owner_velocity", "divergence_target"]


def _to_body(points, T, d):
    """World points (d arrays) to body-frame coordinates (..., d)."""
    R, p = T[:d, :d], T[:d, d]
    X = jnp.stack([points[a] - p[a] for a in range(d)], axis=-1)
    return jnp.einsum("...i,ij->...j", X, R)  # R^T (x - p)


def _sdf(shape, q, t):
    try:
        return shape.sdf(q, t)
    except TypeError:
        return shape.sdf(q)


def body_masks(grid: Grid, shapes: Sequence, poses, t, width: float = 1.0):
    """Masks (nb, *cells) of the shaped bodies (``shapes[j] is None``: not seen by the fluid)."""
    d = grid.ndim
    xc = grid.cell_centers()
    return jnp.stack([immersed.mask_from_sdf(_sdf(s, _to_body(xc, poses[j], d), t), grid.h, width, grid.dtype)
                      for j, s in enumerate(shapes) if s is not None])


def union_of(grid: Grid, chi, us_face=None) -> immersed.Union:
    """Union mask, ownership of cells and faces (``us_face`` filled in later per stage)."""
    cf, of = [], []
    for a in range(grid.ndim):
        fa = jax.vmap(lambda c: face_average(c, a, grid))(chi)
        of.append(jnp.argmax(fa, axis=0))
        cf.append(jnp.max(fa, axis=0))
    us = us_face if us_face is not None else tuple(jnp.zeros_like(c) for c in cf)
    return immersed.Union(jnp.max(chi, axis=0), jnp.argmax(chi, axis=0), tuple(cf), tuple(us), tuple(of))


def owner_velocity(grid: Grid, shapes: Sequence, un: immersed.Union, poses, twists, t):
    """Solid velocity on every face from its owner's twist, and the deformation part.

    ``poses`` (N, d+1, d+1) and ``twists`` (N, n) world axes ``[omega; v_O]`` of all bodies;
    only the shaped ones own faces (owner index = rank among shaped bodies).
    """
    d = grid.ndim
    na = 1 if d == 2 else 3
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    P = jnp.stack([poses[j][:d, d] for j in shaped])  # (nb, d)
    W = jnp.stack([twists[j][:na] for j in shaped])  # (nb, na)
    V = jnp.stack([twists[j][na:] for j in shaped])  # (nb, d)
    us, ud = [], []
    for a in range(d):
        x = grid.face_centers(a)
        o = un.owner_face[a]
        r = [x[b] - P[o, b] for b in range(d)]
        if d == 2:
            rig = V[o, a] + (-W[o, 0] * r[1] if a == 0 else W[o, 0] * r[0])
        else:
            b_, e_ = (a + 1) % 3, (a + 2) % 3
            rig = V[o, a] + W[o, b_] * r[e_] - W[o, e_] * r[b_]
        dfm = jnp.zeros_like(rig)
        for k, j in enumerate(shaped):
            vel = getattr(shapes[j], "velocity", None)
            if vel is None:
                continue
            T = poses[j]
            u_body = vel(_to_body(x, T, d), t)
            u_world = jnp.einsum("j,...j->...", T[a, :d], u_body)  # row a of R
            dfm = jnp.where(o == k, u_world, dfm)
        us.append((rig + dfm).astype(grid.dtype))
        ud.append(dfm.astype(grid.dtype))
    return tuple(us), tuple(ud)


def divergence_target(grid: Grid, un: immersed.Union, nb: int):
    """Poisson source ``chi div u_s`` of the union solid velocity, per-body compatible.

    Includes the divergence of the deformation velocity and of any velocity jump between
    neighbouring bodies (``methods.md`` 2.2 pitfall 3); each body's part is shifted by a
    constant times its mask so that it integrates to zero over the body (CUP3D).
    """
    div = divergence(un.us_face, grid)
    ids = jnp.arange(nb).reshape((nb,) + (1,) * grid.ndim)
    w = jnp.where((un.owner[None] == ids) & (un.chi[None] > 0), un.chi[None], 0.0)
    axes = tuple(range(1, grid.ndim + 1))
    s = w * div[None]
    corr = jnp.sum(s, axis=axes) / jnp.maximum(jnp.sum(w, axis=axes), 1e-30)
    return jnp.sum(s - corr.reshape((nb,) + (1,) * grid.ndim) * w, axis=0)
