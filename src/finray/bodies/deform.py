"""Prescribed deformation maps: the fin-ray model of the reference paper (eqs. 24-29).

A fin is a thin sheet of rays in its own x-z plane, fanning out from the origin at
angles ``theta`` from the x axis and ``rho`` along each ray. Each ray turns about
the fin's base axis ``k`` (its z axis for a caudal fin hinged on a vertical base
line, its x axis for a dorsal or anal fin along the body) by

    phi(theta, t) = A(theta) sin(omega t + psi(theta))        (eqs. 24, 27)

so that rays of different amplitude and phase bend the sheet (cupping, travelling
waves). A material point ``(rho, theta)`` at rest ``r0 = rho e(theta)`` moves to
``Rot(k, phi) r0`` with velocity ``phi_dot (k x r)``.

For the grid, :meth:`FinRays.sdf` gives an approximate signed distance to the
deformed sheet of thickness ``thickness``: exact for a flat, unbent sheet, first-order
near the surface of a bent one (the offset about the base axis divided by its gradient,
which grows where ``phi`` varies across the rays and twists the sheet), and
:meth:`FinRays.velocity` the deformation velocity field ``phi_dot(theta(x)) k x x``,
exact on the sheet. Amplitude and phase laws of the paper's cases are
:class:`RayPolynomial` (eqs. 25, 28) and :class:`RayCosine` (eq. 29).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from finray.bodies.geometry import dot_last
from finray.errors import ModelError
from finray.pytrees import pytree_dataclass

__all__ = ["RayPolynomial", "RayCosine", "FinRays"]


_pytree = pytree_dataclass


def _real_dtype(x):
    """The floating dtype of ``x`` (float for integer input): the laws and the distance are
    evaluated in the precision of the points, so a float32 grid's masks stay float32."""
    dt = jnp.result_type(x)
    return dt if jnp.issubdtype(dt, jnp.floating) else jnp.result_type(float)


def _interp_linear(x, xp, fp):
    """``jnp.interp(x, xp, fp)`` for a short increasing table: ``fp_0 + sum_i s_i clip(x - xp_i,
    0, xp_{i+1} - xp_i)`` with the slopes ``s_i`` of the segments, constant beyond the ends (one
    elementwise pass; ``jnp.interp`` searches the table in a loop)."""
    out = jnp.broadcast_to(fp[0], jnp.shape(x)).astype(jnp.result_type(x, fp))
    for i in range(xp.shape[0] - 1):
        w = xp[i + 1] - xp[i]
        out = out + (fp[i + 1] - fp[i]) / w * jnp.clip(x - xp[i], 0.0, w)
    return out


@_pytree(static=("degrees", "even"))
class RayPolynomial:
    """``f(theta) = sum_i c_i theta^i`` (lowest power first).

    ``degrees=True``: ``theta`` and ``f`` in degrees (case 3, Table 2:
    ``A = 16 - 0.4677 theta + 0.0068 theta^2`` is ``RayPolynomial((16, -0.4677, 0.0068), True)``).
    ``even=True``: evaluated at ``|theta|``, for a fin symmetric about its ``theta = 0`` ray
    (case 3's axisymmetric caudal fin, rays at +-7.5 ... +-37.5 deg).
    """

    coeffs: Any
    degrees: bool = False
    even: bool = False

    def __call__(self, theta):
        theta = jnp.abs(theta) if self.even else theta
        th = jnp.rad2deg(theta) if self.degrees else theta
        c = jnp.asarray(self.coeffs, dtype=_real_dtype(th))
        val = jnp.polyval(c[::-1], th)
        return jnp.deg2rad(val) if self.degrees else val


@_pytree
class RayCosine:
    """``f(theta) = a1 + a2 cos(theta w)`` (case 4 caudal fin, eq. 29)."""

    a1: Any
    a2: Any
    w: Any

    def __call__(self, theta):
        return self.a1 + self.a2 * jnp.cos(theta * self.w)


@_pytree(static=("axis",))
class FinRays:
    """A deformable fin of rays (see module docstring).

    ``theta_chord``: ray angles (rad, increasing) and ``chord``: ray lengths there
    (piecewise-linear between them; the planform). ``axis``: ``"z"`` or ``"x"``,
    the base axis the rays turn about.
    """

    theta_chord: Any
    chord: Any
    amplitude: Any
    phase: Any
    omega: Any
    thickness: Any
    axis: str = "z"

    def __post_init__(self):
        from finray.bodies.geometry import concrete

        if not concrete(self.theta_chord, self.chord, self.thickness):
            return
        th = np.asarray(self.theta_chord, dtype=float)
        ch = np.asarray(self.chord, dtype=float)
        if th.ndim != 1 or th.shape != ch.shape or th.size < 2 or np.any(np.diff(th) <= 0):
            raise ModelError("fin rays: 'theta_chord' must increase and match 'chord' in length (>= 2)")
        if np.any(ch <= 0) or not np.all(np.isfinite(ch)):
            raise ModelError(f"fin rays: chords must be positive, got {ch.tolist()}")
        if not np.isfinite(self.thickness) or self.thickness <= 0:
            raise ModelError(f"fin rays: thickness must be positive, got {self.thickness}")
        if self.axis not in ("x", "z"):
            raise ModelError(f"fin rays: axis must be 'x' or 'z', got {self.axis!r}")
        lo, hi = (-np.pi / 2, np.pi / 2) if self.axis == "z" else (0.0, np.pi)
        if th[0] <= lo or th[-1] >= hi:
            raise ModelError(
                f"fin rays: ray angles must lie in ({lo:.4g}, {hi:.4g}) rad for a fin turning about its "
                f"{self.axis} axis (the fin on one side of its base line), got {th[0]:.4g}..{th[-1]:.4g}")

    dim = 3

    # --- frames: k the base axis, kp the other in-plane axis, n = k x kp out of plane
    def _frame(self, dtype=float):
        ex, ey, ez = jnp.eye(3, dtype=dtype)
        if self.axis == "z":
            return ez, ex, jnp.cross(ez, ex)  # n = +y
        return ex, ez, jnp.cross(ex, ez)  # n = -y

    def _clock(self, theta, t):
        """``omega t`` reduced modulo ``2 pi`` in the precision of ``t``, then in that of ``theta``
        (a float32 grid keeps its phase accurate over many periods)."""
        wt = jnp.mod(jnp.asarray(self.omega, jnp.result_type(t, float)) * t, 2 * np.pi)
        return wt.astype(_real_dtype(theta))

    def phi(self, theta, t):
        return self.amplitude(theta) * jnp.sin(self._clock(theta, t) + self.phase(theta))

    def phi_dot(self, theta, t):
        omega = jnp.asarray(self.omega, _real_dtype(theta))
        return self.amplitude(theta) * omega * jnp.cos(self._clock(theta, t) + self.phase(theta))

    def ray_angle(self, along, perp):
        """``theta`` of the rest ray through axial coordinate ``along`` and radius ``perp``."""
        return jnp.arctan2(along, perp) if self.axis == "z" else jnp.arctan2(perp, along)

    def material_point(self, rho, theta, t):
        """Deformed position of the material point ``(rho, theta)``."""
        k, kp, n = self._frame()
        e = jnp.array([1.0, 0.0, 0.0]) * jnp.cos(theta) + jnp.array([0.0, 0.0, 1.0]) * jnp.sin(theta)
        r0 = rho * e
        a, s = jnp.dot(r0, k), jnp.dot(r0, kp)
        ph = self.phi(theta, t)
        return a * k + s * (jnp.cos(ph) * kp + jnp.sin(ph) * n)

    def _coords(self, p):
        """Axial coordinate ``a``, in-plane and out-of-plane coordinates ``x1, x2`` about the base
        axis, their radius ``s`` and the rest-ray angle ``theta`` of a point."""
        k, kp, n = self._frame(_real_dtype(p))
        a = dot_last(p, k)  # written out: a matrix product would not fuse (dot_last)
        x1, x2 = dot_last(p, kp), dot_last(p, n)
        s = jnp.sqrt(x1 * x1 + x2 * x2)
        return a, x1, x2, s, self.ray_angle(a, s)

    def sdf(self, p, t=0.0):
        return self._sdf(self._coords(p), t)

    def sdf_and_velocity(self, p, t=0.0):
        """:meth:`sdf` and :meth:`velocity` at the same points, sharing the ray angles (one
        ``arctan2`` per point instead of two)."""
        coords = self._coords(p)
        return self._sdf(coords, t), self._velocity(p, coords[4], t)

    def _sdf(self, coords, t):
        a, x1, x2, s, theta = coords
        rho = jnp.sqrt(a * a + s * s)
        # phi and its slope across the rays, d phi / d theta (one forward-mode pass)
        ph, slope = jax.jvp(lambda th: self.phi(th, t), (theta,), (jnp.ones_like(theta),))
        c, sn = jnp.cos(ph), jnp.sin(ph)
        # with beta the point's angle about the base axis (0 on the axis itself):
        # s cos(beta - phi) and s sin(beta - phi), without computing beta
        along, off = x1 * c + x2 * sn, x2 * c - x1 * sn
        front = jnp.where(s > 0, along > 0, c > 0)  # cos(beta - phi) > 0
        # off = 0 is the bent sheet; off / |grad off| its first-order distance. With |grad theta|
        # = 1 / rho, |grad off|^2 = 1 + (along phi' / rho)^2 on the sheet: where the rays' angles
        # vary across the fin the sheet is twisted, and the offset about the base axis alone
        # would overstate the distance by that factor (thinning the sheet on the grid)
        tilt = along * slope / jnp.where(rho > 0, rho, 1.0)
        sheet = jnp.where(front, jnp.abs(off) / jnp.sqrt(1.0 + tilt * tilt), s + rho) - self.thickness / 2
        th = jnp.asarray(self.theta_chord)
        chord = _interp_linear(theta, th, jnp.asarray(self.chord, th.dtype))
        outline = jnp.maximum(rho - chord, jnp.maximum(th[0] - theta, theta - th[-1]) * rho)
        return jnp.maximum(sheet, outline)

    def velocity(self, p, t=0.0):
        """Deformation velocity ``phi_dot(theta(p), t) k x p`` in the fin frame."""
        return self._velocity(p, self._coords(p)[4], t)

    def _velocity(self, p, theta, t):
        k, _, _ = self._frame(_real_dtype(p))
        return self.phi_dot(theta, t)[..., None] * jnp.cross(k, p)

    def mean_angular_velocity(self, t, n: int = 64):
        """Ray-averaged ``phi_dot`` (for the fin input power of eq. 34)."""
        th = jnp.linspace(self.theta_chord[0], self.theta_chord[-1], n)
        return jnp.mean(self.phi_dot(th, t))

    def bounds(self):
        """A box holding the fin at every phase: ``x = s cos(phi)``, ``y = +-s sin(phi)`` with
        ``s`` the in-plane distance from the base axis and ``|phi| <= max |A(theta)|`` (sampled
        over the rays, 2% margin), the base-axis coordinate from the ray angles; widened by the
        thickness. A cube of half-side ``max chord + thickness`` when the swing can reach 90 deg."""
        c = float(np.max(self.chord))
        t = float(self.thickness)
        th = np.linspace(float(self.theta_chord[0]), float(self.theta_chord[-1]), 513)
        amp = float(np.max(np.abs(np.asarray(self.amplitude(jnp.asarray(th))))))
        if not np.isfinite(amp) or 1.02 * amp >= np.pi / 2:
            r = c + t
            return -np.full(3, r), np.full(3, r)
        side = c * np.sin(1.02 * amp)  # out of the fin plane
        if self.axis == "z":  # in-plane: x >= 0 (s cos phi), base axis z = rho sin(theta)
            lo = np.array([0.0, -side, c * min(np.sin(th[0]), 0.0)])
            hi = np.array([c, side, c * max(np.sin(th[-1]), 0.0)])
        else:  # base axis x = rho cos(theta), in-plane z = s cos(phi) >= 0, out of plane y = -s sin(phi)
            lo = np.array([c * min(np.cos(th[-1]), 0.0), -side, 0.0])
            hi = np.array([c * max(np.cos(th[0]), 0.0), side, c])
        return lo - t, hi + t
