"""Incompressible Navier-Stokes on uniform staggered grids, with immersed bodies.

File per concept (see docs/fluid.md): ``grid`` (MAC grid, boundary conditions, operators),
``poisson`` (FFT/DCT/DST projection), ``advection`` and ``diffusion`` (momentum fluxes), ``immersed``
(masks, Brinkman penalisation, body forces), ``flow`` (one time step, chunks, the driver) and
``diagnostics``.  The package knows nothing about fish or multibody dynamics: it takes masks and
solid velocity fields and returns the flow and the per-body forces and moments.
"""

from finray.fluid.grid import (BC, BC_KINDS, FluidError, Grid, divergence, gradient, inflow,
                               laplacian, noslip, outflow, periodic, slip)
from finray.fluid.poisson import pressure_projection, solve_poisson

__all__ = [
    "BC", "BC_KINDS", "FluidError", "Grid", "divergence", "gradient", "inflow", "laplacian",
    "noslip", "outflow", "periodic", "slip", "pressure_projection", "solve_poisson",
]
