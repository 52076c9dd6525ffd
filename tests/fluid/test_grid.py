"""MAC grid: layout, boundary-condition validation, operators on polynomials (exact by construction)."""

import jax.numpy as jnp
import numpy as np
import pytest

from finray.errors import FinrayError
from finray.fluid import BC_KINDS, FluidError, Grid, divergence, gradient, inflow, laplacian, noslip
from finray.fluid.grid import face_average, pad_component


def test_layout_and_coordinates():
    g = Grid((8, 6), 0.5, [("periodic", "periodic"), ("noslip", "outflow")], origin=(1.0, -1.0))
    assert g.face_shape(0) == (8, 6) and g.face_shape(1) == (8, 7)
    np.testing.assert_allclose(g.coords(0), 1.25 + 0.5 * np.arange(8))
    np.testing.assert_allclose(g.coords(1, staggered=True), -1.0 + 0.5 * np.arange(7))
    assert g.dtype == jnp.float32 and g.cell_centers()[0].dtype == jnp.float32
    assert not g.pressure_singular
    assert Grid((8, 6), 0.5, [("periodic",) * 2, ("noslip", "slip")]).pressure_singular


def test_unknown_bc_name_is_a_clear_error():
    with pytest.raises(FluidError) as e:
        Grid((8, 8), 0.1, [("periodic", "periodic"), ("wall", "noslip")])
    msg = str(e.value)
    assert isinstance(e.value, FinrayError)
    assert "y-" in msg and "'wall'" in msg and all(k in msg for k in BC_KINDS)


@pytest.mark.parametrize("bcs, words", [
    ([("periodic", "noslip"), ("noslip", "noslip")], ["periodic", "x-", "x+"]),
    ([(noslip((1.0, 0.0)), "noslip"), ("noslip", "noslip")], ["x-", "normal"]),
    ([("slip", "slip"), (inflow(None), "outflow")], ["inflow", "y-"]),
])
def test_inconsistent_bcs(bcs, words):
    with pytest.raises(FluidError) as e:
        Grid((8, 8), 0.1, bcs)
    assert all(w in str(e.value) for w in words)


def test_bad_grid_parameters():
    with pytest.raises(FluidError, match="spacing"):
        Grid((8, 8), 0.0, [("periodic",) * 2] * 2)
    with pytest.raises(FluidError, match="2D or 3D"):
        Grid((8,), 0.1, [("periodic",) * 2])


BCS = [("periodic", "periodic"), ("noslip", "outflow"), ("slip", "slip")]


def test_divergence_and_gradient_of_linear_fields_are_exact():
    """Centred differences are exact on linear fields (any spacing, any BC in the interior)."""
    g = Grid((7, 9), 0.3, [("noslip", "outflow"), ("slip", "slip")], dtype=jnp.float64)
    u = g.velocity_from_function(lambda x, y: (2.0 * x + y, -3.0 * y + x))
    np.testing.assert_allclose(np.asarray(divergence(u, g)), -1.0, atol=1e-12)
    X, Y = g.cell_centers()
    gx, gy = gradient(4.0 * X - 2.0 * Y, g)
    np.testing.assert_allclose(np.asarray(gx)[1:-1], 4.0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(gy)[:, 1:-1], -2.0, atol=1e-12)
    # Neumann faces carry no gradient (their velocity is prescribed)
    assert float(jnp.max(jnp.abs(gx[0]))) == 0.0 and float(jnp.max(jnp.abs(gy[:, [0, -1]]))) == 0.0


def test_laplacian_of_quadratic_in_the_interior():
    g = Grid((8, 8, 6), 0.25, [("periodic",) * 2, ("noslip",) * 2, ("outflow",) * 2], dtype=jnp.float64)
    X, Y, Z = g.cell_centers()
    L = np.asarray(laplacian(Y ** 2 + 3.0 * Z ** 2, g))
    np.testing.assert_allclose(L[:, 1:-1, 1:-1], 8.0, atol=1e-10)


def test_dirichlet_gradient_uses_zero_on_the_face():
    g = Grid((6, 4), 0.5, [("noslip", "outflow"), ("periodic", "periodic")], dtype=jnp.float64)
    p = jnp.ones(g.shape)
    gx, _ = gradient(p, g)
    np.testing.assert_allclose(np.asarray(gx[-1]), -1.0 / 0.25)  # (0 - 1) / (h/2)


def test_ghost_cells():
    g = Grid((6, 5), 1.0, [(noslip((0.0, 2.0)), "outflow"), ("slip", "noslip")], dtype=jnp.float64)
    u = g.velocity_from_function(lambda x, y: (x + 0 * y, y + x))
    # tangential v at x- no-slip wall moving with v = 2: ghost = 2*2 - v_interior
    P = pad_component(u[1], 1, 0, g, 0.0, ng=2)
    np.testing.assert_allclose(np.asarray(P[1]), 4.0 - np.asarray(u[1][0]))
    np.testing.assert_allclose(np.asarray(P[0]), 4.0 - np.asarray(u[1][1]))
    # normal u at the x- wall face: odd reflection about the face
    P = pad_component(u[0], 0, 0, g, 0.0, ng=2)
    np.testing.assert_allclose(np.asarray(P[1]), 2 * np.asarray(u[0][0]) - np.asarray(u[0][1]))
    # outflow: zero gradient
    np.testing.assert_allclose(np.asarray(P[-1]), np.asarray(u[0][-1]))
    # slip (y-): tangential u mirrored evenly
    P = pad_component(u[0], 0, 1, g, 0.0, ng=1)
    np.testing.assert_allclose(np.asarray(P[:, 0]), np.asarray(u[0][:, 0]))


def test_face_average_periodic_and_bounded():
    g = Grid((4, 4), 1.0, [("periodic",) * 2, ("noslip",) * 2], dtype=jnp.float64)
    c = jnp.arange(16.0).reshape(4, 4)
    fx = face_average(c, 0, g)
    np.testing.assert_allclose(np.asarray(fx[0]), 0.5 * (np.asarray(c[0]) + np.asarray(c[3])))
    fy = face_average(c, 1, g)
    assert fy.shape == (4, 5)
    np.testing.assert_allclose(np.asarray(fy[:, 0]), np.asarray(c[:, 0]))
