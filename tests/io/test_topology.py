"""Vortex topology pictures (``finray.io.topology``): the Q = 0 surface of a Lamb-Oseen vortex
tube against its closed form, the level that leaves the bodies out, and the picture itself."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

from finray.errors import FinrayError
from finray.fluid import Grid
from finray.fluid import diagnostics as D
from finray.io import topology as T
from finray.io.vtk import ImageData

RC = 0.5  # core radius of the Lamb-Oseen vortex


def lamb_oseen(x, y, z):
    """u_theta = Gamma / (2 pi r) (1 - exp(-r^2/rc^2)), Gamma = 2 pi, a tube along z."""
    r2 = x * x + y * y
    u_over_r = (1.0 - np.exp(-r2 / RC ** 2)) / np.maximum(r2, 1e-300)
    return (-u_over_r * y, u_over_r * x, 0.0 * z)


def tube(n):
    g = Grid((n, n, 8), 4.0 / n, [("slip", "slip"), ("slip", "slip"), ("periodic", "periodic")],
             origin=(-2.0, -2.0, 0.0), dtype=jnp.float64)
    return g, g.velocity_from_function(lamb_oseen)


def test_q_zero_surface_of_a_lamb_oseen_tube_converges_at_second_order_to_its_radius():
    """For a swirl u_theta(r), Q = (1/2r) d(u_theta^2)/dr: zero where u_theta peaks, at
    r = x0 rc with 1 + 2 x0^2 = exp(x0^2), x0 = 1.12091 (Saffman, Vortex Dynamics, 1992, sec. 2.4
    for the profile). The marching-cubes surface of the solver's Q (MAC differences) lies on
    that cylinder: radii within 0.3% at rc/h = 16, the error falling at second order from
    rc/h = 8. The numpy Q of a snapshot's cell velocities (for older snapshots) agrees."""
    x0 = brentq(lambda x: 1 + 2 * x * x - np.exp(x * x), 0.5, 2.0)
    assert x0 == pytest.approx(1.12091, abs=1e-5)
    med = []
    for n in (64, 128):
        g, u = tube(n)
        q = np.asarray(D.q_criterion(u, g))
        verts, faces = T.isosurface(q, 0.0, g.h, g.origin)
        assert len(faces) > 100 and verts.shape[1] == 3 and faces.max() < len(verts)
        r = np.hypot(verts[:, 0], verts[:, 1])
        core = r < 1.5  # away from the slip walls, where the cut-off tube's Q changes sign too
        assert core.sum() > 100
        err = np.abs(r[core] / (x0 * RC) - 1.0)
        med.append(np.median(err))
        assert err.max() < 0.015
        # the snapshot's Q is the same field; its numpy counterpart from cell velocities is close
        vel, _, q_snap = D.snapshot_fields(u, g)
        np.testing.assert_array_equal(np.asarray(q_snap), q)
        v2, _ = T.isosurface(T.q_from_velocity(np.asarray(vel), g.h), 0.0, g.h, g.origin)
        r2 = np.hypot(v2[:, 0], v2[:, 1])
        assert np.median(np.abs(r2[r2 < 1.5] / (x0 * RC) - 1.0)) < 0.01
    assert med[1] < 0.003 and np.log2(med[0] / med[1]) > 1.8, med


def test_isosurface_of_a_level_not_crossed_is_empty():
    verts, faces = T.isosurface(np.zeros((5, 5, 5)), 1.0, 0.1, (0.0, 0.0, 0.0))
    assert verts.shape == (0, 3) and faces.shape == (0, 3)


def test_q_level_leaves_the_bodies_out_and_refuses_a_flow_without_a_core():
    q = np.full((6, 6, 6), -1.0)
    solid = np.zeros_like(q)
    q[1, 1, 1], solid[1, 1, 1] = 100.0, 1.0  # a rigid body's rotation: Q > 0 inside it
    q[4, 4, 4] = 2.0  # a vortex core in the fluid
    assert T.q_level(q, solid, fraction=0.5) == pytest.approx(1.0)
    assert T.q_level(q, None, fraction=0.5) == pytest.approx(50.0)
    with pytest.raises(FinrayError, match="no vortex core"):
        T.q_level(np.where(solid > 0, q, -1.0), solid)
    for bad in (0.0, -0.05, 1.5):
        with pytest.raises(ValueError, match=r"fraction of the largest Q must be in \(0, 1\], got"):
            T.q_level(q, solid, fraction=bad)


def _ring_image(n=24):
    """A vortex ring of radius 0.3 (core 0.08) about the x axis in [0, 1]^3, a sphere beside it."""
    h = 1.0 / n
    c = (np.arange(n) + 0.5) * h
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    rho = np.hypot(Y - 0.5, Z - 0.5)
    s = np.hypot(X - 0.6, rho - 0.3)
    g = np.exp(-(s / 0.08) ** 2)
    # azimuthal vorticity of the ring, and a swirl-like velocity about its core
    er_y, er_z = (Y - 0.5) / np.maximum(rho, 1e-12), (Z - 0.5) / np.maximum(rho, 1e-12)
    ux = -(rho - 0.3) * g * 10
    ur = (X - 0.6) * g * 10
    vel = np.stack([ux, ur * er_y, ur * er_z], axis=-1)
    solid = (np.sqrt((X - 0.2) ** 2 + (Y - 0.5) ** 2 + (Z - 0.5) ** 2) < 0.12).astype(float)
    vort = np.stack([np.zeros_like(g), -er_z * 20 * g, er_y * 20 * g], axis=-1)
    return ImageData((0.0, 0.0, 0.0), h, (n, n, n), {"velocity": vel, "vorticity": vort, "solid": solid}, time=1.5)


def test_picture_of_a_vortex_ring_and_of_a_flow_at_rest(tmp_path):
    img = _ring_image()
    path = T.plot_vortex_topology(tmp_path / "ring.png", img, title="ring")
    assert path.stat().st_size > 20_000
    # the ring's core is found from the velocity alone (no q_criterion array): Q > 0 on it
    q = T.q_from_velocity(img.arrays["velocity"], img.spacing)
    assert q[int(0.6 * 24), 12, int(0.8 * 24)] > 0
    rest = ImageData(img.origin, img.spacing, img.shape,
                     {"velocity": 0 * img.arrays["velocity"], "vorticity": 0 * img.arrays["vorticity"],
                      "q_criterion": np.zeros(img.shape), "solid": img.arrays["solid"]})
    assert T.plot_vortex_topology(tmp_path / "rest.png", rest).stat().st_size > 10_000  # the body alone
    with pytest.raises(ValueError, match="3D"):
        T.plot_vortex_topology(tmp_path / "flat.png", ImageData((0.0, 0.0), 0.1, (4, 4), {"vorticity": np.zeros((4, 4))}))


def test_cycle_picture_has_one_level_for_all_instants(tmp_path):
    """Two instants of a ring whose strength doubles: one level (5% of the stronger's Q), so the
    weaker ring's surface is the thinner, and the figure is written; 2D snapshots are refused."""
    import dataclasses

    a = _ring_image()
    b = dataclasses.replace(a, arrays={k: (2.0 * v if k != "solid" else v) for k, v in a.arrays.items()}, time=2.0)
    q_b = T.q_level(T._fluid_q(b), b.arrays["solid"])
    qa, qb = T._fluid_q(a), T._fluid_q(b)
    assert T._level([qa, qb], None, 0.05) == pytest.approx(q_b)  # Q scales with the square: 4 x a's
    assert T._level([qa, qb], None, 0.05) == pytest.approx(4.0 * T.q_level(T._fluid_q(a), a.arrays["solid"]))
    weak, strong = T._Scene(a, qa, q_b), T._Scene(b, qb, q_b)
    assert 0 < len(weak.vortex) < len(strong.vortex)
    path = T.plot_vortex_topology_cycle(tmp_path / "cycle.png", [a, b], period=2.0, title="two instants")
    assert path.stat().st_size > 20_000
    with pytest.raises(ValueError, match="3D"):
        T.plot_vortex_topology_cycle(tmp_path / "flat.png", [ImageData((0.0, 0.0), 0.1, (4, 4), {})])
    with pytest.raises(ValueError, match="at least one"):
        T.plot_vortex_topology_cycle(tmp_path / "none.png", [])


def test_large_grids_and_surfaces_are_marched_on_coarser_cells(monkeypatch):
    """A sphere's surface: every cell on a small grid; every second cell once the grid has more
    cells than the bound, or the surface more triangles; still on the sphere (within 1.5 h)."""
    img = _ring_image(32)
    c = (np.arange(32) + 0.5) / 32
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    r = np.sqrt((X - 0.5) ** 2 + (Y - 0.5) ** 2 + (Z - 0.5) ** 2)
    fine = T._surface(r, 0.3, img)
    monkeypatch.setattr(T, "_MAX_CELLS", 32 ** 3 // 4)
    coarse = T._surface(r, 0.3, img)
    monkeypatch.setattr(T, "_MAX_CELLS", 10 ** 9)
    monkeypatch.setattr(T, "_MAX_TRIANGLES", len(fine[1]) // 2)
    capped = T._surface(r, 0.3, img)
    for verts, faces in (fine, coarse, capped):
        rr = np.sqrt(np.sum((verts - 0.5) ** 2, axis=1))
        assert len(faces) > 50 and np.abs(rr - 0.3).max() < 1.5 / 32
    assert len(coarse[1]) < len(fine[1]) / 2 and len(capped[1]) <= len(fine[1]) // 2


def test_animation_has_one_frame_per_snapshot_and_one_level(tmp_path):
    """Three instants of a ring (strength 1, 2, 0: the last a flow at rest), read lazily: three
    frames, the level 5% of the strongest instant's largest fluid Q (4 times the first's), the
    frame at rest drawing the body alone; a given level is kept; 2D snapshots and bad fractions
    are refused."""
    import dataclasses

    from PIL import Image

    a = _ring_image()
    frames = [dataclasses.replace(a, arrays={k: (s * v if k != "solid" else v) for k, v in a.arrays.items()},
                                  time=1.5 + k) for k, s in enumerate((1.0, 2.0, 0.0))]
    reads = []

    def lazy(img):
        def read():
            reads.append(img.time)
            return img
        return read

    calls = []
    path, q0 = T.animate_vortex_topology(tmp_path / "topology.gif", [lazy(f) for f in frames], fps=4, period=1.0,
                                         progress=lambda *c: calls.append(c))
    assert calls == [("reading", k, 3) for k in (1, 2, 3)] + [("drawing", k, 3) for k in (1, 2, 3)]
    assert q0 == pytest.approx(4.0 * T.q_level(T._fluid_q(a), a.arrays["solid"]))
    assert sorted(set(reads)) == [1.5, 2.5, 3.5]
    with Image.open(path) as gif:
        assert gif.n_frames == 3 and gif.size[0] > 400
    _, given = T.animate_vortex_topology(tmp_path / "given.gif", frames[:1], level=0.25)
    assert given == 0.25
    with pytest.raises(ValueError, match="3D"):
        T.animate_vortex_topology(tmp_path / "flat.gif", [ImageData((0.0, 0.0), 0.1, (4, 4), {})])
    with pytest.raises(ValueError, match="fraction"):
        T.animate_vortex_topology(tmp_path / "bad.gif", frames, fraction=0.0)
    with pytest.raises(ValueError, match="at least one"):
        T.animate_vortex_topology(tmp_path / "none.gif", [])
