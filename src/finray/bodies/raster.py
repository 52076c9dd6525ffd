"""Bodies on the grid: masks and solid velocities from MBD poses and twists.

For every body with a shape: the signed distance at the cell centres (in the body
frame) gives the smoothed mask; the solid velocity on the faces is the rigid
velocity of the body ``v_O + omega x (x - p)`` plus its deformation velocity
rotated to world axes. The fluid layer receives :class:`finray.fluid.immersed.Bodies`
and knows nothing about the tree.

The fields are evaluated on the whole grid (simple and exact); restricting them to
each body's bounding box is left for later.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

import jax.numpy as jnp

from finray.fluid import immersed
from finray.fluid.grid import Grid

__all__ = ["BodyFields", "rasterize", "solid_velocity"]


class BodyFields(NamedTuple):
    bodies: Any  # immersed.Bodies (only the bodies with a shape, in model order)
    deformation: tuple  # per axis (nb, *face_shape): deformation part of the solid velocity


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


def _deformation(shape, q, t, R, d):
    vel = getattr(shape, "velocity", None)
    if vel is None:
        return None
    u_body = vel(q, t)  # (..., d) body axes
    return jnp.einsum("ij,...j->...i", R, u_body)


def solid_velocity(grid: Grid, shapes: Sequence, poses, twists, t, dtype=None):
    """Face velocities (per axis, stacked over shaped bodies) and their deformation parts."""
    d = grid.ndim
    dtype = dtype or grid.dtype
    idx = [j for j, s in enumerate(shapes) if s is not None]
    comps, defs = [], []
    for a in range(d):
        x = grid.face_centers(a)
        ca, da = [], []
        for j in idx:
            T = poses[j]
            p = T[:d, d]
            w, v = twists[j][: (1 if d == 2 else 3)], twists[j][(1 if d == 2 else 3):]
            r = [x[b] - p[b] for b in range(d)]
            if d == 2:
                rig = v[a] + (-w[0] * r[1] if a == 0 else w[0] * r[0])
            else:
                b_, e_ = (a + 1) % 3, (a + 2) % 3
                rig = v[a] + w[b_] * r[e_] - w[e_] * r[b_]
            ud = _deformation(shapes[j], _to_body(x, T, d), t, T[:d, :d], d)
            dd = jnp.zeros_like(rig) if ud is None else ud[..., a]
            ca.append((rig + dd).astype(dtype))
            da.append(dd.astype(dtype))
        comps.append(jnp.stack(ca))
        defs.append(jnp.stack(da))
    return tuple(comps), tuple(defs)


def rasterize(grid: Grid, shapes: Sequence, poses, twists, t, width: float = 1.0) -> BodyFields:
    """Masks at the cell centres and solid velocities on the faces for all shaped bodies.

    ``poses`` (N, d+1, d+1) and ``twists`` (N, n) world axes ``[omega; v_O]`` from the MBD
    (:func:`finray.mbd.world_twists`); ``shapes[j]`` is a shape in body ``j``'s frame or
    ``None`` (a virtual body the fluid does not see).
    """
    d = grid.ndim
    xc = grid.cell_centers()
    idx = [j for j, s in enumerate(shapes) if s is not None]
    chis = [immersed.mask_from_sdf(_sdf(shapes[j], _to_body(xc, poses[j], d), t), grid.h, width,
                                   grid.dtype) for j in idx]
    vel, defs = solid_velocity(grid, shapes, poses, twists, t)
    centers = jnp.stack([poses[j][:d, d] for j in idx]).astype(grid.dtype)
    return BodyFields(immersed.Bodies(jnp.stack(chis), vel, centers), defs)
