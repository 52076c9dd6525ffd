"""Flow diagnostics at cell centres: vorticity, Q-criterion, divergence, kinetic energy, enstrophy,
viscous dissipation.

Definitions: vorticity ``omega = curl u``; ``Q = (|W|^2 - |S|^2)/2`` with ``S``, ``W`` the symmetric
and antisymmetric parts of ``grad u`` (Hunt, Wray & Moin 1988); kinetic energy
``1/2 sum |u|^2 h^d`` (per unit density); enstrophy ``1/2 sum |omega|^2 h^d``; viscous dissipation
``2 nu sum D:D h^d`` (per unit density; Batchelor 1967, eq. 3.4.5), ``D`` the rate of strain.
Kinetic energy and dissipation take an optional solid fraction (the union mask of immersed
bodies) to count the fluid's share only.
"""

from __future__ import annotations

import jax.numpy as jnp

from finray.fluid.grid import Grid, _take, cell_average
from finray.fluid.grid import divergence as _divergence
from finray.fluid.immersed import _central, strain_rate

__all__ = ["snapshot_fields", "velocity_gradient", "vorticity", "q_criterion", "divergence", "kinetic_energy", "enstrophy",
           "viscous_dissipation"]


def velocity_gradient(u, grid: Grid):
    """``G[a][b] = d u_a / d x_b`` at cell centres, array (d, d, *cells)."""
    d, h = grid.ndim, grid.h
    rows = []
    for a in range(d):
        ua = u[a]
        uc = cell_average(ua, a, grid)
        row = []
        for b in range(d):
            if b == a:
                row.append((jnp.roll(ua, -1, a) - ua) / h if grid.is_periodic(a)
                           else (_take(ua, a, 1, None) - _take(ua, a, 0, -1)) / h)
            else:
                row.append(_central(uc, b, grid))
        rows.append(jnp.stack(row))
    return jnp.stack(rows)


def snapshot_fields(u, grid: Grid):
    """The velocity, vorticity and Q-criterion of a field snapshot at cell centres, in the layout
    VTK cell arrays take: velocity ``(*cells, 3)`` (cell averages of the faces; the third
    component zero in 2D), vorticity ``(*cells)`` in 2D, ``(*cells, 3)`` in 3D, and Q ``(*cells)``
    (one velocity gradient for both)."""
    d = grid.ndim
    uc = [cell_average(u[a], a, grid) for a in range(d)]
    if d == 2:
        uc.append(jnp.zeros_like(uc[0]))
    G = velocity_gradient(u, grid)
    w = _vorticity_of(G)
    return jnp.stack(uc, axis=-1), (w if d == 2 else jnp.moveaxis(w, 0, -1)), _q_of(G)


def _vorticity_of(G):
    if G.shape[0] == 2:
        return G[1, 0] - G[0, 1]
    return jnp.stack([G[2, 1] - G[1, 2], G[0, 2] - G[2, 0], G[1, 0] - G[0, 1]])


def _q_of(G):
    S = 0.5 * (G + jnp.swapaxes(G, 0, 1))
    W = 0.5 * (G - jnp.swapaxes(G, 0, 1))
    return 0.5 * (jnp.sum(W ** 2, axis=(0, 1)) - jnp.sum(S ** 2, axis=(0, 1)))


def vorticity(u, grid: Grid):
    """Vorticity at cell centres: a scalar field in 2D, (3, *cells) in 3D."""
    return _vorticity_of(velocity_gradient(u, grid))


def q_criterion(u, grid: Grid):
    """Q = (|W|^2 - |S|^2) / 2 (Hunt, Wray & Moin 1988); positive in vortex cores."""
    return _q_of(velocity_gradient(u, grid))


def divergence(u, grid: Grid):
    """Discrete (MAC) divergence at cell centres."""
    return _divergence(u, grid)


def kinetic_energy(u, grid: Grid, solid=None):
    """``1/2 sum_faces u_a^2 h^d`` (each component on its own faces; boundary faces weighted 1/2).

    ``solid``: optional solid fraction on the faces (a face tuple, e.g. the union mask
    ``chi_face``); each face is then weighted by its fluid fraction ``1 - solid``.
    """
    tot = 0.0
    for a, ua in enumerate(u):
        w = jnp.ones(ua.shape[a], ua.dtype)
        if not grid.is_periodic(a):
            w = w.at[0].set(0.5).at[-1].set(0.5)
        shp = [1] * grid.ndim
        shp[a] = -1
        e = w.reshape(shp) * ua ** 2
        if solid is not None:
            e = (1 - solid[a]) * e
        tot = tot + jnp.sum(e)
    return 0.5 * tot * grid.h ** grid.ndim


def enstrophy(u, grid: Grid):
    """``1/2 sum |omega|^2 h^d`` with the cell-centred vorticity."""
    w = vorticity(u, grid)
    return 0.5 * jnp.sum(w ** 2) * grid.h ** grid.ndim


def viscous_dissipation(u, grid: Grid, nu, solid=None):
    """``2 nu sum_cells D:D h^d``, the rate at which viscosity turns kinetic energy into heat.

    ``D`` the rate of strain at cell centres (:func:`finray.fluid.immersed.strain_rate`), per
    unit density; ``solid``: optional solid fraction at the cells (the union mask ``chi``), each
    cell then weighted by ``1 - solid`` (rigid bodies have ``D = 0`` in their interior anyway).
    """
    DD = jnp.sum(strain_rate(u, grid) ** 2, axis=(0, 1))
    if solid is not None:
        DD = (1 - solid) * DD
    return 2 * nu * jnp.sum(DD) * grid.h ** grid.ndim
