"""Pressure solver: transforms against scipy.fft, exact inversion, exact projection (methods.md 4.1)."""

import itertools

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.fft as sfft

from finray.fluid import Grid, divergence, laplacian, pressure_projection, solve_poisson
from finray.fluid import poisson
from finray.fluid.grid import FluidError, inflow

from conftest import AXIS_PAIRS, random_velocity


@pytest.mark.parametrize("n", [5, 8, 13])
@pytest.mark.parametrize("name, ref", [
    ("dct2", lambda x: sfft.dct(x, 2, norm="ortho", axis=0)),
    ("idct2", lambda x: sfft.idct(x, 2, norm="ortho", axis=0)),
    ("dst2", lambda x: sfft.dst(x, 2, norm="ortho", axis=0)),
    ("idst2", lambda x: sfft.idst(x, 2, norm="ortho", axis=0)),
    ("dct4", lambda x: sfft.dct(x, 4, norm="ortho", axis=0)),
    ("dst4", lambda x: sfft.dst(x, 4, norm="ortho", axis=0)),
])
def test_transforms_match_scipy(name, ref, n, rng):
    x = rng.standard_normal((n, 3))
    for dt, tol in ((jnp.float64, 1e-13), (jnp.float32, 2e-6)):
        got = np.asarray(getattr(poisson, name)(jnp.asarray(x, dt), axis=0))
        assert got.dtype == np.dtype(dt)  # no silent precision change (methods.md pitfall 8)
        np.testing.assert_allclose(got, ref(x), atol=tol * np.abs(x).sum())


@pytest.mark.parametrize("kind", ["fft", "dct2", "dst2", "dct4", "dst4"])
def test_eigenvalues_are_those_of_the_3_point_operator(kind):
    """Dense check: the transform diagonalises the 1D MAC Laplacian with the tabulated eigenvalues."""
    n, h = 9, 0.3
    bcs = {"fft": ("periodic", "periodic"), "dct2": ("noslip", "slip"), "dst2": ("outflow", "outflow"),
           "dct4": ("noslip", "outflow"), "dst4": ("outflow", "inflow")}[kind]
    if kind == "dst4":
        bcs = ("outflow", "slip")
    g = Grid((n, 4), h, [bcs, ("periodic", "periodic")], dtype=jnp.float64)
    assert poisson.axis_transform(g, 0) == kind
    # dense operator along x from the grid's own laplacian
    A = np.stack([np.asarray(laplacian(jnp.asarray(np.outer(e, np.ones(4))), g))[:, 0]
                  for e in np.eye(n)], axis=1)
    lam = poisson.eigenvalues(n, h, kind)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(0.5 * (A + A.T))), np.sort(lam), atol=1e-10)


GRIDS_2D = list(itertools.product(AXIS_PAIRS, AXIS_PAIRS))
GRIDS_3D = [(("periodic", "periodic"), ("noslip", "outflow"), ("slip", "slip")),
            (("outflow", "outflow"), ("periodic", "periodic"), ("noslip", "noslip")),
            (("outflow", "slip"), ("noslip", "noslip"), ("outflow", "noslip")),
            # three DCT-II / DST-II axes (the per-axis solve), and none (the spectral one in 3D)
            (("noslip", "noslip"), ("slip", "noslip"), ("noslip", "slip")),
            (("outflow", "outflow"),) * 3,
            (("noslip", "outflow"), ("periodic", "periodic"), ("outflow", "slip"))]


@pytest.mark.parametrize("bcs", GRIDS_2D + GRIDS_3D)
def test_solver_inverts_discrete_laplacian(bcs, rng):
    shape = (12, 10) if len(bcs) == 2 else (8, 6, 7)
    g = Grid(shape, 0.1, list(bcs), dtype=jnp.float64)
    p = rng.standard_normal(shape)
    if g.pressure_singular:
        p -= p.mean()
    q = solve_poisson(laplacian(jnp.asarray(p), g), g)
    np.testing.assert_allclose(np.asarray(q), p, atol=1e-11)


@pytest.mark.parametrize("bcs", GRIDS_2D + GRIDS_3D)
@pytest.mark.parametrize("dtype, tol", [(jnp.float32, 5e-6), (jnp.float64, 2e-14)])
def test_projection_divergence_is_round_off(bcs, dtype, tol, rng):
    """Random O(1) face velocities: dimensionless max |div u| h / max |u| after one projection.

    (A random field is the worst case: |div u| ~ 50 before projection.  The absolute 1e-5 float32
    bound of the issue is checked on flows in test_flow.py.)
    """
    shape = (16, 12) if len(bcs) == 2 else (8, 6, 7)
    g = Grid(shape, 1.0 / 16, list(bcs), dtype=dtype)
    u = random_velocity(g, rng, dtype)
    v, phi = pressure_projection(u, g)
    assert v[0].dtype == np.dtype(dtype) and phi.dtype == np.dtype(dtype)
    d0 = float(jnp.max(jnp.abs(divergence(u, g))))
    d1 = float(jnp.max(jnp.abs(divergence(v, g))))
    assert d0 > 10.0  # the test field is far from solenoidal
    umax = max(float(jnp.max(jnp.abs(c))) for c in v)
    assert d1 * g.h / umax <= tol, (d0, d1)


def test_projection_keeps_solenoidal_field_and_is_idempotent(rng):
    g = Grid((16, 12), 0.1, [("noslip", "outflow"), ("periodic", "periodic")], dtype=jnp.float64)
    v, _ = pressure_projection(random_velocity(g, rng, jnp.float64), g)
    w, phi = pressure_projection(v, g)
    for a, b in zip(v, w):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-12)
    assert float(jnp.max(jnp.abs(phi))) < 1e-12


def test_projection_with_target_divergence(rng):
    g = Grid((16, 16), 0.1, [("periodic", "periodic")] * 2, dtype=jnp.float64)
    target = rng.standard_normal(g.shape)
    target -= target.mean()
    v, _ = pressure_projection(random_velocity(g, rng, jnp.float64), g, jnp.asarray(target))
    np.testing.assert_allclose(np.asarray(divergence(v, g)), target, atol=1e-11)


def test_projection_takes_the_target_as_a_residual_callable(rng):
    """A target given as ``residual(div) -> div - target`` (a source subtracted where it is
    nonzero) projects exactly as the same target given as an array."""
    g = Grid((16, 12), 0.1, [("noslip", "noslip"), ("periodic", "periodic")], dtype=jnp.float64)
    target = np.zeros(g.shape)
    target[4:9, 3:7] = rng.standard_normal((5, 4))
    target[4:9, 3:7] -= target[4:9, 3:7].mean()
    t = jnp.asarray(target)
    u = random_velocity(g, rng, jnp.float64)
    v_arr, phi_arr = pressure_projection(u, g, t)
    v_fun, phi_fun = pressure_projection(u, g, lambda div: div.at[4:9, 3:7].add(-t[4:9, 3:7]))
    np.testing.assert_allclose(np.asarray(divergence(v_fun, g)), target, atol=1e-11)
    np.testing.assert_array_equal(np.asarray(phi_fun), np.asarray(phi_arr))
    for a in range(2):
        np.testing.assert_array_equal(np.asarray(v_fun[a]), np.asarray(v_arr[a]))


@pytest.mark.parametrize("target, message", [
    ("zero", "divergence target must be None, a callable residual(div) or an array of the cell shape (16, 12), got str"),
    (np.zeros((12, 16)), "divergence target must be None, a callable residual(div) or an array of the cell shape "
                         "(16, 12), got ndarray (12, 16)"),
    (lambda div: div[:-1], "the divergence target's residual returned shape (15, 12), expected the cell shape (16, 12)"),
])
def test_projection_refuses_a_target_of_the_wrong_kind_or_shape(target, message, rng):
    g = Grid((16, 12), 0.1, [("noslip", "noslip"), ("periodic", "periodic")], dtype=jnp.float64)
    with pytest.raises(FluidError) as e:
        pressure_projection(random_velocity(g, rng, jnp.float64), g, target)
    assert str(e.value) == message


@pytest.mark.parametrize("bcs", GRIDS_2D + GRIDS_3D)
@pytest.mark.parametrize("dtype, tol", [(jnp.float32, 1e-5), (jnp.float64, 1e-11)])
def test_projection_absolute_divergence_smooth_field(bcs, dtype, tol):
    """A smooth, strongly divergent field with max |u| = 1 on a unit box (h = 1/16): absolute
    max |div u| after one projection, the bound of the issue (1e-5 in float32, ~1e-12 in float64).
    The field's divergence is O(20), far more than a time step produces, so in float32 one
    iterative refinement (``refine=1``) is used; the floor is then ~ 4 eps max|u| / h."""
    shape = (16, 12) if len(bcs) == 2 else (16, 12, 8)
    g = Grid(shape, 1.0 / 16, list(bcs), dtype=dtype)

    def field(*x):
        s = sum(np.sin(2.1 * (k + 1) * xk + 0.3 * k) for k, xk in enumerate(x))
        return tuple(np.cos(1.7 * x[a]) * s for a in range(len(x)))

    from conftest import zero_wall_normals
    u = zero_wall_normals(g, [np.asarray(c, np.float64) for c in g.velocity_from_function(field)])
    umax = max(np.abs(c).max() for c in u)
    u = tuple(jnp.asarray(c / umax, dtype) for c in u)
    v, _ = pressure_projection(u, g, refine=1 if dtype == jnp.float32 else 0)
    assert float(jnp.max(jnp.abs(divergence(u, g)))) > 1.0
    assert float(jnp.max(jnp.abs(divergence(v, g)))) <= tol


@pytest.mark.parametrize("bcs", GRIDS_2D)
@pytest.mark.parametrize("shape", [(12, 10), (9, 7)])
def test_spectral_solve_matches_per_axis_transforms(bcs, shape, rng):
    """The one-FFT spectral solve and the per-axis transforms are two derivations of one inverse."""
    g = Grid(shape, 0.1, list(bcs), dtype=jnp.float64)
    f = rng.standard_normal(shape)
    if g.pressure_singular:
        f -= f.mean()
    a = np.asarray(poisson._solve_spectral(jnp.asarray(f), g))
    b = np.asarray(poisson._solve_by_axes(jnp.asarray(f), g))
    np.testing.assert_allclose(a, b, atol=1e-12 * np.abs(b).max())


@pytest.mark.parametrize("bcs", GRIDS_2D[:2])
def test_warm_started_projection_is_the_cold_one(bcs, rng):
    """``start`` changes only the route: u - grad(start) projected, phi = start + dphi, so in float64
    the velocity and the potential equal the cold projection's to round-off, for any guess."""
    g = Grid((12, 10), 0.1, list(bcs), dtype=jnp.float64)
    u = random_velocity(g, rng, jnp.float64)
    target = jnp.asarray(rng.standard_normal(g.shape))
    if g.pressure_singular:
        target = target - jnp.mean(target)
    v0, phi0 = pressure_projection(u, g, target)
    guess = phi0 * 0.9 + 0.1 * jnp.asarray(rng.standard_normal(g.shape))
    v1, phi1 = pressure_projection(u, g, target, start=guess)
    for a, b in zip(v0, v1):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), atol=1e-12)
    off = 0.0 if not g.pressure_singular else float(jnp.mean(phi1 - phi0))
    np.testing.assert_allclose(np.asarray(phi1) - off, np.asarray(phi0), atol=1e-12)


def _big_potential_field(g, s=0.01):
    """Walls on a unit box: a solenoidal field (the curl of sin^2(pi x) sin^2(pi y)) plus ``s``
    times the gradient of the lowest cosine mode, the part of a projection whose float32
    round-off grows with the Laplacian's condition number; max |u| = 1."""
    (x0, y0), (x1, y1) = g.face_centers(0), g.face_centers(1)
    k = np.pi
    ux = np.sin(k * x0) ** 2 * k * np.sin(2 * k * y0) - s * k * np.sin(k * x0) * np.cos(k * y0)
    uy = -k * np.sin(2 * k * x1) * np.sin(k * y1) ** 2 - s * k * np.cos(k * x1) * np.sin(k * y1)
    ux, uy = np.asarray(ux), np.asarray(uy)
    m = max(np.abs(ux).max(), np.abs(uy).max())
    return tuple(jnp.asarray(c / m, jnp.float32) for c in (ux, uy))


def test_warm_start_removes_the_float32_round_off_of_a_large_potential():
    """Float32, 256^2 walls, a field whose potential part is 1% of it (a stage's pressure
    impulse): the cold projection leaves ~2e-4 of divergence (round-off ~ eps kappa |phi|); one
    refinement solve brings it to the ~2e-5 floor.  A warm start from 0.99 phi (the guess of
    ``flow.stage_projection`` is the previous stage's potential) does the same at the cost of one
    gradient, and from 0.9 phi about 10% of the cold excess remains: the round-off scales with
    ``|phi - start|``."""
    g = Grid((256, 256), 1.0 / 256, [("noslip", "noslip")] * 2, dtype=jnp.float32)
    u = _big_potential_field(g)
    g64 = Grid((256, 256), 1.0 / 256, [("noslip", "noslip")] * 2, dtype=jnp.float64)
    phi = pressure_projection(tuple(c.astype(jnp.float64) for c in u), g64)[1]

    def div(**kw):
        return float(jnp.max(jnp.abs(divergence(pressure_projection(u, g, **kw)[0], g))))

    cold, refined = div(refine=0), div(refine=1)
    near = div(refine=0, start=(0.99 * phi).astype(jnp.float32))
    far = div(refine=0, start=(0.9 * phi).astype(jnp.float32))
    assert cold > 5 * refined  # the set-up shows the round-off that refinement removes
    assert near <= 1.5 * refined
    assert far <= 1.5 * refined + 0.15 * cold and far * 3 <= cold


@pytest.mark.parametrize("flag", [True, False])
def test_conditional_refinement(flag):
    """``refine_if`` adds one refinement solve where it is true: the result is then the
    ``refine=1`` projection's, and the ``refine=0`` one's where it is false (bit for bit)."""
    g = Grid((256, 256), 1.0 / 256, [("noslip", "noslip")] * 2, dtype=jnp.float32)
    u = _big_potential_field(g)
    got = pressure_projection(u, g, refine=0, refine_if=jnp.asarray(flag))
    want = pressure_projection(u, g, refine=1 if flag else 0)
    for a, b in zip(got[0] + (got[1],), want[0] + (want[1],)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("bcs", [
    [(inflow([0.0, 0.0, 0.0]), "outflow"), "slip", "slip"],  # the pufferfish's: DCT-IV along x, DCT-II across
    ["noslip", "noslip", "periodic"],
])
def test_compiled_per_axis_solve_carries_no_grid_sized_constant(bcs):
    # The symbol 1/Lambda is built in the graph from the axes' eigenvalue vectors. Made on the
    # host it entered each compiled solve as a full-grid constant that XLA folded through the
    # transforms' reshapes, seconds per copy on the fine pufferfish grid (docs/fluid.md note 5).
    import re

    import jax

    g = Grid((24, 16, 12), 0.1, bcs)
    f = jnp.zeros(g.shape, jnp.float32)
    text = jax.jit(lambda f: solve_poisson(f, g)).lower(f).compile().as_text()
    sizes = [int(np.prod([int(n) for n in dims.split(",")]))
             for dims in re.findall(r"\[([0-9,]+)\][^\n]*? constant\(", text)]
    assert max(sizes, default=0) < 24 * 16 * 12 // 4, sizes
