"""Multibody models of the reference paper's swimmers, in a few lines each.

These build only the tree (bodies, hinges, gaits); geometry for the fluid and the
run set-up live in :mod:`finray.cases`.
"""

from __future__ import annotations

import math

import numpy as np

from finray.mbd import inertia
from finray.mbd.model import Base, Hinge, Model, ModelBuilder
from finray.mbd.motion import MidlineHingeAngle, Ramp, Sinusoid

__all__ = ["three_link", "carling_width", "carling_eel", "pufferfish_tree"]


def three_link(a: float = 1.0, aspect: float = 10.0, gap: float = 0.2, density: float = 1.0,
               amplitude: float = 1.0, omega: float = 1.0, base: Base | None = None) -> Model:
    """Eldredge's three-link swimmer (paper section 3.1, eq. 16; ``cases.md`` case 1).

    Three identical uniform ellipses of length ``a`` and aspect ratio ``aspect``;
    tip-to-tip gap ``gap * a`` with each hinge in the middle of its gap. The middle
    body is B0; B1 hangs on its -x side, B2 on its +x side; all body frames sit at
    the ellipse centres with x along the major axis.
    theta_1 = A cos(omega t - pi/2), theta_2 = -A cos(omega t).
    """
    props = inertia.ellipse(a, a / aspect, density)
    h = 0.5 * a + 0.5 * gap * a  # centre to hinge
    b = ModelBuilder(dim=2)
    b.add_body("B0", props)
    b.add_body("B1", props, parent="B0", hinge=Hinge.at(
        [-h, 0.0], [-h, 0.0], mode="prescribed",
        law=Sinusoid(amplitude, omega, 0.0)))  # cos(t - pi/2) = sin t
    b.add_body("B2", props, parent="B0", hinge=Hinge.at(
        [h, 0.0], [h, 0.0], mode="prescribed",
        law=Sinusoid(amplitude, omega, -math.pi / 2)))  # -cos t = sin(t - pi/2)
    if base is not None:
        b.set_base(base)
    return b.build(law_horizon=2 * math.pi / omega)


def carling_width(s, length: float = 0.08):
    """Full width of Carling's eel at ``s`` from the head, eq. 18 (6.4 mm at the head, 1.6 mm at
    the tail for l = 0.08 m), scaled with ``length``."""
    return 0.0064 * length / 0.08 - 0.0048 * length / 0.08 * (3.0 - 2.0 * s / length) * (s / length) ** 2


def carling_eel(length: float = 0.08, n_segments: int = 8, period: float = 1.2,
                density: float = 1000.0, amplitude: float = 0.125, offset: float = 0.03125,
                ramp: float | None = 1.2, base: Base | None = None,
                conversion: str = "eq20") -> Model:
    """Carling's anguilliform swimmer as a serial chain (paper section 3.2).

    ``n_segments`` trapezoidal segments of equal length along +x from the head, the
    head segment is B0, full width from eq. 18; hinge angles from the midline by
    eqs. 19-20 with the start-up ramp of eq. 21 (``ramp`` seconds, None for none);
    ``conversion`` as :class:`~finray.mbd.motion.MidlineHingeAngle` (``"eq20"``, the
    paper's atan, or ``"arc_length"``).
    """
    ds = length / n_segments

    b = ModelBuilder(dim=2)
    names = [f"S{i}" for i in range(n_segments)]
    for i, name in enumerate(names):
        props = inertia.trapezoid_segment(ds, carling_width(i * ds, length), carling_width((i + 1) * ds, length),
                                          density, where=name)
        if i == 0:
            b.add_body(name, props)
            continue
        law = MidlineHingeAngle(s=i * ds, ds=ds, length=length, period=period,
                                amplitude=amplitude, offset=offset, conversion=conversion)
        if ramp:
            law = Ramp(law, ramp)
        b.add_body(name, props, parent=names[i - 1],
                   hinge=Hinge.at([ds, 0.0], mode="prescribed", law=law))
    if base is not None:
        b.set_base(base)
    return b.build(law_horizon=2 * period)


def pufferfish_tree(body_length: float = 0.11, density: float = 1000.0,
                    fin_mass_fraction: float = 0.02, omega: float = 32.8,
                    fin_amplitude: float = 0.3, base: Base | None = None) -> Model:
    """A four-body pufferfish-like tree (paper section 3.4, Fig. 19c).

    Rigid ellipsoidal body B0 (L x 0.04 x 0.03 m) with dorsal, anal and caudal fins
    as thin boxes on one hinge each (about the fin's base line). Dorsal and anal
    fins beat in phase, the caudal fin lags by pi. In the fluid cases the fins
    are deformable; here each fin's mean rotation stands for its ray motion.
    """
    L = body_length
    body = inertia.ellipsoid(L / 2, 0.02, 0.015, density, where="body")
    fm = fin_mass_fraction * body.mass
    chord, span, thick = 0.25 * L, 0.2 * L, 0.002
    fin = inertia.box(chord, thick, span, fm / (chord * thick * span), where="fin")
    fin = inertia.direct(fin.mass, [0.0, 0.0, span / 2], fin.inertia, fin.volume)
    b = ModelBuilder(dim=3)
    b.add_body("body", body)
    law = Sinusoid(fin_amplitude, omega, 0.0)
    lag = Sinusoid(fin_amplitude, omega, math.pi)
    # dorsal: hinge along the body x axis on top; fin extends along +z
    b.add_body("dorsal", fin, parent="body", hinge=_fin_hinge([0.1 * L, 0.0, 0.015], 0.0, law))
    b.add_body("anal", fin, parent="body", hinge=_fin_hinge([0.1 * L, 0.0, -0.015], math.pi, law))
    caudal = inertia.direct(fin.mass, [0.0, 0.0, span / 2], fin.inertia, fin.volume)
    b.add_body("caudal", caudal, parent="body",
               hinge=_fin_hinge([-L / 2, 0.0, 0.0], math.pi / 2, lag, caudal=True))
    if base is not None:
        b.set_base(base)
    return b.build(law_horizon=2 * 2 * math.pi / omega)


def _fin_hinge(position, roll, law, caudal=False):
    """Hinge axis along the body's x axis (fin base line); the fin's span is its +z."""
    from finray.mbd import spatial

    # hinge z axis along body x: rotate about y by +pi/2, then roll about the new z
    R = np.asarray(spatial.rot_y(math.pi / 2) @ spatial.rot_z(roll))
    if caudal:  # caudal fin: hinge axis vertical (body z), fin extends backwards (-x)
        R = np.asarray(spatial.rot_z(math.pi / 2) @ spatial.rot_x(-math.pi / 2))
    P = np.asarray(spatial.pose(R, np.asarray(position, dtype=float)))
    # body frame of the fin: span along the hinge frame's y axis -> rotate so fin +z is hinge y
    Q = np.asarray(spatial.pose(spatial.rot_x(-math.pi / 2), np.zeros(3)))
    return Hinge(parent_pose=P, child_pose=Q, mode="prescribed", law=law)
