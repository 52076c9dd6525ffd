"""Body shapes as signed-distance functions in the body frame (negative inside).

Each shape is a frozen pytree with ``sdf(points)`` for points of shape (..., d)
(pure JAX, differentiable) and ``bounds()`` giving its body-frame bounding box
``(lo, hi)`` on the host. Shapes combine with :class:`Union` and are placed in a
body frame with :class:`Placed`. The mask the fluid sees is a smoothed Heaviside
of ``-sdf / h`` (built in the fluid layer), so distances need to be accurate only
within a few cells of the surface; where a closed form is not exact everywhere
(ellipse, ellipsoid) the first-order approximation used is exact on the surface
and its gradient has unit length there.

Shapes for the reference paper's swimmers: ellipses (case 1), the tapered segment
with round ends centred on its hinges (case 2, eq. 18; round ends make the
relative velocity across a joint tangential, ``methods.md`` pitfall 3), boxes,
wedges and thin plates (cases 3-4).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.pytrees import pytree_dataclass

__all__ = [
    "Shape", "Circle", "Ellipse", "Ellipsoid", "Box", "TaperedCapsule", "Polygon", "Extruded",
    "Union", "Placed", "naca_outline", "wedge", "deforms",
]


_shape = pytree_dataclass


class Shape:
    """A signed distance ``sdf(p)`` in the shape's frame and its box ``bounds()``.

    A shape whose distance is exact may also give ``bounding_ball() -> (centre, radius)``, a
    ball holding it that is tighter than the one through the corners of its box (circle,
    tapered capsule); it sizes the body's window on the grid (``finray.bodies.window``), whose
    margin of cells assumes an exact distance. Others, the ellipse among them (its first-order
    distance reaches further near its tips), are given the box's ball.
    """

    dim: int = 2

    def sdf(self, p):  # pragma: no cover - abstract
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __or__(self, other: "Shape") -> "Shape":
        return Union((self, other))


def deforms(shape) -> bool:
    """Whether ``shape`` deforms: it has a deformation velocity ``velocity(p, t)`` in its own
    frame (:class:`finray.bodies.deform.FinRays`); rigid shapes and ``None`` (no shape) do not."""
    return getattr(shape, "velocity", None) is not None


def concrete(*values) -> bool:
    """True when every value is a concrete number or array (not a tracer or placeholder).

    Pytree unflattening rebuilds shapes from traced or placeholder leaves; validation
    runs only when the values are real.
    """
    for v in values:
        if isinstance(v, jax.core.Tracer):
            return False
        if not isinstance(v, (int, float, np.ndarray, np.generic, jax.Array, list, tuple)):
            return False
    return True


def _positive(value, name, where):
    if not concrete(value):
        return
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ModelError(f"{where}: {name} must be positive, got {value}")


@_shape
class Circle(Shape):
    radius: Any

    def __post_init__(self):
        _positive(self.radius, "radius", "circle")

    def sdf(self, p):
        return _norm(p) - self.radius

    def bounds(self):
        r = float(self.radius)
        return -np.full(2, r), np.full(2, r)

    def bounding_ball(self):
        return np.zeros(2), float(self.radius)


@_shape
class Ellipse(Shape):
    """Ellipse (2D) of full ``length`` along x and ``width`` along y, centred."""

    length: Any
    width: Any

    def __post_init__(self):
        _positive(self.length, "length", "ellipse")
        _positive(self.width, "width", "ellipse")

    def sdf(self, p):
        r = jnp.array([self.length, self.width]) / 2
        return _ellipsoid_sdf(p, r)

    def bounds(self):
        r = np.array([self.length, self.width], dtype=float) / 2
        return -r, r


@_shape
class Ellipsoid(Shape):
    """Ellipsoid with semi-axes ``a, b, c`` along x, y, z."""

    a: Any
    b: Any
    c: Any
    dim = 3

    def __post_init__(self):
        for n in ("a", "b", "c"):
            _positive(getattr(self, n), n, "ellipsoid")

    def sdf(self, p):
        return _ellipsoid_sdf(p, jnp.array([self.a, self.b, self.c]))

    def bounds(self):
        r = np.array([self.a, self.b, self.c], dtype=float)
        return -r, r


def dot_last(p, v):
    """``p @ v`` over a short last axis (``v`` of length d), written out per component.

    As a matrix product (``@``, ``einsum``) XLA's CPU backend runs a short contraction over every
    point of a window as a separate dot operation that does not fuse with the arithmetic around
    it; written out it is one elementwise pass (3D eel of 10 ellipsoids placed in their frames,
    192 x 64 x 48 cells: the masks' op time per step 26 ms as einsums, 14 ms written out)."""
    return sum(p[..., j] * v[j] for j in range(p.shape[-1]))


def _norm(p):
    """Euclidean norm over the last axis, written out per component (a short axis: one
    elementwise pass that fuses with its neighbours instead of a separate reduction)."""
    return jnp.sqrt(sum(p[..., i] * p[..., i] for i in range(p.shape[-1])))


def _ellipsoid_sdf(p, r):
    """First-order distance ``k0 (k0 - 1) / k1`` (exact on the surface, unit gradient there)."""
    k0 = _norm(p / r)
    k1 = _norm(p / (r * r))
    safe = jnp.maximum(k1, 1e-30)
    return jnp.where(k1 > 1e-30, k0 * (k0 - 1.0) / safe, -jnp.min(r))


@_shape
class Box(Shape):
    """Axis-aligned box of full edge lengths ``size`` (d,), centred (exact SDF)."""

    size: Any

    def __post_init__(self):
        _positive(self.size, "size", "box")

    @property
    def dim(self):
        return int(np.asarray(self.size).shape[0])

    def sdf(self, p):
        q = jnp.abs(p) - jnp.asarray(self.size) / 2
        outside = _norm(jnp.maximum(q, 0.0))
        inside = jnp.minimum(jnp.max(q, axis=-1), 0.0)
        return outside + inside

    def bounds(self):
        s = np.asarray(self.size, dtype=float) / 2
        return -s, s


@_shape
class TaperedCapsule(Shape):
    """2D segment from x = 0 to x = ``length`` with round ends (exact SDF).

    The convex hull of a circle of radius ``r0`` at the origin and one of radius
    ``r1`` at ``(length, 0)``: the trapezoidal eel segment of eq. 18 with its ends
    rounded on the hinges, so neighbouring segments overlap in discs centred on
    the joints.
    """

    length: Any
    r0: Any
    r1: Any

    def __post_init__(self):
        if not concrete(self.length, self.r0, self.r1):
            return
        _positive(self.length, "length", "tapered capsule")
        _positive([self.r0, self.r1], "radii", "tapered capsule")
        if abs(float(self.r0) - float(self.r1)) >= float(self.length):
            raise ModelError("tapered capsule: |r0 - r1| must be smaller than the length")

    def sdf(self, p):
        # Unevenly sized capsule: distance to the hull of two circles (tangent lines).
        L, r0, r1 = self.length, self.r0, self.r1
        x, y = p[..., 0], jnp.abs(p[..., 1])
        b = (r0 - r1) / L
        a = jnp.sqrt(1.0 - b * b)
        k = -b * y + a * x  # position along the tangent line
        d0 = jnp.sqrt(x * x + y * y) - r0
        d1 = jnp.sqrt((x - L) ** 2 + y * y) - r1
        side = a * y + b * x - r0
        return jnp.where(k < 0.0, d0, jnp.where(k > a * L, d1, side))

    def bounds(self):
        r = max(float(self.r0), float(self.r1))
        return np.array([-float(self.r0), -r]), np.array([float(self.length) + float(self.r1), r])

    def bounding_ball(self):
        # the smallest ball holding both end circles: centred on the axis, between them
        L, r0, r1 = float(self.length), float(self.r0), float(self.r1)
        return np.array([0.5 * (L + r1 - r0), 0.0]), 0.5 * (L + r0 + r1)


@_shape
class Polygon(Shape):
    """Simple closed polygon (2D), vertices (M, 2) in order (exact SDF)."""

    vertices: Any

    def __post_init__(self):
        if not concrete(self.vertices):
            return
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise ModelError("polygon: vertices must be a finite (M >= 3, 2) array")

    def sdf(self, p):
        v = jnp.asarray(self.vertices)
        w = jnp.roll(v, -1, axis=0)
        e = w - v  # (M, 2)
        d = p[..., None, :] - v  # (..., M, 2)
        t = jnp.clip(jnp.sum(d * e, -1) / jnp.sum(e * e, -1), 0.0, 1.0)
        dist = jnp.min(jnp.linalg.norm(d - t[..., None] * e, axis=-1), axis=-1)
        # even-odd crossing count for the sign
        py = p[..., None, 1]
        cond = (v[:, 1] <= py) != (w[:, 1] <= py)
        xint = v[:, 0] + (py - v[:, 1]) * e[:, 0] / jnp.where(e[:, 1] == 0, 1e-30, e[:, 1])
        crossings = jnp.sum(cond & (p[..., None, 0] < xint), axis=-1)
        inside = (crossings % 2) == 1
        return jnp.where(inside, -dist, dist)

    def bounds(self):
        v = np.asarray(self.vertices, dtype=float)
        return v.min(0), v.max(0)


@_shape
class Extruded(Shape):
    """A 2D shape in the x-y plane extruded to thickness ``thickness`` along z (exact)."""

    profile: Any
    thickness: Any
    dim = 3

    def sdf(self, p):
        d2 = self.profile.sdf(p[..., :2])
        dz = jnp.abs(p[..., 2]) - self.thickness / 2
        w = jnp.stack([d2, dz], axis=-1)
        return jnp.minimum(jnp.max(w, axis=-1), 0.0) + _norm(jnp.maximum(w, 0.0))

    def bounds(self):
        lo, hi = self.profile.bounds()
        t = float(self.thickness) / 2
        return np.append(lo, -t), np.append(hi, t)


@_shape
class Placed(Shape):
    """A shape moved into a body frame by a rotation ``R`` and translation ``p``."""

    shape: Any
    rotation: Any
    offset: Any

    @property
    def dim(self):
        return int(np.asarray(self.offset).shape[0])

    def sdf(self, p):
        # R^T (p - offset), per component (dot_last)
        R = jnp.asarray(self.rotation)
        x = p - jnp.asarray(self.offset)
        return self.shape.sdf(jnp.stack([dot_last(x, R[:, i]) for i in range(R.shape[0])], axis=-1))

    def bounds(self):
        lo, hi = self.shape.bounds()
        corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lo, hi)], indexing="ij")).reshape(len(lo), -1).T
        w = corners @ np.asarray(self.rotation, dtype=float).T + np.asarray(self.offset, dtype=float)
        return w.min(0), w.max(0)


@_shape
class Union(Shape):
    """Union of shapes: the minimum of their distances."""

    parts: tuple

    @property
    def dim(self):
        return self.parts[0].dim

    def sdf(self, p):
        return jnp.min(jnp.stack([s.sdf(p) for s in self.parts]), axis=0)

    def bounds(self):
        b = [s.bounds() for s in self.parts]
        return np.min([x[0] for x in b], axis=0), np.max([x[1] for x in b], axis=0)


def naca_outline(chord: float, thickness: float, n: int = 80) -> np.ndarray:
    """Vertices of a symmetric NACA 00xx section (``thickness`` as a fraction of chord).

    Leading edge at the origin, chord along +x; closed trailing edge form of the
    4-digit thickness law (last coefficient -0.1036).
    """
    beta = np.linspace(0.0, np.pi, n)
    x = 0.5 * (1 - np.cos(beta))
    yt = 5 * thickness * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4)
    upper = np.stack([x, yt], 1)[::-1]
    lower = np.stack([x, -yt], 1)[1:-1]
    return chord * np.concatenate([upper, lower])


def wedge(length: float, height_start: float, height_end: float) -> Polygon:
    """A 2D wedge (trapezoid) from x = 0 (height ``height_start``) to x = ``length``."""
    return Polygon(np.array([[0.0, -height_start / 2], [length, -height_end / 2],
                             [length, height_end / 2], [0.0, height_start / 2]]))
