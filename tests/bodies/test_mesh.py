"""Triangle-mesh bodies: sampled signed distances against closed forms, mass properties, the
mesh checks and their errors, JAX transforms, the window rasterisation and the case file."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from finray.bodies import geometry as geo
from finray.bodies import mesh as M
from finray.bodies import raster
from finray.bodies import window as win
from finray.errors import CaseError, ModelError
from finray.fluid.grid import Grid

R = 0.5  # sphere radius


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    """An icosphere (subdivisions 3) through an STL file: the checked mesh, its shape (64) and
    the largest gap between it and the sphere (its faces' sagitta: the polyhedron lies
    between the spheres of radius R - gap and R)."""
    path = tmp_path_factory.mktemp("mesh") / "sphere.stl"
    trimesh.creation.icosphere(subdivisions=3, radius=R).export(path)
    mesh = M.load_mesh(path)
    n = mesh.face_normals
    gap = R - float(np.min(np.abs(np.einsum("ij,ij->i", n, mesh.triangles[:, 0]))))
    return mesh, M.mesh_shape_of(mesh, 64), gap


def _write(tmp_path, mesh, name):
    path = tmp_path / name
    mesh.export(path)
    return path


def test_sphere_sdf_near_the_surface(sphere):
    mesh, shape, gap = sphere
    h = float(shape.spacing)
    assert shape.values.shape == (73, 73, 73) and math.isclose(h, 2 * R / 64, rel_tol=1e-6)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = R * (1 + rng.uniform(-0.02, 0.02, size=4000))  # within 2% of the radius
    d = np.asarray(shape.sdf(jnp.asarray(u * r[:, None])))
    err = np.abs(d - (r - R))
    # The faceted surface is off the sphere by at most `gap` (0.0045 R here); the lattice
    # samples are exact and trilinear interpolation adds a fraction of a spacing where the
    # distance bends: curvature h^2 / (8 R) and the small kinks across edges of dihedral angle
    # ~0.1 rad, together measured 0.05 h; 0.1 h bounds it.
    assert err.max() < gap + 0.1 * h
    assert np.all(d[r < R * 0.995] < 0) and np.all(d[r > R * 1.005] > 0)
    lo, hi = shape.bounds()
    np.testing.assert_allclose(lo, -R, atol=1e-6)
    np.testing.assert_allclose(hi, R, atol=1e-6)


def test_sphere_far_field_stays_positive_and_grows(sphere):
    _, shape, _ = sphere
    p = jnp.asarray(np.array([[0.0, 0.0, 0.0], [2 * R, 0.0, 0.0], [4 * R, 0.0, 0.0], [3 * R, 3 * R, 3 * R]]))
    d = np.asarray(shape.sdf(p))
    assert d[0] == pytest.approx(-R, abs=0.01 * R)
    assert d[1] == pytest.approx(R, rel=1e-3)  # beyond the lattice along an axis: still exact here
    assert d[2] == pytest.approx(3 * R, rel=1e-3) and d[3] > 3 * R * math.sqrt(3) - R - 1e-6


def test_box_mesh_matches_box(tmp_path):
    size = np.array([1.0, 0.5, 0.3])
    shape = M.mesh_shape(_write(tmp_path, trimesh.creation.box(extents=size), "box.obj"), resolution=32)
    h = float(shape.spacing)
    box = geo.Box(jnp.asarray(size))
    rng = np.random.default_rng(1)
    # near a face and at least 2h from its edges the distance is linear on every lattice cell
    # the point is in: interpolation is exact (to the float32 rounding of the vertices)
    pts = []
    for a in range(3):
        q = rng.uniform(-1, 1, size=(300, 3)) * (size / 2 - 2 * h)
        q[:, a] = rng.choice([-1, 1], 300) * (size[a] / 2 + rng.uniform(-h, h, 300))
        pts.append(q)
    p = jnp.asarray(np.concatenate(pts))
    assert np.abs(np.asarray(shape.sdf(p)) - np.asarray(box.sdf(p))).max() < 1e-6
    # anywhere within 3h of the surface: edges and corners put kinks in the distance (inside)
    # or curve it sharply (outside), where trilinear interpolation is off by a fraction of h
    # (measured 0.33 h)
    q = rng.uniform(-1, 1, size=(20000, 3)) * (size / 2 + 3 * h)
    e = np.asarray(box.sdf(jnp.asarray(q)))
    q, e = q[np.abs(e) < 3 * h], e[np.abs(e) < 3 * h]
    assert np.abs(np.asarray(shape.sdf(jnp.asarray(q))) - e).max() < 0.5 * h


def test_mass_properties_of_the_sphere(sphere):
    mesh, _, gap = sphere
    rho = 1000.0
    mp = M.mass_properties(mesh, rho)
    m0 = 4 / 3 * math.pi * R ** 3 * rho
    # the polyhedron lies between the balls of radius R - gap and R: its volume and moments
    # lie between theirs
    lo = (1 - gap / R)
    assert m0 * lo ** 3 <= mp.mass <= m0 and mp.volume == pytest.approx(mp.mass / rho)
    np.testing.assert_allclose(mp.com, 0.0, atol=1e-6)
    I = np.asarray(mp.inertia)
    i0 = 0.4 * m0 * R ** 2
    assert np.all((i0 * lo ** 5 <= np.diag(I)) & (np.diag(I) <= i0))
    assert np.abs(I - np.diag(np.diag(I))).max() < 1e-3 * i0


def test_offset_and_scale(tmp_path):
    path = _write(tmp_path, trimesh.creation.box(extents=[1.0, 1.0, 1.0]), "cube.ply")
    mesh = M.load_mesh(path, scale=2.0, offset=[1.0, 0.0, 0.0])
    np.testing.assert_allclose(mesh.bounds, [[0.0, -1.0, -1.0], [2.0, 1.0, 1.0]], atol=1e-6)
    mp = M.mass_properties(mesh, 1.0)
    assert mp.mass == pytest.approx(8.0) and mp.com == pytest.approx([1.0, 0.0, 0.0])


def test_open_inverted_flat_and_missing_meshes(tmp_path):
    box = trimesh.creation.box()
    with pytest.raises(ModelError, match=r"^mesh .*open\.stl is not watertight: 4 open edges$"):
        M.load_mesh(_write(tmp_path, trimesh.Trimesh(box.vertices, box.faces[2:]), "open.stl"))
    inv = box.copy()
    inv.invert()
    with pytest.raises(ModelError, match="volume -1 is not positive"):
        M.load_mesh(_write(tmp_path, inv, "inv.stl"))
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    with pytest.raises(ModelError, match=r"flat \(a 2D mesh"):
        M.load_mesh(_write(tmp_path, flat, "flat.stl"))
    with pytest.raises(ModelError, match=r"^mesh .*fish\.stl: no such file$"):
        M.load_mesh(tmp_path / "fish.stl")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh")
    (tmp_path / "junk.foo").write_text("x")
    for name in ("junk.stl", "junk.foo"):
        with pytest.raises(ModelError, match=r"^mesh .*junk\.(stl: no triangles|foo: cannot be read)") as exc:
            M.load_mesh(tmp_path / name)
        assert "\n" not in str(exc.value)


def test_jit_and_gradient_is_the_outward_normal(sphere):
    _, shape, _ = sphere
    rng = np.random.default_rng(2)
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = jnp.asarray(u * 1.05 * R)
    np.testing.assert_allclose(jax.jit(shape.sdf)(p), shape.sdf(p), atol=1e-12)
    g = np.asarray(jax.jit(jax.vmap(jax.grad(shape.sdf)))(p))
    # 1.6 h outside: the faceted surface's normals are off the radial direction by up to ~5
    # degrees (half the angle a face subtends); the interpolant's slope is the exact one to
    # ~2 eps / h for value errors eps ~ 0.03 h (measured: angle <= 5.5 degrees, |g| within 0.06)
    norm = np.linalg.norm(g, axis=1)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", g / norm[:, None], u), -1, 1)))
    assert angle.max() < 8.0 and np.abs(norm - 1).max() < 0.1
    far = jax.grad(shape.sdf)(jnp.array([3 * R, 0.1 * R, 0.0]))  # beyond the lattice
    assert np.all(np.isfinite(far)) and float(far[0]) > 0.9


def test_window_masks_of_mesh_bodies_match_the_full_grid(sphere):
    _, shape, _ = sphere
    grid = Grid((24, 24, 24), 0.1, [("slip", "slip")] * 3, origin=(-1.2, -1.2, -1.2), dtype=jnp.float32)
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[0, :3, 3] = [-0.5, 0.1, 0.0]
    poses[1, :3, 3] = [0.55, -0.1, 0.05]
    shapes = (shape, shape)
    plan = win.plan_windows(grid, shapes)
    assert plan.groups == ((0, 1),)  # same lattice: evaluated together (vmap)
    bw = raster.window_masks(grid, plan, shapes, jnp.asarray(poses), 0.0)
    un, _ = raster.window_union(grid, plan, bw)
    full = raster.body_masks(grid, shapes, jnp.asarray(poses), 0.0)
    np.testing.assert_allclose(un.chi, jnp.max(full, axis=0), atol=1e-5)  # float32 coordinates
    vol = float(jnp.sum(full[0])) * grid.h ** 3
    assert vol == pytest.approx(4 / 3 * math.pi * R ** 3, rel=0.03)


CASE = """\
name = "mesh-body"
dim = 3
[[bodies]]
name = "body"
shape = { type = "mesh", file = "FILE", scale = 0.5, resolution = 16, offset = [0.1, 0.0, 0.0] }
density_ratio = 1.0
[fluid]
kinematic_viscosity = 1e-3
density = 1000.0
[domain]
size = [1.0, 1.0, 1.0]
reference_at = [0.5, 0.5, 0.5]
cells_per_length = 16
boundaries = { x = "periodic", y = "slip", z = "slip" }
[time]
duration = 0.1
dt = 0.01
"""


def test_case_file_mesh_body(tmp_path, monkeypatch):
    from finray.casefile import build_setup, dump_case, load_case, load_setup

    trimesh.creation.icosphere(subdivisions=2, radius=1.0).export(tmp_path / "ball.stl")
    monkeypatch.chdir(tmp_path)  # a relative file is taken from the current directory
    spec = load_case(CASE.replace("FILE", "ball.stl"))
    assert load_case(dump_case(spec)) == spec
    s = build_setup(spec)
    shape = s.shapes[0]
    assert isinstance(shape, geo.Placed) and isinstance(shape.shape, M.MeshShape)
    assert shape.shape.values.shape == (25, 25, 25)
    assert float(shape.sdf(jnp.array([0.1, 0.0, 0.0]))) == pytest.approx(-0.5, abs=0.02)
    ball = M.load_mesh(tmp_path / "ball.stl", scale=0.5)
    assert float(s.model.mass[0]) == pytest.approx(1000.0 * ball.volume)
    np.testing.assert_allclose(s.model.fluid_density, 1000.0)
    box = trimesh.creation.box()
    trimesh.Trimesh(box.vertices, box.faces[2:]).export(tmp_path / "open.stl")
    with pytest.raises(CaseError, match=r"^case file: bodies\[0\]\.shape: mesh open\.stl is not watertight: "
                                        r"4 open edges$"):
        load_setup(CASE.replace("FILE", "open.stl"))
    with pytest.raises(CaseError, match=r"bodies\[0\]\.shape: mesh gone\.stl: no such file"):
        load_setup(CASE.replace("FILE", "gone.stl"))
    two_d = CASE.replace("dim = 3", "dim = 2")
    with pytest.raises(CaseError, match=r"bodies\[0\]\.shape\.type = 'mesh': a 3D shape in a 2D case"):
        load_case(two_d.replace("FILE", "ball.stl"))


def test_relative_mesh_file_is_taken_from_the_case_files_folder(tmp_path, monkeypatch):
    """A case file in another folder names its mesh relative to itself; the resolved case
    (the run folder's case.toml) names the same file, so a resume from elsewhere finds it."""
    from finray.casefile import build_setup, dump_case, load_case

    folder = tmp_path / "case"
    folder.mkdir()
    trimesh.creation.icosphere(subdivisions=2, radius=1.0).export(folder / "ball.stl")
    (folder / "ball.toml").write_text(CASE.replace("FILE", "ball.stl"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    spec = load_case(folder / "ball.toml")
    assert spec.bodies[0].shape.file == str((folder / "ball.stl").resolve())
    assert isinstance(build_setup(spec).shapes[0].shape, M.MeshShape)
    assert load_case(dump_case(spec)) == spec  # the run folder's copy names the same file
    # the same for a mesh named by --set
    trimesh.creation.icosphere(subdivisions=1, radius=1.0).export(folder / "coarse.stl")
    spec2 = load_case(folder / "ball.toml", overrides={"bodies[0].shape.file": "coarse.stl"})
    assert spec2.bodies[0].shape.file == str((folder / "coarse.stl").resolve())
