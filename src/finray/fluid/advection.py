"""Convective momentum fluxes on the MAC grid, conservative form ``div(u_rel (x) u)``.

The flux of ``u_a`` through an interface is ``v * q`` with ``v`` the interpolated transport velocity
(lab velocity minus the frame velocity, methods.md 4.4) and ``q`` a reconstruction of ``u_a`` at the
interface.  Schemes:

* ``"quick"`` (default): Leonard's QUICK (1979, Comput. Methods Appl. Mech. Eng. 19, 59), third
  order upwind-biased, written as ``q = q_U + psi(r) (q_D - q_U) / 2`` with ``psi = (3 + r)/4`` and
  bounded by the TVD limiter ``psi = max(0, min(2r, (3 + r)/4, 2))`` (Sweby 1984 region; the
  "limited QUICK" of Waterson & Deconinck 2007, J. Comput. Phys. 224, 182).  Bounded, so
  under-resolved flows stay stable without a turbulence model.
* ``"central"``: second-order central interpolation (not bounded; for verification).
* ``"upwind"``: first-order upwind (for tests of boundedness).
"""

from __future__ import annotations

import jax.numpy as jnp

SCHEMES = ("quick", "central", "upwind")


def _limited_quick_face(uu, u, d):
    """Face value from upwind-upwind ``uu``, upwind ``u`` and downwind ``d`` values."""
    d1 = u - uu
    d2 = d - u
    a, b = jnp.abs(d1), jnp.abs(d2)
    lim = jnp.minimum(jnp.minimum(2 * a, 0.25 * (3 * b + a)), 2 * b)
    return u + 0.5 * jnp.where(d1 * d2 > 0, jnp.sign(d2) * lim, 0.0)


def reconstruct(qm1, q0, q1, q2, vel, scheme: str = "quick"):
    """Value at the interface between ``q0`` and ``q1`` (neighbours ``qm1``, ``q2``), upwinded by ``vel``."""
    if scheme == "central":
        return 0.5 * (q0 + q1)
    if scheme == "upwind":
        return jnp.where(vel >= 0, q0, q1)
    if scheme == "quick":
        pos = vel >= 0  # pick the upwind-biased stencil first, then limit once
        return _limited_quick_face(jnp.where(pos, qm1, q2), jnp.where(pos, q0, q1), jnp.where(pos, q1, q0))
    raise ValueError(f"unknown advection scheme {scheme!r}; valid: {', '.join(SCHEMES)}")


def convective_flux(qm1, q0, q1, q2, vel, scheme: str = "quick"):
    """Convective flux ``vel * q_face`` at the interfaces."""
    return vel * reconstruct(qm1, q0, q1, q2, vel, scheme)
