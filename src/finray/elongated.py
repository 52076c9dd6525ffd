"""A reduced-order fluid on the tree: Lighthill's elongated-body theory plus resistive drag.

``methods.md`` section 5. A slender swimmer's links, listed from head to tail, carry
strips: sections of added mass per unit length ``m(s) = rho pi d(s)^2 / 4`` (``d``: the
section's depth across the direction it moves in; Lighthill 1960, J. Fluid Mech. 9, 305).
The fluid acts on the tree in three parts (Lighthill 1971, Proc. R. Soc. B 179, 125; its
3D form: Candelier, Boyer & Leroyer 2011, J. Fluid Mech. 674, 196; the split used here
is the robotics form of Boyer, Porez & Khalil 2006, IEEE Trans. Robot. 22, 763):

1. **Reactive, on each link**: the Kirchhoff wrench ``-(I_a a + v x* I_a v)`` of its strips,
   ``I_a = sum_q m_q ds_q w_q w_q^T`` with ``w_q = [r_q x n; n]`` (one term per normal
   direction ``n`` the section has added mass in). It is ``-d/dt`` of the strips' fluid
   momentum ``sum_q m_q ds_q (V_q . n) n`` (the ``-d/dt (m w n)`` part of Lighthill's force
   density). :func:`with_added_mass` adds ``I_a`` to the tree's inertias, so the recursion
   of :mod:`finray.mbd.dynamics` treats it implicitly: no added-mass instability, whatever
   the body's density.
2. **The tail term** ``[m u w n - 1/2 m w^2 t]`` at the tail tip, minus the same at the
   head tip (zero for a pointed nose): the momentum the body sheds into its wake. With
   part 1 the tree's total wrench is Lighthill's: ``F = -d/dt int m w n ds + [m u w n -
   1/2 m w^2 t]_tail``. (Distributing the density ``d/ds (m u w n - 1/2 m w^2 t)`` link
   by link would change the actuator torques, not the motion of a tree whose hinges
   are all prescribed; and summed over rigid links it leaves out the jumps of ``w n`` at
   the hinges, so its total force is not Lighthill's.)
3. **Resistive drag** per strip (Taylor 1952, Proc. R. Soc. A 214, 158):
   ``f = -1/2 rho [C_n d |w| w n + C_t P |u| u t]``, ``P`` the wetted perimeter.

``u = V . t`` (``t`` the unit tangent towards the tail), ``w = V . n``, ``V`` the section's
velocity relative to the fluid at rest. 2D models are read as a body swimming in the
plane: ``n`` is the in-plane normal, ``d`` the depth out of the plane. 3D models have
two normals, the link's ``y`` axis (added mass from the depth, along ``z``) and ``z``
(from the width, along ``y``). The theory is three-dimensional and slender: it has no
vortex-body interaction, and it is not to be compared with 2D (infinite-span) flows.

Wrenches are returned as :mod:`finray.mbd` takes them: per body, world axes, about the
body origin, ``[moment; force]``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.mbd import spatial
from finray.mbd.dynamics import hybrid_dynamics
from finray.mbd.integrate import simulate
from finray.mbd.kinematics import forward_kinematics
from finray.mbd.model import Model
from finray.mbd.state import State, impose_prescribed

__all__ = [
    "ElongatedBody",
    "elongated_body",
    "added_mass_inertia",
    "with_added_mass",
    "with_section_masses",
    "end_wrenches",
    "resistive_wrenches",
    "reactive_wrenches",
    "fluid_wrench",
    "hydrodynamic_wrenches",
    "swim",
]


@dataclass(frozen=True, eq=False)
class ElongatedBody:
    """Strips on a tree's links (arrays over bodies ``N`` and quadrature points ``Q``).

    ``x``: link-axis coordinate of each strip, ``ds`` its length (zero on links without
    strips), ``m_n``/``m_b`` its added mass per unit length along the link's ``y``/``z``
    axis, ``depth``/``width``/``perimeter`` for the drag, ``sign`` +1 where the tail lies
    towards the link's ``+x``, -1 towards ``-x``, 0 on links without strips.
    ``head``/``tail``: (body index, link-axis x, m_n, m_b) of the two tips; ``length``
    the midline's length.
    """

    x: np.ndarray
    ds: np.ndarray
    m_n: np.ndarray
    m_b: np.ndarray
    depth: np.ndarray
    width: np.ndarray
    perimeter: np.ndarray
    sign: np.ndarray
    head: tuple
    tail: tuple
    rho: float
    c_n: float
    c_t: float
    length: float


def _profile(f, s, name):
    v = np.broadcast_to(np.asarray(f(s) if callable(f) else f, dtype=float), s.shape)
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ModelError(f"elongated body: {name} must be finite and >= 0 along the body, got {v.min():g}"
                         f" to {v.max():g}")
    return v


def _ellipse_perimeter(a, b):
    """Ramanujan's approximation for the perimeter of an ellipse of full axes ``a``, ``b``."""
    a, b = a / 2, b / 2
    return math.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))


def elongated_body(model: Model, segments: Sequence[tuple], depth, width=None, *, rho: float,
                   c_n: float = 0.0, c_t: float = 0.0, perimeter=None, points: int = 8) -> ElongatedBody:
    """Strips along a chain of the tree's links, from head to tail.

    ``segments``: ``(body, x0, x1)`` per link, head first: the link's midline runs along
    its ``x`` axis from ``x0`` (head side) to ``x1`` (tail side), in link coordinates.
    ``depth(s)``, ``width(s)``: the section's full depth and width (m) at arclength ``s``
    from the head (callables taking a NumPy array, or constants); ``width`` defaults to
    the depth (round sections). ``perimeter(s)`` defaults to the ellipse's. ``points``
    Gauss-Legendre points per link.
    """
    if not (isinstance(rho, (int, float)) and rho > 0 and math.isfinite(rho)):
        raise ModelError(f"elongated body: the fluid density must be positive, got {rho!r}")
    for name, c in (("c_n", c_n), ("c_t", c_t)):
        if not (isinstance(c, (int, float)) and c >= 0 and math.isfinite(c)):
            raise ModelError(f"elongated body: drag coefficient {name} must be >= 0, got {c!r}")
    if not segments:
        raise ModelError("elongated body: no segments given")
    if not (isinstance(points, int) and points >= 1):
        raise ModelError(f"elongated body: points per link must be a positive integer, got {points!r}")
    n = model.n_bodies
    shape = (n, points)
    arrays = {k: np.zeros(shape) for k in ("x", "ds", "s")}
    sign = np.zeros(n)
    gx, gw = np.polynomial.legendre.leggauss(points)
    s0 = 0.0
    ends = []
    for seg in segments:
        if len(seg) != 3:
            raise ModelError(f"elongated body: a segment is (body, x0, x1), got {seg!r}")
        name, x0, x1 = seg
        j = model.index(name) if isinstance(name, str) else int(name)
        if not 0 <= j < n:
            raise ModelError(f"elongated body: no body {name!r} in the model")
        if sign[j] != 0:
            raise ModelError(f"elongated body: body {model.names[j]!r} is listed twice")
        x0, x1 = float(x0), float(x1)
        if not (math.isfinite(x0) and math.isfinite(x1)) or x0 == x1:
            raise ModelError(f"elongated body: segment {model.names[j]!r} needs two different finite ends, "
                             f"got {x0!r} and {x1!r}")
        ell = abs(x1 - x0)
        sign[j] = 1.0 if x1 > x0 else -1.0
        arrays["x"][j] = 0.5 * (x0 + x1) + 0.5 * (x1 - x0) * gx
        arrays["ds"][j] = 0.5 * ell * gw
        arrays["s"][j] = s0 + 0.5 * ell * (1 + gx)
        ends.append((j, x0, s0, x1, s0 + ell))
        s0 += ell
    s = arrays["s"]
    d = _profile(depth, s, "depth")
    e = d if width is None else _profile(width, s, "width")
    p = _ellipse_perimeter(d, e) if perimeter is None else _profile(perimeter, s, "perimeter")
    listed = sign != 0
    mask = listed[:, None].astype(float)
    factor = rho * math.pi / 4

    def tip(j, x, s_tip):
        st = np.array([s_tip])
        dt = _profile(depth, st, "depth")[0]
        et = dt if width is None else _profile(width, st, "width")[0]
        return (j, x, factor * dt * dt, factor * et * et)

    head = tip(ends[0][0], ends[0][1], ends[0][2])
    tail = tip(ends[-1][0], ends[-1][3], ends[-1][4])
    return ElongatedBody(x=arrays["x"] * mask, ds=arrays["ds"] * mask, m_n=factor * d * d * mask,
                         m_b=factor * e * e * mask, depth=d * mask, width=e * mask, perimeter=p * mask,
                         sign=sign, head=head, tail=tail, rho=float(rho), c_n=float(c_n), c_t=float(c_t),
                         length=s0)


def added_mass_inertia(body: ElongatedBody, dim: int) -> np.ndarray:
    """``I_a`` of every link (body axes, about the link origin, angular first).

    2D: ``w = [x, 0, 1]`` (the in-plane normal ``y``); 3D: ``[0, 0, x, 0, 1, 0]`` (``y``,
    mass ``m_n``) and ``[0, -x, 0, 0, 0, 1]`` (``z``, mass ``m_b``).
    """
    x, ds = body.x, body.ds
    zero, one = np.zeros_like(x), np.ones_like(x)
    if dim == 2:
        w = np.stack([x, zero, one], axis=-1)
        return np.einsum("nq,nqi,nqj->nij", body.m_n * ds, w, w)
    wn = np.stack([zero, zero, x, zero, one, zero], axis=-1)
    wb = np.stack([zero, -x, zero, zero, zero, one], axis=-1)
    return (np.einsum("nq,nqi,nqj->nij", body.m_n * ds, wn, wn)
            + np.einsum("nq,nqi,nqj->nij", body.m_b * ds, wb, wb))


def with_added_mass(model: Model, body: ElongatedBody) -> Model:
    """The tree with each link's added mass in its inertia (part 1, implicit).

    The momentum and kinetic energy this model reports include the fluid's (the
    strips' added-mass momentum and energy).
    """
    return model.replace(inertia=model.inertia + jnp.asarray(added_mass_inertia(body, model.dim)))


def with_section_masses(model: Model, body: ElongatedBody, density: float) -> Model:
    """The tree with each stripped link's mass that of its solid elliptic sections.

    A 2D tree built for a planar flow carries masses per unit span; a slender body
    swimming in this fluid weighs ``density * pi d e / 4`` per unit length. Each strip
    is a thin elliptic slice (full axes ``d`` along ``z``, ``e`` along ``y``): mass ``dm``,
    inertia about its centre ``dm (e^2 + d^2, d^2, e^2) / 16`` (``e^2 / 16`` in 2D). Links
    without strips keep theirs. The volume (area) is set with the centre of buoyancy at
    the centre of mass.
    """
    if not (isinstance(density, (int, float)) and density > 0 and math.isfinite(density)):
        raise ModelError(f"elongated body: the body density must be positive, got {density!r}")
    dim = model.dim
    dvol = math.pi / 4 * body.depth * body.width * body.ds  # (N, Q)
    dm = density * dvol
    inertia = np.array(model.inertia)
    mass, com, volume, cob = (np.array(a) for a in (model.mass, model.com, model.volume, model.cob))
    for j in np.nonzero(body.sign)[0]:
        xs, ms = body.x[j], dm[j]
        e2, d2 = body.width[j] ** 2 / 16, body.depth[j] ** 2 / 16
        total = np.zeros_like(inertia[j])
        for x, m, a, b in zip(xs, ms, e2, d2):
            c = np.array([x, 0.0] if dim == 2 else [x, 0.0, 0.0])
            J = m * a if dim == 2 else m * np.diag([a + b, b, a])
            total += np.asarray(spatial.spatial_inertia(m, c, J))
        inertia[j] = total
        mass[j] = ms.sum()
        com[j] = 0.0
        com[j, 0] = float(np.sum(ms * xs) / mass[j])
        volume[j] = dvol[j].sum()
        cob[j] = com[j]
    return model.replace(inertia=jnp.asarray(inertia), mass=jnp.asarray(mass), com=jnp.asarray(com),
                         volume=jnp.asarray(volume), cob=jnp.asarray(cob))


def _point_velocity(dim: int, v, x):
    """Body-axes velocity ``(V_x, V_y[, V_z])`` of points ``(x, 0[, 0])`` of a link with twist ``v`` (``v[..., k]`` broadcast against ``x``)."""
    if dim == 2:
        return v[..., 1] + 0 * x, v[..., 2] + v[..., 0] * x, None
    return v[..., 3] + 0 * x, v[..., 4] + v[..., 2] * x, v[..., 5] - v[..., 1] * x


def _wrench_at(dim: int, x, fx, fy, fz):
    """Body-axes wrench, about the link origin, of forces at points ``(x, 0[, 0])`` (summed over the last axis)."""
    if dim == 2:
        return jnp.stack([jnp.sum(x * fy, -1), jnp.sum(fx, -1), jnp.sum(fy, -1)], axis=-1)
    zero = jnp.sum(0 * fx, -1)
    return jnp.stack([zero, -jnp.sum(x * fz, -1), jnp.sum(x * fy, -1),
                      jnp.sum(fx, -1), jnp.sum(fy, -1), jnp.sum(fz, -1)], axis=-1)


def _to_world(model: Model, kin, wb):
    Rs = kin.poses[:, : model.dim, : model.dim]
    return jax.vmap(lambda R, f: spatial.world_axes_transform(R) @ f)(Rs, wb)


def _tip_force(dim, v, tip, sign):
    """``g = m u w n - 1/2 m w^2 t`` of a tip, in its link's axes."""
    j, x, m_n, m_b = tip
    x = jnp.asarray([x])
    Vx, Vy, Vz = _point_velocity(dim, v[j], x)
    u = sign * Vx  # along the tangent towards the tail, t = sign e_x
    fy = m_n * u * Vy
    e = m_n * Vy * Vy
    fz = None
    if dim == 3:
        fz = m_b * u * Vz
        e = e + m_b * Vz * Vz
    fx = -0.5 * e * sign
    return _wrench_at(dim, x, fx, fy, fz)


def end_wrenches(model: Model, kin, body: ElongatedBody):
    """Part 2: the tail term at the tail tip, minus the head term at the head tip (world axes)."""
    n, dim = model.n_bodies, model.dim
    wb = jnp.zeros((n, spatial.motion_size(dim)))
    for tip, s in ((body.tail, 1.0), (body.head, -1.0)):
        j = tip[0]
        wb = wb.at[j].add(s * _tip_force(dim, kin.v, tip, float(body.sign[j])))
    return _to_world(model, kin, wb)


def resistive_wrenches(model: Model, kin, body: ElongatedBody):
    """Part 3: normal and tangential drag of every strip (world axes)."""
    dim = model.dim
    x, ds = jnp.asarray(body.x), jnp.asarray(body.ds)
    Vx, Vy, Vz = _point_velocity(dim, kin.v[:, None, :], x)  # (N, Q)
    half = 0.5 * body.rho * ds
    fx = -half * body.c_t * jnp.asarray(body.perimeter) * jnp.abs(Vx) * Vx
    fy = -half * body.c_n * jnp.asarray(body.depth) * jnp.abs(Vy) * Vy
    fz = None if dim == 2 else -half * body.c_n * jnp.asarray(body.width) * jnp.abs(Vz) * Vz
    return _to_world(model, kin, _wrench_at(dim, x, fx, fy, fz))


def reactive_wrenches(model: Model, kin, acceleration, body: ElongatedBody):
    """Part 1 as a wrench: ``-(I_a a + v x* I_a v)`` per link (world axes), for outputs.

    ``acceleration``: body-axes spatial accelerations (``Dynamics.acceleration``).
    """
    Ia = jnp.asarray(added_mass_inertia(body, model.dim))
    wb = jax.vmap(lambda I, a, v: -(I @ a + spatial.crf(v) @ (I @ v)))(Ia, acceleration, kin.v)
    return _to_world(model, kin, wb)


@functools.cache
def fluid_wrench(body: ElongatedBody) -> Callable:
    """``f(model, state)``: the explicit parts 2 and 3, as :func:`finray.mbd.simulate` takes them.

    Use it with :func:`with_added_mass` (part 1); :func:`swim` does both. One function per
    body (cached), so that chunk after chunk of :func:`swim` reuses one compiled program.
    """

    def wrench(model: Model, state: State):
        kin = forward_kinematics(model, state)
        return end_wrenches(model, kin, body) + resistive_wrenches(model, kin, body)

    return wrench


def hydrodynamic_wrenches(model: Model, state: State, body: ElongatedBody):
    """The fluid's whole wrench on every link, ``(reactive, tail and head, drag)`` (world axes).

    ``model`` is the tree *without* added mass; the accelerations are those of the
    reduced-order dynamics (:func:`with_added_mass` and :func:`fluid_wrench`).
    """
    state, _, _ = impose_prescribed(model, state)
    aug = with_added_mass(model, body)
    kin = forward_kinematics(model, state)
    ends, drag = end_wrenches(model, kin, body), resistive_wrenches(model, kin, body)
    dyn = hybrid_dynamics(aug, state, ends + drag)
    return reactive_wrenches(model, kin, dyn.acceleration, body), ends, drag


def swim(model: Model, body: ElongatedBody, state: State, dt: float, n_outputs: int,
         steps_per_output: int = 1):
    """Integrate the tree in the reduced-order fluid (RK4, :func:`finray.mbd.simulate`).

    Returns ``(final, records)``; the records' momentum and energy include the fluid's
    added-mass part (see :func:`with_added_mass`).
    """
    return simulate(with_added_mass(model, body), state, dt, n_outputs, steps_per_output,
                    f_ext=fluid_wrench(body))
