"""Motion laws for prescribed hinges and base degrees of freedom, and torque laws.

A motion law is a pure JAX function of time ``t -> theta(t)``; its rate and
acceleration come from automatic differentiation (``jax.jvp`` applied twice), never
from finite differences (:func:`evaluate`). Laws are frozen dataclasses registered
as pytrees: their numeric parameters are leaves, so a batch of models with
different gait parameters can be ``vmap``-ed and differentiated.

Laws are chosen by name with parameters (:func:`law_from_spec`), so a case file
never holds code.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.pytrees import pytree_dataclass

__all__ = [
    "MotionLaw",
    "Constant",
    "Linear",
    "Sinusoid",
    "FourierSeries",
    "PeriodicSpline",
    "MidlineHingeAngle",
    "Ramp",
    "Scaled",
    "TorqueLaw",
    "ConstantTorque",
    "SinusoidTorque",
    "PDTracking",
    "evaluate",
    "law_from_spec",
    "torque_law_from_spec",
    "check_finite_law",
]


_pytree = pytree_dataclass


class MotionLaw:
    """Base class: ``law(t)`` returns the angle (or displacement) at time ``t``."""

    def __call__(self, t):  # pragma: no cover - abstract
        raise NotImplementedError


def evaluate(law: Callable, t):
    """``(theta, theta_dot, theta_ddot)`` of a law at ``t``, exact by forward-mode AD."""
    t = jnp.asarray(t, dtype=float)

    def first(s):
        return jax.jvp(law, (s,), (jnp.ones_like(s),))

    (x, xd), (_, xdd) = jax.jvp(first, (t,), (jnp.ones_like(t),))
    return x, xd, xdd


@_pytree
class Constant(MotionLaw):
    """``theta(t) = value`` (a fixed hinge when ``value = 0``)."""

    value: Any = 0.0

    def __call__(self, t):
        return jnp.asarray(self.value, dtype=float) + 0.0 * t


@_pytree
class Linear(MotionLaw):
    """``theta(t) = offset + rate * t``: a degree of freedom turned or moved at a constant rate
    (a body spun or towed at constant speed from its first step)."""

    rate: Any
    offset: Any = 0.0

    def __call__(self, t):
        return self.offset + self.rate * t


@_pytree
class Sinusoid(MotionLaw):
    """``theta(t) = offset + amplitude * sin(omega t + phase)``.

    Eq. 16 of the reference paper: ``theta_1 = cos(t - pi/2) = sin t`` is
    ``Sinusoid(1, 1, 0)``; ``theta_2 = -cos t`` is ``Sinusoid(1, 1, -pi/2)``.
    Eq. 23 (towed peduncle heave and pitch) is of the same form.
    """

    amplitude: Any = 1.0
    omega: Any = 1.0
    phase: Any = 0.0
    offset: Any = 0.0

    def __call__(self, t):
        return self.offset + self.amplitude * jnp.sin(self.omega * t + self.phase)


@_pytree
class FourierSeries(MotionLaw):
    """``theta(t) = a0 + sum_k [a_k cos(k omega t) + b_k sin(k omega t)]``, k = 1..K."""

    a0: Any
    a: Any
    b: Any
    omega: Any

    def __call__(self, t):
        a = jnp.asarray(self.a, dtype=float)
        b = jnp.asarray(self.b, dtype=float)
        k = jnp.arange(1, a.shape[0] + 1, dtype=float)
        ph = k * self.omega * t
        return self.a0 + jnp.sum(a * jnp.cos(ph) + b * jnp.sin(ph))


@_pytree
class PeriodicSpline(MotionLaw):
    """Periodic C2 cubic spline through tabulated samples over one period.

    Build with :meth:`from_samples`; the coefficients come from SciPy's periodic
    ``CubicSpline`` and the evaluation is pure JAX (so its rates are exact
    derivatives of the spline).
    """

    breaks: Any  # (n+1,) knot times in [0, period]
    coeffs: Any  # (4, n) polynomial coefficients, highest power first
    period: Any
    t0: Any = 0.0

    @staticmethod
    def from_samples(times, values, period=None) -> "PeriodicSpline":
        from scipy.interpolate import CubicSpline

        times = np.asarray(times, dtype=float)
        values = np.asarray(values, dtype=float)
        if times.ndim != 1 or times.shape != values.shape or times.size < 3:
            raise ModelError(
                "PeriodicSpline needs matching 1-D 'times' and 'values' with at least 3 samples"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ModelError("PeriodicSpline samples must be finite")
        if np.any(np.diff(times) <= 0):
            raise ModelError("PeriodicSpline 'times' must be strictly increasing")
        if period is None:
            period = times[-1] - times[0]
            if not np.isclose(values[0], values[-1]):
                raise ModelError(
                    "PeriodicSpline: without 'period' the last sample closes the period "
                    f"and must equal the first ({values[0]} != {values[-1]})"
                )
            x, y = times, values
        else:
            period = float(period)
            if times[-1] - times[0] >= period:
                raise ModelError(
                    f"PeriodicSpline: samples span {times[-1] - times[0]} >= period {period}"
                )
            x = np.append(times, times[0] + period)
            y = np.append(values, values[0])
        cs = CubicSpline(x, y, bc_type="periodic")
        return PeriodicSpline(
            breaks=jnp.asarray(x - x[0]), coeffs=jnp.asarray(cs.c), period=float(period),
            t0=float(x[0]),
        )

    def __call__(self, t):
        tau = jnp.mod(t - self.t0, self.period)
        n = self.coeffs.shape[1]
        i = jnp.clip(jnp.searchsorted(self.breaks, tau, side="right") - 1, 0, n - 1)
        dt = tau - self.breaks[i]
        c = self.coeffs[:, i]
        return ((c[0] * dt + c[1]) * dt + c[2]) * dt + c[3]


MIDLINE_CONVERSIONS = ("eq20", "arc_length")


@_pytree(static=("conversion",))
class MidlineHingeAngle(MotionLaw):
    """Hinge angle from a travelling-wave midline, eqs. 19-20.

    Midline lateral displacement (Carling et al. 1998 form, see ``cases.md``)::

        y(s, t) = A l (s/l + c) / (1 + c) * sin(2 pi (s/l - t/T))

    and the angle of hinge ``n`` placed at ``s_n`` between segments of length
    ``ds``, by ``conversion``:

    * ``"eq20"`` (the paper's eq. 20, the default)::

        theta_n = atan((y(s_n + ds) - y(s_n)) / ds) - atan((y(s_n) - y(s_n - ds)) / ds)

      a segment's lateral rise is ``ds sin(atan(dy/ds)) = dy / sqrt(1 + (dy/ds)^2)``, less
      than ``dy``: with the defaults the chain's tail swings 0.108 l either side, not 0.125 l
      (head fixed, no recoil);
    * ``"arc_length"``: ``asin`` in place of ``atan``, so that the joints of the rigid chain
      lie on the midline with ``s`` read as arc length (lateral rise ``dy`` exactly), the
      tail swinging 0.125 l. Needs ``|dy| < ds`` at every hinge (checked when a case file is
      read; a larger rise is clipped to a right angle here).

    Defaults ``A = 0.125``, ``c = 0.03125`` give a tail half-amplitude of 0.125 l
    and wavelength l; eq. 19 as printed in the reference paper has ``A = 1``,
    ``c = 0.25`` and no length scale.
    """

    s: Any  # position of the hinge along the body
    ds: Any  # segment length
    length: Any  # body length l
    period: Any  # undulation period T
    amplitude: Any = 0.125
    offset: Any = 0.03125
    wavelength: Any = 1.0  # in body lengths
    conversion: str = "eq20"  # "eq20" (atan) or "arc_length" (asin)

    def __post_init__(self):
        if self.conversion not in MIDLINE_CONVERSIONS:
            raise ModelError(f"midline law: conversion = {self.conversion!r}: expected one of "
                             f"{list(MIDLINE_CONVERSIONS)}")

    def envelope(self, s):
        """Half-amplitude ``A l (s/l + c) / (1 + c)`` of the midline at ``s``."""
        return self.amplitude * self.length * (s / self.length + self.offset) / (1.0 + self.offset)

    def midline(self, s, t):
        k = 2.0 * jnp.pi / (self.wavelength * self.length)
        return self.envelope(s) * jnp.sin(k * s - 2.0 * jnp.pi * t / self.period)

    def segment_angle(self, rise):
        """Angle of a segment whose far end lies ``rise`` above its near end (``conversion``)."""
        if self.conversion == "arc_length":
            return jnp.arcsin(jnp.clip(rise / self.ds, -1.0, 1.0))
        return jnp.arctan(rise / self.ds)

    def max_rise_ratio(self):
        """Largest ``|y(s + ds, t) - y(s, t)| / ds`` over time at the two segments of this hinge."""
        kds = 2.0 * np.pi * float(self.ds) / (float(self.wavelength) * float(self.length))
        out = 0.0
        for a in (float(self.s) - float(self.ds), float(self.s)):
            e0, e1 = float(self.envelope(a)), float(self.envelope(a + float(self.ds)))
            out = max(out, np.sqrt(max(e0 * e0 + e1 * e1 - 2.0 * e0 * e1 * np.cos(kds), 0.0)) / float(self.ds))
        return out

    def __call__(self, t):
        y0 = self.midline(self.s - self.ds, t)
        y1 = self.midline(self.s, t)
        y2 = self.midline(self.s + self.ds, t)
        return self.segment_angle(y2 - y1) - self.segment_angle(y1 - y0)


@_pytree
class Ramp(MotionLaw):
    """Start-up ramp, eq. 21: ``theta = beta(t) theta_hat(t)``.

    ``beta = (1 - cos(pi t / duration)) / 2`` for ``0 <= t <= duration``, 1 after.
    """

    law: Any
    duration: Any

    def __call__(self, t):
        tt = jnp.clip(t / self.duration, 0.0, 1.0)
        beta = 0.5 * (1.0 - jnp.cos(jnp.pi * tt))
        return beta * self.law(t)


@_pytree
class Scaled(MotionLaw):
    """``factor * law(t)`` (e.g. a hinge whose parent and child are swapped)."""

    law: Any
    factor: Any = -1.0

    def __call__(self, t):
        return self.factor * self.law(t)


# --------------------------------------------------------------------------- torques


class TorqueLaw:
    """Base class: ``law(t, theta, theta_dot)`` returns a hinge torque."""

    def __call__(self, t, theta, theta_dot):  # pragma: no cover - abstract
        raise NotImplementedError


@_pytree
class ConstantTorque(TorqueLaw):
    value: Any = 0.0

    def __call__(self, t, theta, theta_dot):
        return jnp.asarray(self.value, dtype=float) + 0.0 * t


@_pytree
class SinusoidTorque(TorqueLaw):
    """``tau = offset + amplitude * sin(omega t + phase)``."""

    amplitude: Any = 1.0
    omega: Any = 1.0
    phase: Any = 0.0
    offset: Any = 0.0

    def __call__(self, t, theta, theta_dot):
        return self.offset + self.amplitude * jnp.sin(self.omega * t + self.phase)


@_pytree
class PDTracking(TorqueLaw):
    """A servo actuator: ``tau = kp (theta_ref - theta) + kd (theta_ref_dot - theta_dot)``."""

    target: Any
    kp: Any
    kd: Any = 0.0

    def __call__(self, t, theta, theta_dot):
        ref, ref_d, _ = evaluate(self.target, t)
        return self.kp * (ref - theta) + self.kd * (ref_d - theta_dot)


# --------------------------------------------------------------------------- by name

_MOTION_LAWS: dict[str, type] = {
    "constant": Constant,
    "linear": Linear,
    "sinusoid": Sinusoid,
    "fourier": FourierSeries,
    "midline": MidlineHingeAngle,
}

_TORQUE_LAWS: dict[str, type] = {
    "constant": ConstantTorque,
    "sinusoid": SinusoidTorque,
    "pd": PDTracking,
}


def _build(cls, name: str, params: dict, where: str):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ModelError(
            f"{where}: law '{name}' has no parameter {unknown}; expected some of {sorted(fields)}"
        )
    required = [
        n
        for n, f in fields.items()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    missing = [n for n in required if n not in params]
    if missing:
        raise ModelError(f"{where}: law '{name}' needs parameter(s) {missing}")
    return cls(**params)


def law_from_spec(spec: dict, where: str = "motion law") -> MotionLaw:
    """Build a motion law from data, e.g. ``{"law": "sinusoid", "amplitude": 1}``.

    Extra keys: ``"ramp": duration`` wraps the law in the start-up ramp of eq. 21;
    law ``"spline"`` takes ``times``, ``values`` and optional ``period``.
    """
    spec = dict(spec)
    name = spec.pop("law", None)
    ramp = spec.pop("ramp", None)
    if name == "spline":
        law = PeriodicSpline.from_samples(
            spec.pop("times", []), spec.pop("values", []), spec.pop("period", None)
        )
        if spec:
            raise ModelError(f"{where}: law 'spline' has no parameter {sorted(spec)}")
    elif name in _MOTION_LAWS:
        law = _build(_MOTION_LAWS[name], name, spec, where)
    else:
        known = sorted(list(_MOTION_LAWS) + ["spline"])
        raise ModelError(f"{where}: unknown motion law {name!r}; known laws: {known}")
    if ramp is not None:
        law = Ramp(law, float(ramp))
    return law


def torque_law_from_spec(spec: dict, where: str = "torque law") -> TorqueLaw:
    spec = dict(spec)
    name = spec.pop("law", None)
    if name not in _TORQUE_LAWS:
        raise ModelError(f"{where}: unknown torque law {name!r}; known laws: {sorted(_TORQUE_LAWS)}")
    if name == "pd" and isinstance(spec.get("target"), dict):
        spec["target"] = law_from_spec(spec["target"], where + ".target")
    return _build(_TORQUE_LAWS[name], name, spec, where)


def check_finite_law(law: Callable, where: str, horizon: float = 10.0, samples: int = 64):
    """Raise :class:`ModelError` if the law or its rates are not finite on [0, horizon]."""
    ts = jnp.linspace(0.0, horizon, samples)
    try:
        x, xd, xdd = jax.vmap(lambda t: evaluate(law, t))(ts)
    except Exception as exc:  # a law that cannot even be evaluated
        raise ModelError(f"{where}: the motion law cannot be evaluated ({exc})") from None
    bad = ~(np.isfinite(np.asarray(x)) & np.isfinite(np.asarray(xd)) & np.isfinite(np.asarray(xdd)))
    if bad.any():
        t_bad = float(np.asarray(ts)[np.argmax(bad)])
        raise ModelError(f"{where}: the motion law is not finite at t = {t_bad:g}")


@_pytree
class NegatedTorque(TorqueLaw):
    """``-law(t, -theta, -theta_dot)``: a torque law seen from a reversed hinge."""

    law: Any

    def __call__(self, t, theta, theta_dot):
        return -self.law(t, -theta, -theta_dot)
