"""Signed distances: exact shapes against closed forms, approximations on their surfaces."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray.bodies import geometry as g
from finray.bodies import window as win
from finray.errors import ModelError


def _pts(rng, n, d, scale):
    return jnp.asarray(rng.uniform(-scale, scale, size=(n, d)))


def test_circle_and_box_exact():
    rng = np.random.default_rng(0)
    p = _pts(rng, 500, 2, 2.0)
    assert np.allclose(g.Circle(0.7).sdf(p), np.linalg.norm(p, axis=1) - 0.7, atol=1e-14)
    box = g.Box(jnp.array([1.0, 0.5]))
    q = np.abs(np.asarray(p)) - [0.5, 0.25]
    exact = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    assert np.allclose(box.sdf(p), exact, atol=1e-14)


def test_polygon_matches_box():
    rng = np.random.default_rng(1)
    p = _pts(rng, 500, 2, 1.5)
    square = g.Polygon(np.array([[-0.5, -0.25], [0.5, -0.25], [0.5, 0.25], [-0.5, 0.25]]))
    assert np.allclose(square.sdf(p), g.Box(jnp.array([1.0, 0.5])).sdf(p), atol=1e-12)


def test_extruded_polygon_matches_box_3d():
    rng = np.random.default_rng(2)
    p = _pts(rng, 500, 3, 1.5)
    square = g.Polygon(np.array([[-0.5, -0.25], [0.5, -0.25], [0.5, 0.25], [-0.5, 0.25]]))
    ext = g.Extruded(square, 0.3)
    assert np.allclose(ext.sdf(p), g.Box(jnp.array([1.0, 0.5, 0.3])).sdf(p), atol=1e-12)


@pytest.mark.parametrize("shape,dim", [(g.Ellipse(1.0, 0.1), 2), (g.Ellipsoid(0.5, 0.2, 0.1), 3)])
def test_ellipse_zero_set_and_unit_gradient_on_surface(shape, dim):
    rng = np.random.default_rng(3)
    r = np.array([0.5, 0.05]) if dim == 2 else np.array([0.5, 0.2, 0.1])
    u = rng.normal(size=(200, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    surf = jnp.asarray(u * r)
    assert np.abs(np.asarray(shape.sdf(surf))).max() < 1e-12
    grad = jax.vmap(jax.grad(lambda x: shape.sdf(x)))(surf)
    assert np.allclose(np.linalg.norm(grad, axis=1), 1.0, atol=1e-10)
    assert float(shape.sdf(jnp.zeros(dim))) < 0 and float(shape.sdf(jnp.asarray(2 * r))) > 0


def test_tapered_capsule_against_dense_boundary_samples():
    L, r0, r1 = 1.0, 0.3, 0.1
    cap = g.TaperedCapsule(L, r0, r1)
    # boundary of the hull: tangent points on both circles
    b = (r0 - r1) / L
    a = np.sqrt(1 - b * b)
    ang0 = np.arctan2(a, b)  # direction of the tangent point on each circle (upper side)
    t0 = np.linspace(ang0, 2 * np.pi - ang0, 4000)
    t1 = np.linspace(-ang0, ang0, 4000)
    arc0 = np.stack([r0 * np.cos(t0), r0 * np.sin(t0)], 1)
    arc1 = np.stack([L + r1 * np.cos(t1), r1 * np.sin(t1)], 1)
    s = np.linspace(0, 1, 4000)[:, None]
    up = (1 - s) * arc0[0] + s * arc1[-1]
    lo = (1 - s) * arc0[-1] + s * arc1[0]
    bnd = np.concatenate([arc0, arc1, up, lo])
    rng = np.random.default_rng(4)
    p = rng.uniform([-0.6, -0.6], [1.4, 0.6], size=(400, 2))
    dist = np.min(np.linalg.norm(p[:, None] - bnd[None], axis=2), axis=1)
    got = np.asarray(cap.sdf(jnp.asarray(p)))
    assert np.allclose(np.abs(got), dist, atol=2e-3)  # sampling resolution of the boundary
    # sign: the segment axis is inside, far points outside
    assert float(cap.sdf(jnp.array([0.5, 0.0]))) < 0 and float(cap.sdf(jnp.array([0.5, 0.5]))) > 0


def test_placed_and_union():
    c = g.Placed(g.Circle(0.2), jnp.eye(2), jnp.array([1.0, 0.0]))
    u = g.Circle(0.2) | c
    assert np.isclose(float(u.sdf(jnp.array([1.0, 0.0]))), -0.2)
    assert np.isclose(float(u.sdf(jnp.array([0.5, 0.0]))), 0.3)
    lo, hi = u.bounds()
    assert np.allclose(lo, [-0.2, -0.2]) and np.allclose(hi, [1.2, 0.2])


@pytest.mark.parametrize("d", [2, 3])
def test_placed_shape_is_its_shape_in_the_rotated_and_moved_frame(d):
    """``Placed(s, R, o).sdf(p) = s.sdf(R^T (p - o))``, with a general rotation (the contraction
    is written out per component in ``Placed.sdf``, ``geometry.dot_last``)."""
    rng = np.random.default_rng(6 + d)
    R, _ = np.linalg.qr(rng.normal(size=(d, d)))
    o = rng.normal(size=d)
    box = g.Box(jnp.asarray([1.0, 0.5, 0.3][:d]))
    p = np.asarray(_pts(rng, 400, d, 2.0))
    q = (p - o) @ R  # rows: R^T (p - o)
    got = np.asarray(g.Placed(box, jnp.asarray(R), jnp.asarray(o)).sdf(jnp.asarray(p)))
    np.testing.assert_allclose(got, np.asarray(box.sdf(jnp.asarray(q))), atol=1e-13)
    assert np.allclose(np.asarray(g.dot_last(jnp.asarray(p), jnp.asarray(o))), p @ o, atol=1e-13)


def test_naca_outline_thickness():
    v = g.naca_outline(1.0, 0.12)
    assert np.isclose(2 * v[:, 1].max(), 0.12, rtol=2e-3)  # NACA 0012: 12% thick
    poly = g.Polygon(v)
    assert float(poly.sdf(jnp.array([0.3, 0.0]))) < 0 and float(poly.sdf(jnp.array([0.3, 0.1]))) > 0


def test_bad_shapes_raise():
    with pytest.raises(ModelError, match="ellipse: width must be positive"):
        g.Ellipse(1.0, 0.0)
    with pytest.raises(ModelError, match="tapered capsule"):
        g.TaperedCapsule(0.1, 0.5, 0.1)


@pytest.mark.parametrize("shape", [g.Circle(0.7), g.TaperedCapsule(0.1, 0.04, 0.0397), g.TaperedCapsule(0.3, 0.02, 0.08),
                                   g.Box(jnp.array([1.0, 0.5])), g.Ellipse(1.0, 0.1)],
                         ids=["circle", "capsule-eel-head", "capsule-widening", "box", "ellipse"])
def test_bounding_ball_holds_the_shape_and_is_no_larger_than_the_box_ball(shape):
    """Every point of the shape (sdf <= 0, sampled densely in its bounds) lies in the ball that
    sizes the body's window (its ``bounding_ball()``, or the box's); the ball is never larger
    than the one through the corners of ``bounds()``, and is tighter for round shapes."""
    lo, hi = (np.asarray(x) for x in shape.bounds())
    c, R = win._bounding_ball(shape, "shape")  # the shape's own ball, or the box's
    d = lo.size
    pts = np.random.default_rng(5).uniform(lo, hi, size=(200_000 if d == 2 else 400_000, d))
    inside = np.asarray(shape.sdf(jnp.asarray(pts))) <= 0
    assert inside.sum() > 1000
    dist = np.linalg.norm(pts[inside] - c, axis=1)
    assert dist.max() <= R * (1 + 1e-12)
    assert dist.max() > (0.98 if isinstance(shape, (g.Circle, g.TaperedCapsule)) else 0.6) * R  # tight
    box_R = 0.5 * np.linalg.norm(hi - lo)
    assert R <= box_R * (1 + 1e-12)
    if isinstance(shape, (g.Circle, g.TaperedCapsule)):  # exact distances: a tighter ball of their own
        assert R < 0.97 * box_R
    else:
        assert R == pytest.approx(box_R, rel=1e-12)
