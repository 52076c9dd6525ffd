"""Viscous momentum flux: second-order central ``-nu (u_{k+1} - u_k) / h`` at each interface.

Its divergence is the compact 3-point Laplacian ``nu (u_{k+1} - 2 u_k + u_{k-1}) / h^2`` per axis;
boundary values enter through the ghost cells of :func:`finray.fluid.grid.pad_component`
(wall mirror ``2 U - u``, second order at the wall in the global error).
"""

from __future__ import annotations


def viscous_flux(q0, q1, nu, h):
    """Diffusive flux of a component between neighbours ``q0`` and ``q1`` (spacing ``h``)."""
    return -nu * (q1 - q0) / h
