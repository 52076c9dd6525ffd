"""Diagnostics against closed forms: Taylor-Green vortex (2D) and ABC Beltrami flow (3D, curl u = u)."""

import jax.numpy as jnp
import numpy as np

from finray.fluid import Grid, flow
from finray.fluid import diagnostics as D

TWO_PI = 2 * np.pi


def tgv_case(n):
    g = Grid((n, n), TWO_PI / n, [("periodic", "periodic")] * 2, dtype=jnp.float64)
    u = g.velocity_from_function(lambda x, y: (np.sin(x) * np.cos(y), -np.cos(x) * np.sin(y)))
    X, Y = (np.asarray(c) for c in g.cell_centers())
    return g, u, X, Y


def test_tgv_vorticity_q_enstrophy_energy_second_order():
    errs = {"w": [], "q": [], "ens": []}
    for n in (32, 64):
        g, u, X, Y = tgv_case(n)
        w = np.asarray(D.vorticity(u, g))
        errs["w"].append(np.abs(w - 2 * np.sin(X) * np.sin(Y)).max())
        q = np.asarray(D.q_criterion(u, g))
        errs["q"].append(np.abs(q - (np.sin(X) ** 2 * np.sin(Y) ** 2 - np.cos(X) ** 2 * np.cos(Y) ** 2)).max())
        errs["ens"].append(abs(float(D.enstrophy(u, g)) / (2 * np.pi ** 2) - 1))  # 1/2 int omega^2
        # kinetic energy 1/2 int |u|^2 = pi^2 (sampled sin^2 sums are exact on the periodic grid)
        np.testing.assert_allclose(float(D.kinetic_energy(u, g)), np.pi ** 2, rtol=1e-12)
        assert float(jnp.max(jnp.abs(D.divergence(u, g)))) < 1e-12
    for k, e in errs.items():
        assert e[1] < 0.01 and np.log2(e[0] / e[1]) > 1.9, (k, e)


def test_beltrami_vorticity_equals_velocity():
    def abc(x, y, z):
        return (np.sin(z) + np.cos(y), np.sin(x) + np.cos(z), np.sin(y) + np.cos(x))

    errs = []
    for n in (16, 32):
        g = Grid((n,) * 3, TWO_PI / n, [("periodic", "periodic")] * 3, dtype=jnp.float64)
        u = g.velocity_from_function(abc)
        w = np.asarray(D.vorticity(u, g))
        assert w.shape == (3, n, n, n)
        exact = np.stack(abc(*(np.asarray(c) for c in g.cell_centers())))  # curl u = u
        errs.append(np.abs(w - exact).max())
    assert errs[1] < 0.02 and np.log2(errs[0] / errs[1]) > 1.9, errs
    # Q of a Beltrami field: Q = (|omega|^2/2 - |S|^2)/2 averages to zero over the box
    # (|S|^2 = |W|^2 on average for a periodic solenoidal field); check it is small on average
    q = np.asarray(D.q_criterion(u, g))
    assert abs(q.mean()) < 1e-3 * np.abs(q).max()


def test_float32_3d_divergence_after_every_projection():
    n = 16
    g = Grid((n,) * 3, TWO_PI / n, [("periodic", "periodic")] * 3, dtype=jnp.float32)
    u = g.velocity_from_function(
        lambda x, y, z: (np.sin(z) + np.cos(y), np.sin(x) + np.cos(z), np.sin(y) + np.cos(x)))
    st, info = flow.run_chunk(flow.initial_state(g, u), 0.05, g, flow.params(g, 0.05), 20)
    assert st.u[0].dtype == jnp.float32
    assert float(jnp.max(info.max_div)) <= 1e-5
