"""Bodies in windows of static size: the same masks, ownership, solid velocity, divergence source
and surface forces as the full-grid evaluation; periodic wrap; errors; differentiability."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray import coupling, swimmers
from finray.bodies import geometry as geo
from finray.bodies import raster
from finray.bodies import window as win
from finray.bodies.deform import FinRays, RayPolynomial
from finray.errors import ModelError
from finray.fluid import flow, immersed
from finray.fluid.grid import Grid
from finray.mbd import Body, Hinge, build_model, inertia, initial_state, spatial
from finray.mbd.kinematics import forward_kinematics, world_twists
from finray.mbd.model import Base
from finray.mbd.motion import Sinusoid
from finray.mbd.state import impose_prescribed


def _eel(n=6):
    from finray.mbd.motion import MidlineHingeAngle

    ds = 1.0 / n
    w = lambda s: 0.12 - 0.08 * s ** 2  # noqa: E731
    bodies, parent, hinges, shapes = [], [], [], []
    for i in range(n):
        r0, r1 = w(i * ds) / 2, w((i + 1) * ds) / 2
        bodies.append(Body(f"S{i}", inertia.trapezoid_segment(ds, 2 * r0, 2 * r1, 1.0)))
        parent.append(i - 1)
        hinges.append(None if i == 0 else Hinge.at([ds, 0.0], mode="prescribed", law=MidlineHingeAngle(
            s=i * ds, ds=ds, length=1.0, period=1.0, amplitude=0.3)))
        shapes.append(geo.TaperedCapsule(ds, r0, r1))
    return build_model(bodies, parent, hinges, dim=2), tuple(shapes)


def _fin3d():
    deg = math.pi / 180
    fin = FinRays(jnp.array([-37.5, 37.5]) * deg, jnp.array([0.35, 0.35]),
                  RayPolynomial((16.0, -0.4677, 0.0068), degrees=True), RayPolynomial((0.0,)), 2 * math.pi, 0.1)
    model = build_model([Body("body", inertia.ellipsoid(0.5, 0.15, 0.12, 1.0)), Body("caudal", inertia.box(.3, .1, .4, 1.))],
                        [-1, 0], [None, Hinge.at([-0.5, 0.0, 0.0], angle=math.pi, mode="fixed")], dim=3)
    return model, (geo.Ellipsoid(0.5, 0.15, 0.12), fin)


def _cases():
    eel, eel_shapes = _eel()
    periodic = [("periodic",) * 2] * 2
    walls = [("slip", "outflow"), ("noslip", "noslip")]
    three = swimmers.three_link()
    fin, fin_shapes = _fin3d()
    return [
        ("eel, periodic, t = 0.3", eel, eel_shapes, Grid((96, 48), 1 / 40, periodic, origin=(-0.6, -0.6),
                                                          dtype=jnp.float64), 0.3),
        ("three-link, walls, t = 2", three, tuple(geo.Ellipse(1.0, 0.1) for _ in range(3)),
         Grid((96, 64), 1 / 20, walls, origin=(-2.4, -1.6), dtype=jnp.float64), 2.0),
        ("3D body + fin, t = 0.3", fin, fin_shapes, Grid((40, 20, 20), 1 / 14, [("periodic",) * 2] * 3,
                                                         origin=(-1.5, -0.7, -0.7), dtype=jnp.float64), 0.3),
    ]


@pytest.mark.parametrize("case", range(3), ids=lambda i: ["eel", "three-link", "fin3d"][i])
def test_windows_reproduce_the_full_grid_union_velocity_and_source(case):
    """Union mask, ownership, union solid velocity, Poisson source and penalisation from the
    windows equal the full-grid evaluation (``body_masks``, ``union_of``, ``owner_velocity``,
    ``divergence_target``, ``immersed.penalize``) to round-off (1e-12) wherever a body is
    (ownership compared where the mask is positive)."""
    _, model, shapes, grid, t = _cases()[case]
    s = impose_prescribed(model, initial_state(model)._replace(t=jnp.asarray(t)))[0]
    # give the base a twist, so that the rigid part of the solid velocity is exercised
    s = s._replace(velocity=jnp.linspace(0.3, -0.2, model.nv))
    kin = forward_kinematics(model, s)
    tw = world_twists(model, kin)
    shaped = [j for j, x in enumerate(shapes) if x is not None]
    plan = win.plan_windows(grid, shapes)
    bw = raster.window_masks(grid, plan, shapes, kin.poses, s.t)
    assert float(jnp.max(bw.edge)) == 0.0  # every body fits in its window
    un, bw = raster.window_union(grid, plan, bw)
    chi = raster.body_masks(grid, shapes, kin.poses, s.t)
    ref = raster.union_of(grid, chi)
    np.testing.assert_allclose(np.asarray(un.chi), np.asarray(ref.chi), atol=1e-12)
    pos = np.asarray(ref.chi) > 0
    assert np.array_equal(np.asarray(un.owner)[pos], np.asarray(ref.owner)[pos])
    us_ref, _ = raster.owner_velocity(grid, shapes, ref, kin.poses, tw, s.t)
    us = raster.window_solid_velocity(grid, plan, bw, jnp.stack([tw[j] for j in shaped]))
    for a in range(grid.ndim):
        np.testing.assert_allclose(np.asarray(un.chi_face[a]), np.asarray(ref.chi_face[a]), atol=1e-12)
        f = np.asarray(ref.chi_face[a]) > 0
        assert np.array_equal(np.asarray(un.owner_face[a])[f], np.asarray(ref.owner_face[a])[f])
        np.testing.assert_allclose(np.asarray(us[a])[f], np.asarray(us_ref[a])[f], atol=1e-12)
    # a later Runge-Kutta stage overwrites the owned faces of the previous stage's field in place:
    # the same field as made afresh from the new twists, with nothing left of the old ones
    tw2 = jnp.stack([-2.0 * tw[j] + 0.1 for j in shaped])
    fresh = raster.window_solid_velocity(grid, plan, bw, tw2)
    over = raster.window_solid_velocity(grid, plan, bw, tw2, onto=us)
    for a in range(grid.ndim):
        assert np.array_equal(np.asarray(over[a]), np.asarray(fresh[a]))
        assert not np.array_equal(np.asarray(over[a]), np.asarray(us[a]))
    target = raster.window_divergence_target(grid, plan, bw, un._replace(us_face=us))
    target_ref = raster.divergence_target(grid, ref._replace(us_face=us_ref), len(shaped))
    scale = float(np.abs(np.asarray(target_ref)).max()) + 1.0
    np.testing.assert_allclose(np.asarray(target), np.asarray(target_ref), atol=1e-12 * scale)
    # the same source as the projection's callable target: subtracted in the windows, in place
    div = jnp.asarray(np.random.default_rng(2).standard_normal(grid.shape))
    residual = raster.window_divergence_residual(grid, plan, bw, un._replace(us_face=us))
    assert np.array_equal(np.asarray(residual(div)), np.asarray(div - target))
    # the penalisation done in the windows is the full-grid one of the union, face by face
    rng = np.random.default_rng(1)
    v = tuple(jnp.asarray(rng.standard_normal(grid.face_shape(a))) for a in range(grid.ndim))
    owned = raster.window_owned_velocity(grid, plan, bw, jnp.stack([tw[j] for j in shaped]))
    for lam in (math.inf, 200.0):
        v_ref, _ = immersed.penalize(v, ref._replace(us_face=us_ref), 0.01, lam)
        v_win = raster.window_penalize(v, grid, plan, bw, raster.window_faces(grid, plan, bw, v), owned, 0.01, lam)
        for a in range(grid.ndim):
            np.testing.assert_allclose(np.asarray(v_win[a]), np.asarray(v_ref[a]), atol=1e-12)
            assert float(jnp.max(jnp.abs(v_win[a] - v[a]))) > 0.1  # the bodies changed the field


def test_window_surface_forces_equal_the_full_grid_integral():
    """Pressure and viscous force and moment from the windows equal ``immersed.surface_forces``
    on the whole grid (1e-12 relative) for a three-link swimmer in a random smooth flow, with the
    lift distances taken from each band cell and from the surface (which differ)."""
    model = swimmers.three_link()
    shapes = tuple(geo.Ellipse(1.0, 0.1) for _ in range(3))
    grid = Grid((96, 64), 1 / 20, [("periodic",) * 2] * 2, origin=(-2.4, -1.6), dtype=jnp.float64)
    s = impose_prescribed(model, initial_state(model)._replace(t=jnp.asarray(1.0)))[0]
    kin = forward_kinematics(model, s)
    u = grid.velocity_from_function(lambda x, y: (jnp.sin(2 * x) * jnp.cos(3 * y), 0.5 * jnp.cos(x + y)))
    x, y = grid.cell_centers()
    p = jnp.sin(x) * jnp.cos(2 * y)
    plan = win.plan_windows(grid, shapes)
    bw = raster.window_masks(grid, plan, shapes, kin.poses, s.t)
    un, bw = raster.window_union(grid, plan, bw)
    chi = raster.body_masks(grid, shapes, kin.poses, s.t)
    ref_un = raster.union_of(grid, chi)
    bodies = immersed.Bodies(chi, (), bw.origin)
    results = {}
    for origin in immersed.LIFT_ORIGINS:  # samples from each band cell, or from the surface
        res = raster.window_surface_forces(u, p, grid, plan, bw, un, 0.01, 1.0, lift_origin=origin)
        got, excess = res[:4], res.excess
        assert res.deformation_power_pressure is None  # no body deforms
        assert np.all(np.asarray(excess) == 0)  # the static band holds every interface cell
        ref = immersed.surface_forces(u, p, bodies, ref_un, grid, 0.01, 1.0, lift_origin=origin)
        for g_, r_ in zip(got, ref):
            np.testing.assert_allclose(np.asarray(g_), np.asarray(r_), atol=1e-12 * float(jnp.abs(r_).max()))
        assert float(jnp.abs(ref[0]).max()) > 1e-3
        results[origin] = np.asarray(ref[0])
    assert np.abs(results["surface"] - results["band"]).max() > 1e-3 * np.abs(results["band"]).max()


def _oscillating_ellipse(x0):
    law = Sinusoid(0.3, 2.0, 0.0, x0)
    base = Base(modes={"angle": "prescribed", "x": "prescribed", "y": "fixed"},
                laws={"angle": Sinusoid(0.5, 2.0, 0.3), "x": law})
    return build_model([Body("e", inertia.ellipse(0.8, 0.2, 1.0))], [-1], [None], dim=2, base=base)


def test_wrapped_windows_make_the_periodic_box_translation_invariant():
    """An ellipse oscillating (prescribed heave and pitch) across the periodic boundary, with
    ``wrap=True``, gives the flow of the same ellipse in the middle of the box rolled by the
    integer number of cells between them, to round-off (1e-12)."""
    grid = Grid((64, 32), 1 / 16, [("periodic",) * 2] * 2, origin=(0.0, -1.0), dtype=jnp.float64)
    prm = flow.params(grid, nu=0.01)
    shapes = (geo.Ellipse(0.8, 0.2),)
    plan = win.plan_windows(grid, shapes, wrap=True)
    out = []
    for x0 in (2.0, 0.0):  # box centre; on the periodic boundary x = 0 = 4
        m = _oscillating_ellipse(x0)
        cs = coupling.CoupledState(impose_prescribed(m, initial_state(m))[0], flow.initial_state(grid))
        cs, info = coupling.run_coupled(cs, 0.02, m, shapes, grid, prm, 20, windows=plan)
        out.append((cs, info))
    (c0, i0), (c1, i1) = out
    shift = int(round(2.0 / grid.h))
    for a in range(2):
        np.testing.assert_allclose(np.roll(np.asarray(c1.fluid.u[a]), shift, axis=0), np.asarray(c0.fluid.u[a]),
                                   atol=1e-12)
    np.testing.assert_allclose(np.asarray(i1.forces.total), np.asarray(i0.forces.total), atol=1e-11)
    assert float(jnp.abs(c0.fluid.u[1]).max()) > 0.05  # the ellipse has stirred the fluid


def test_body_leaving_its_window_is_reported():
    """A body reaching a periodic boundary without ``wrap``, or too large for the domain, is a
    ModelError naming the body and the step, not a silently truncated mask."""
    grid = Grid((64, 32), 1 / 16, [("periodic",) * 2] * 2, origin=(0.0, -1.0), dtype=jnp.float64)
    prm = flow.params(grid, nu=0.01)
    m = _oscillating_ellipse(3.3)  # heaves to x = 3.6: its tip (3.96) reaches the last cell (3.97)
    with pytest.raises(ModelError, match=r"body 'e' does not fit in its window .* at step \d+ .*wrap=True"):
        coupling.simulate_coupled(m, (geo.Ellipse(0.8, 0.2),), grid, prm, initial_state(m), 0.02, 40, chunk=40)
    long = build_model([Body("e", inertia.ellipse(2.2, 0.2, 1.0))], [-1], [None], dim=2)
    with pytest.raises(ModelError, match="body 'e' does not fit in its window of \\d+ x 32 cells at the start: .* too large for the domain"):
        coupling.validate_swimmer(long, (geo.Ellipse(2.2, 0.2),), Grid((96, 32), 1 / 16, [("periodic",) * 2] * 2,
                                  origin=(-3.0, -1.0)), initial_state(long)._replace(orientation=jnp.asarray(1.4)))


def test_coupled_step_is_differentiable_through_the_windows():
    """d(fluid kinetic energy after 4 steps)/d(radius) of a heaving cylinder: reverse mode through
    the ``lax.scan`` of windowed steps agrees with a central difference to 1e-5 relative."""
    grid = Grid((48, 32), 1 / 16, [("periodic",) * 2] * 2, origin=(-1.5, -1.0), dtype=jnp.float64)
    prm = flow.params(grid, nu=0.02)
    base = Base(modes={"angle": "fixed", "x": "fixed", "y": "prescribed"}, laws={"y": Sinusoid(0.2, 3.0)})
    m = build_model([Body("c", inertia.ellipse(0.5, 0.5, 1.0))], [-1], [None], dim=2, base=base)
    plan = win.plan_windows(grid, (geo.Circle(0.3),))
    cs0 = coupling.CoupledState(impose_prescribed(m, initial_state(m))[0], flow.initial_state(grid))

    def energy(r):
        cs, _ = coupling.run_coupled(cs0, 0.02, m, (geo.Circle(r),), grid, prm, 4, windows=plan)
        return sum(jnp.sum(c ** 2) for c in cs.fluid.u)

    g = float(jax.grad(energy)(0.25))
    eps = 1e-5
    fd = (float(energy(0.25 + eps)) - float(energy(0.25 - eps))) / (2 * eps)
    assert abs(g) > 1e-3
    assert abs(g - fd) < 1e-5 * abs(fd)


def test_band_cells_are_the_first_true_entries():
    """The surface-force band: the same indices as ``jnp.nonzero(size=, fill_value=0)`` per row,
    with fewer, as many and more True entries than the static size; the count of True entries."""
    from finray.bodies.raster import _first_true

    rng = np.random.default_rng(7)
    mask = jnp.asarray(rng.random((3, 5000)) < np.array([[0.002], [0.01], [0.05]]))
    # blocks of 64 (padded); of 50 (5000 = 100 x 50, no padding); 7 does not divide 5000 (64
    # again); then a long row, 16 * 64^2 entries in blocks of 16, counted in three levels
    for block in (None, 50, 7):
        for size in (1, 37, 50, 400):
            expect = jax.vmap(lambda b: jnp.nonzero(b, size=size, fill_value=0)[0])(mask)
            np.testing.assert_array_equal(np.asarray(_first_true(mask, size, block=block)), np.asarray(expect))
            i, count = _first_true(mask, size, with_count=True, block=block)
            np.testing.assert_array_equal(np.asarray(i), np.asarray(expect))
            np.testing.assert_array_equal(np.asarray(count), np.asarray(mask).sum(axis=1))
    long = jnp.asarray(rng.random((2, 16 * 64 * 64)) < 0.3)
    i, count = _first_true(long, 20000, with_count=True, block=16)
    np.testing.assert_array_equal(np.asarray(i), np.asarray(jax.vmap(lambda b: jnp.nonzero(b, size=20000)[0])(long)))
    np.testing.assert_array_equal(np.asarray(count), np.asarray(long).sum(axis=1))


@pytest.mark.parametrize("case", range(3), ids=lambda i: ["eel", "three-link", "fin3d"][i])
def test_window_inertia_and_momentum_equal_the_face_by_face_sums(case):
    """``grid_inertia`` and ``grid_momentum`` (taken over the marginals of the weighted fields,
    ``coupling._marginal``) equal the defining sums ``I_k = sum W phi phi^T`` and
    ``h_k = sum W phi^T u`` (of a random field ``u``) done face by face over the whole grid, with
    ``W = rho h^d chi_face`` on the faces body ``k`` owns and ``phi_a = [r x e_a; e_a]`` (2D ``[-r_y | r_x; e_a]``), to
    round-off (float64; arms by the nearest periodic image)."""
    _, model, shapes, grid, t = _cases()[case]
    s = impose_prescribed(model, initial_state(model)._replace(t=jnp.asarray(t)))[0]
    kin = forward_kinematics(model, s)
    shaped = [j for j, x in enumerate(shapes) if x is not None]
    plan = win.plan_windows(grid, shapes)
    bw = raster.window_masks(grid, plan, shapes, kin.poses, s.t)
    un, bw = raster.window_union(grid, plan, bw)
    rho = 1.3
    weights = coupling.face_weights(grid, plan, bw, rho)
    IW = np.asarray(coupling.grid_inertia(model, shaped, grid, weights, kin.poses))
    rng = np.random.default_rng(3)
    u = tuple(jnp.asarray(rng.standard_normal(grid.face_shape(a))) for a in range(grid.ndim))
    # the momentum of u itself (the deforming fin's deformation velocity left out of ``u - u_def``)
    H = np.asarray(coupling.grid_momentum(model, shaped, grid, plan, bw._replace(deformation=None), weights, u,
                                          kin.poses))
    d, nv = grid.ndim, model.nv
    size = np.asarray(grid.shape) * grid.h
    periodic = [grid.bcs[b][0].kind == "periodic" for b in range(d)]
    for k, j in enumerate(shaped):
        T = np.asarray(kin.poses[j])
        p, G = T[:d, d], np.asarray(spatial.world_axes_transform(jnp.asarray(T[:d, :d])))
        I, h = np.zeros((nv, nv)), np.zeros(nv)
        for a in range(d):
            x = [np.asarray(c) for c in grid.face_centers(a)]
            r = [x[b] - p[b] for b in range(d)]
            r = [rb - size[b] * np.round(rb / size[b]) if periodic[b] else rb for b, rb in enumerate(r)]
            W = rho * grid.h ** d * np.asarray(un.chi_face[a]) * (np.asarray(un.owner_face[a]) == k)
            e = np.zeros(d)
            e[a] = 1.0
            if d == 2:
                ang = [-r[1] if a == 0 else r[0]]
            else:
                rr = np.stack(r, -1)
                ang = list(np.moveaxis(np.cross(rr, e), -1, 0))
            phi = [np.broadcast_to(c, W.shape) for c in ang] + [np.full(W.shape, e[b]) for b in range(d)]
            for i in range(nv):
                h[i] += np.sum(W * phi[i] * np.asarray(u[a]))
                for m in range(nv):
                    I[i, m] += np.sum(W * phi[i] * phi[m])
        scale = np.abs(I).max()
        np.testing.assert_allclose(IW[j], G.T @ I @ G, atol=1e-12 * scale)
        np.testing.assert_allclose(H[j], G.T @ h, atol=1e-12 * (np.abs(h).max() + scale))


@pytest.mark.parametrize("wrap", [False, True])
def test_packed_owner_keys_give_the_two_channel_union(wrap):
    """The float32 union from int64 keys (``owner_key``/``maximum_into``/``fold_maximum``/
    ``unpack_keys``), and from a plain maximum of the values, equals the (value, owner) buffer of
    ``max_into``/``fold_max`` exactly: values, owners (ties to the
    lower body) and the owner 0 of cells no positive mask reaches, with and without the periodic
    fold of wrapped windows."""
    grid = Grid((40, 24), 1 / 8, [("periodic",) * 2] * 2, dtype=jnp.float32)
    nb, size = 5, (15, 11)
    rng = np.random.default_rng(3)
    w = rng.choice([0.0, 0.25, 0.5, 1.0], size=(nb,) + size).astype(np.float32)  # many ties
    w[1] = rng.random(size).astype(np.float32) * (rng.random(size) > 0.3)
    w[2, :4] = 0.0
    plan = dataclasses.replace(win.plan_windows(grid, (geo.Ellipse(1.2, 0.4),), wrap=wrap), size=size)
    index = jnp.asarray([[0, 0], [30, 20] if wrap else [25, 13], [5, 3], [20, 9], [28, 2]], jnp.int32)
    two = win.zeros_buffer(grid.shape, grid, plan, jnp.float32, channels=2)
    key = win.zeros_buffer(grid.shape, grid, plan, jnp.int64)
    # a fill below 2**32 is a key of value 0 (``window_union`` gives each key buffer its own fill)
    key2 = win.zeros_buffer(grid.shape, grid, plan, jnp.int64, fill=2)
    val = win.zeros_buffer(grid.shape, grid, plan, jnp.float32)
    for k in range(nb):
        two = win.max_into(two, jnp.asarray(w[k]), k, index[k])
        key = win.maximum_into(key, win.owner_key(jnp.asarray(w[k]), k, nb), index[k])
        key2 = win.maximum_into(key2, win.owner_key(jnp.asarray(w[k]), k, nb), index[k])
        val = win.maximum_into(val, jnp.asarray(w[k]), index[k])
    c2, o2 = win.fold_max(two, grid.shape, grid)
    ck, ok = win.unpack_keys(win.fold_maximum(key, grid.shape, grid), nb)
    np.testing.assert_array_equal(np.asarray(win.fold_maximum(val, grid.shape, grid)), np.asarray(c2))
    assert ck.dtype == jnp.float32 and ok.dtype == jnp.int32
    np.testing.assert_array_equal(np.asarray(ck), np.asarray(c2))
    np.testing.assert_array_equal(np.asarray(ok), np.asarray(o2))
    ck2, ok2 = win.unpack_keys(win.fold_maximum(key2, grid.shape, grid), nb)
    np.testing.assert_array_equal(np.asarray(ck2), np.asarray(c2))
    np.testing.assert_array_equal(np.asarray(ok2), np.asarray(o2))
    assert int(jnp.sum(c2 > 0)) > 300 and int(jnp.max(o2)) == nb - 1  # the windows overlap and reach


def test_band_is_counted_in_each_bodys_own_window():
    """``plan_windows`` counts a body's interface band in a window of its own size: for a small
    body beside a large one the count equals the one in the shared, largest window, over the same
    orientations and sub-cell offsets, and the plan's band is made from the larger count."""
    g = Grid((96, 96), 1.0 / 32, [("periodic",) * 2] * 2, origin=(-1.5, -1.5))
    shapes = (geo.Ellipse(1.0, 0.15), geo.TaperedCapsule(0.2, 0.04, 0.02))
    balls = [win._bounding_ball(s, "body") for s in shapes]
    halves = [int(math.ceil(R / g.h)) + 3 for _, R in balls]  # the plan's margin for width 1
    assert halves[1] < halves[0] - 8  # the small body's own window is much smaller
    counts = [win._band_cells(s, g, np.asarray(c), n, 1.0) for s, (c, _), n in zip(shapes, balls, halves)]
    shared = win._band_cells(shapes[1], g, np.asarray(balls[1][0]), halves[0], 1.0)
    assert counts[1] == shared > 0
    plan = win.plan_windows(g, shapes)
    assert plan.band == int(min(np.prod(plan.size), math.ceil(1.5 * max(counts)) + 32))


class _Disc:
    """A disc of radius 0.2 whose ``bounds`` and ``bounding_ball`` a test can spoil."""

    def __init__(self, bounds=((-0.2, -0.2), (0.2, 0.2)), ball=None):
        self._bounds, self._ball = bounds, ball
        if ball is not None:
            self.bounding_ball = lambda: ball

    def bounds(self):
        return tuple(np.asarray(b, dtype=float) for b in self._bounds)

    def sdf(self, p):
        return jnp.linalg.norm(p, axis=-1) - 0.2


@pytest.mark.parametrize("bounds, ball, message", [
    (((-0.2, -0.2), (0.2, np.nan)), None, "are not a finite box"),
    (((-0.2, -0.2), (0.2, 0.2)), (np.zeros(2), -0.1), "positive radius"),
    (((-0.2, -0.2), (0.2, 0.2)), (np.zeros(3), 0.2), "finite centre of 2 coordinates"),
    (((-0.2, -0.2), (0.2, 0.2)), (np.array([0.0, np.inf]), 0.2), "finite centre"),
])
def test_a_shape_with_a_broken_bounding_box_or_ball_is_refused_by_name(bounds, ball, message):
    """The window of a shape is sized from its ``bounds()`` or its ``bounding_ball()``; a box or
    ball that is not finite, or a ball of non-positive radius or of the wrong dimension, gives a
    ModelError naming the body and the numbers, not a window of the wrong size."""
    grid = Grid((32, 32), 1 / 16, [("periodic",) * 2] * 2, origin=(-1.0, -1.0))
    with pytest.raises(ModelError, match=message) as e:
        win.plan_windows(grid, (_Disc(bounds, ball),), names=("disc",))
    assert "'disc'" in str(e.value)
