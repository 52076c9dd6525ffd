"""Fin-ray deformation (eqs. 24-29): kinematics by AD, distances on the sheet, the paper's laws."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray.bodies.deform import FinRays, RayCosine, RayPolynomial
from finray.errors import ModelError


def _caudal(axis="z"):
    deg = math.pi / 180
    angles = jnp.array([-37.5, -7.5, 7.5, 37.5]) * deg + (0.0 if axis == "z" else math.pi / 2)
    return FinRays(theta_chord=angles, chord=jnp.array([0.06, 0.05, 0.05, 0.06]),
                   amplitude=RayPolynomial((16.0, -0.4677, 0.0068), degrees=True),
                   phase=RayPolynomial((0.0, 0.8)), omega=2 * math.pi, thickness=0.002, axis=axis)


def test_case3_amplitude_law_values():
    """cases.md: A(7.5 deg) = 12.9 deg and A(37.5 deg) = 8.0 deg (Table 2, eq. 25)."""
    A = RayPolynomial((16.0, -0.4677, 0.0068), degrees=True)
    assert abs(math.degrees(float(A(math.radians(7.5)))) - 12.87) < 0.01
    assert abs(math.degrees(float(A(math.radians(37.5)))) - 8.03) < 0.01
    # the axisymmetric fin: the lower rays (-theta) move as the upper ones with even=True
    even = RayPolynomial((16.0, -0.4677, 0.0068), degrees=True, even=True)
    assert float(even(math.radians(-37.5))) == float(A(math.radians(37.5)))
    assert abs(math.degrees(float(A(math.radians(-37.5)))) - 43.1) < 0.1  # not even: the parabola


def test_case4_caudal_cosine_law():
    law = RayCosine(0.3861, 0.3204, 6.07)
    assert np.isclose(float(law(0.2)), 0.3861 + 0.3204 * math.cos(0.2 * 6.07))


@pytest.mark.parametrize("axis", ["z", "x"])
def test_velocity_is_the_time_derivative_of_material_points(axis):
    fin = _caudal(axis)
    rng = np.random.default_rng(0)
    for _ in range(20):
        rho, th, t = rng.uniform(0.005, 0.05), rng.uniform(-0.6, 0.6), rng.uniform(0, 2)
        th += 0.0 if axis == "z" else math.pi / 2
        x, xdot = jax.jvp(lambda tt: fin.material_point(rho, th, tt), (jnp.asarray(t),), (jnp.asarray(1.0),))
        assert np.allclose(fin.velocity(x[None], t)[0], xdot, atol=1e-12)
        # the deformed mid-surface is inside the sheet, half a thickness from its faces
        assert abs(float(fin.sdf(x[None], t)[0]) + fin.thickness / 2) < 1e-12


def test_flat_sheet_distance_is_exact():
    fin = FinRays(theta_chord=jnp.array([-0.5, 0.5]), chord=jnp.array([0.1, 0.1]),
                  amplitude=RayPolynomial((0.0,)), phase=RayPolynomial((0.0,)), omega=1.0, thickness=0.004)
    for dy in (0.0, 0.001, 0.01, -0.02):
        p = jnp.array([[0.05, dy, 0.01]])  # inside the planform, off the plane by dy
        assert abs(float(fin.sdf(p)[0]) - (abs(dy) - 0.002)) < 1e-12
    assert float(fin.sdf(jnp.array([[0.2, 0.0, 0.0]]))[0]) > 0.09  # beyond the chord


def _twisted_fin():
    """A fin as twisted as the pufferfish's anal fin (case file: axis x, Table 3's laws in
    theta' = 0.6..2.0 rad, up to 1.4 rad of swing and 6.7 rad of phase across the rays)."""
    return FinRays(theta_chord=jnp.array([0.6, 1.3, 2.0]), chord=jnp.array([0.018, 0.024, 0.018]),
                   amplitude=RayPolynomial((0.8898, -0.3563, 0.3204, -0.0066)),
                   phase=RayPolynomial((7.2476, -1.473, 0.2648, -0.7247)), omega=32.8, thickness=0.005,
                   axis="x")


def test_distance_to_a_twisted_sheet_against_the_nearest_point_of_its_midsurface():
    """Where the rays' angles vary across the fin (a travelling wave, a cupping), the sheet is
    twisted about the base axis by ``phi'(theta)``: the offset about that axis overstates the
    distance by ``sqrt(1 + (along phi' / rho)^2)``, up to 12 here. The distance from
    :meth:`FinRays.sdf` (plus half the thickness: the distance to the mid-surface) is compared
    with the true one, the nearest of 240,000 points of the deformed mid-surface
    (:meth:`FinRays.material_point`; spacing under 0.05 mm), at points 0.5-1.5 mm (a fifth to
    three fifths of the shipped case's cells) off the interior of the sheet, at four phases.
    The median relative error is 6-10% (the first-order distance; 70-210% with the offset
    alone); the bound is 20%. A tenth of the points, where the sheet folds over a radius of a
    fraction of a millimetre, keep larger errors (second order, far below the grid's reach)."""
    from scipy.spatial import cKDTree

    fin = _twisted_fin()
    tc, cc = np.asarray(fin.theta_chord), np.asarray(fin.chord)
    mid = jax.jit(jax.vmap(fin.material_point, in_axes=(0, 0, None)))
    rng = np.random.default_rng(3)
    T = 2 * math.pi / 32.8
    for t in np.arange(4) * T / 4:
        th, u = np.meshgrid(np.linspace(tc[0], tc[-1], 800), np.linspace(0.0, 1.0, 300), indexing="ij")
        rho = u * np.interp(th, tc, cc)
        cloud = cKDTree(np.asarray(mid(jnp.asarray(rho.ravel()), jnp.asarray(th.ravel()), t)))
        n = 4000
        tp = rng.uniform(tc[0] + 0.1, tc[-1] - 0.1, n)
        rp = rng.uniform(0.2, 0.8, n) * np.interp(tp, tc, cc)
        e = rng.normal(size=(n, 3))
        p = np.asarray(mid(jnp.asarray(rp), jnp.asarray(tp), t)) + rng.uniform(0.0, 0.002, (n, 1)) * e / np.linalg.norm(
            e, axis=1, keepdims=True)
        true, _ = cloud.query(p)
        got = np.asarray(fin.sdf(jnp.asarray(p), t)) + fin.thickness / 2
        near = (true > 5e-4) & (true < 1.5e-3)  # below 0.5 mm the cloud's spacing shows
        assert near.sum() > 1000
        rel = np.abs(got[near] / true[near] - 1.0)
        assert np.median(rel) < 0.2, (t, np.median(rel))


def test_bad_fin_input():
    with pytest.raises(ModelError, match="chords must be positive"):
        FinRays(jnp.array([0.0, 1.0]), jnp.array([0.1, -0.1]), RayPolynomial((0.0,)), RayPolynomial((0.0,)), 1.0, 0.01)
    with pytest.raises(ModelError, match="ray angles must lie in"):
        FinRays(jnp.array([-0.2, 1.0]), jnp.array([0.1, 0.1]), RayPolynomial((0.0,)), RayPolynomial((0.0,)), 1.0,
                0.01, axis="x")
    with pytest.raises(ModelError, match="thickness must be positive"):
        FinRays(jnp.array([0.0, 1.0]), jnp.array([0.1, 0.1]), RayPolynomial((0.0,)), RayPolynomial((0.0,)), 1.0, 0.0)


def test_fin_bounds_hold_the_fin_at_every_phase():
    """``bounds()`` sets the fin's window on the grid: every point with ``sdf <= 0`` (a dense
    sample of the box [-0.5, 0.5]^3 at eight phases of the case-3 law, swing up to 43 deg) lies
    inside it, and it is tighter than the cube of half-side chord + thickness it replaces."""
    deg = math.pi / 180
    fin = FinRays(jnp.array([-37.5, 37.5]) * deg, jnp.array([0.35, 0.35]),
                  RayPolynomial((16.0, -0.4677, 0.0068), degrees=True), RayPolynomial((0.0, 0.3)), 2 * math.pi, 0.06)
    lo, hi = fin.bounds()
    g = np.stack(np.meshgrid(*[np.linspace(-0.5, 0.5, 61)] * 3, indexing="ij"), -1).reshape(-1, 3)
    for t in np.linspace(0.0, 1.0, 8, endpoint=False):
        inside = g[np.asarray(fin.sdf(jnp.asarray(g), t)) <= 0]
        assert len(inside) > 100
        assert np.all(inside >= lo) and np.all(inside <= hi)
    assert np.linalg.norm(hi - lo) < 0.75 * np.linalg.norm(np.full(3, 2 * (0.35 + 0.06)))


def test_float32_points_stay_float32_and_match_float64():
    """A float32 grid evaluates the fin in float32 (the windows cast the fin's leaves to the grid's
    precision, as here; the laws' coefficients and frame follow the points), and agrees with the
    float64 evaluation to float32 round-off, also many periods on: the clock ``omega t`` is
    reduced modulo 2 pi in the precision of ``t`` (float64)."""
    fin = _caudal()
    fin32 = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), fin)
    rng = np.random.default_rng(3)
    p64 = jnp.asarray(rng.uniform([-0.01, -0.03, -0.05], [0.07, 0.03, 0.05], (500, 3)))
    p32 = p64.astype(jnp.float32)
    for t in (0.13, 40.13):  # 40 periods later: the same phase
        d32, d64 = fin32.sdf(p32, t), fin.sdf(p64, t)
        v32, v64 = fin32.velocity(p32, t), fin.velocity(p64, t)
        assert d32.dtype == jnp.float32 and v32.dtype == jnp.float32
        assert float(jnp.max(jnp.abs(d32 - d64))) < 1e-6  # distances ~0.05 m
        assert float(jnp.max(jnp.abs(v32 - v64))) < 1e-5 * float(jnp.max(jnp.abs(v64)))
    np.testing.assert_allclose(np.asarray(fin.sdf(p64, 40.13)), np.asarray(fin.sdf(p64, 0.13)), atol=1e-9)


def test_chord_interpolation_equals_jnp_interp():
    from finray.bodies.deform import _interp_linear

    xp = jnp.array([-0.6, -0.1, 0.2, 0.65])
    fp = jnp.array([0.06, 0.05, 0.045, 0.07])
    x = jnp.linspace(-1.0, 1.0, 401)
    np.testing.assert_allclose(np.asarray(_interp_linear(x, xp, fp)), np.asarray(jnp.interp(x, xp, fp)),
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("axis", ["z", "x"])
def test_sdf_and_velocity_together_equal_each_alone(axis):
    """The shared evaluation the windowed masks use gives the same distance and velocity as the
    two methods called separately, at float64 and float32 points."""
    fin = _caudal(axis)
    rng = np.random.default_rng(1)
    for dtype in (jnp.float64, jnp.float32):
        p = jnp.asarray(rng.uniform(-0.07, 0.07, (500, 3)), dtype)
        for t in (0.0, 0.37, 12.9):
            phi, u = fin.sdf_and_velocity(p, t)
            phi1, u1 = fin.sdf(p, t), fin.velocity(p, t)
            assert phi.dtype == phi1.dtype and u.dtype == u1.dtype
            np.testing.assert_array_equal(np.asarray(phi), np.asarray(phi1))
            np.testing.assert_array_equal(np.asarray(u), np.asarray(u1))


def test_deforms_tells_fin_rays_from_rigid_shapes():
    from finray.bodies import geometry as geo

    assert geo.deforms(_caudal())
    assert not geo.deforms(geo.Ellipse(0.5, 0.05)) and not geo.deforms(None)
    assert not geo.deforms(geo.Circle(0.1) | geo.Circle(0.2))
