"""finray: self-propelled biomimetic swimmers.

A tree-like multibody dynamics (MBD) engine coupled to an incompressible
Navier-Stokes solver on Cartesian grids, written in JAX.

Double precision is enabled for JAX at import: the MBD runs in float64
(its matrices are tiny); fluid arrays choose their dtype explicitly
(float32 by default).
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"

from finray.errors import FinrayError, ModelError, CaseError  # noqa: E402

__all__ = ["__version__", "FinrayError", "ModelError", "CaseError"]
