"""Outputs of a coupled run: hydrodynamic wrenches, joint torques, powers, efficiency, speeds.

Host-side post-processing of a stacked history of :class:`finray.coupling.CoupledInfo`
(row ``n``: the tree's state after step ``n``, the actuator torque of that step, the
surface-stress forces at its end), with the model and the shapes. It follows
``methods.md`` section 3.3 and the reference paper's eqs. 30-34:

* :func:`hydrodynamic_wrenches`: per-body wrench ``W_k = [M_k; F_k]`` of the fluid on
  body ``k``, pressure and viscous parts, world axes, moment about the body origin
  (the surface-stress integral of ``methods.md`` 3.1, which the coupled step takes
  about each body origin);
* :func:`hinge_hydrodynamic_torques`: the backward wrench sweep
  ``w_j = W_j + sum_c ^cX_j^T w_c``, ``tau^h_j = S_j^T w_j`` (``methods.md`` 3.3);
* :func:`inverse_dynamics_torques`: the actuator torques again, by inverse dynamics
  (RNEA) with ``W_k`` as external wrenches and finite-difference accelerations, a
  cross-check of the projection's constraint torques ``info.torque``; the base force it
  needs on a free base should vanish (the base residual, a coupling diagnostic);
* :func:`input_power` (eq. 34), :func:`towing_power`, :func:`hydrodynamic_power`
  ``P_h = sum_k W_k . v_k`` (plus :func:`deformation_power` on deforming bodies),
  :func:`output_power` (eqs. 32-33),
  :func:`propulsive_efficiency` (eq. 31), :func:`force_coefficients` (eq. 30),
  :func:`strouhal_number` and :func:`swimming_velocity`;
* :func:`fluid_energy` and :func:`fluid_power`: the fluid's own energy budget from the
  fields (kinetic energy and viscous dissipation outside the masks);
* :func:`power_columns` (time series for ``timeseries.csv``) and :func:`power_summary`
  (means over whole periods).

Energy balance of the bodies (mechanical energy theorem of the tree):
``d KE_body/dt = P_in + P_base + P_h`` with ``P_in`` the power of the actuators (prescribed
and torque-driven hinges), ``P_base`` that of the base constraints (towing) and ``P_h``
that of the fluid on the bodies. Over a period of a periodic gait ``<d KE_body/dt> = 0``
and the mean input power equals the mean power delivered to the fluid, ``-<P_h>``
(``methods.md`` 3.3, energy check). In the penalised one-field scheme the projection
delivers ``P_in`` to the whole momentum field (fluid and body interiors); ``-P_h`` is
the part that crosses the body surface, measured independently from the surface
stresses. The difference is the scheme's numerical dissipation, mostly the
penalisation's in the smeared interface band, first order in ``h``: 31% of ``P_in`` at
6 cells across a link, 19% at 12 (``benchmarks/energy_balance.py``, ``docs/power.md``).

Deforming bodies: ``P_h`` includes the power of the surface stresses on the deformation
velocity, ``sum_c f_c . u_def,c`` (``CoupledInfo.deformation_power``, column
``P_def_<b>``). For a fin-ray fin :func:`input_power` uses eq. 34 as the paper does
(pressure moment about the fin's base axis times the ray-averaged angular velocity, fin
inertia neglected); with the fin's inertia neglected, the power its deformation
actuators deliver is ``-P_def``, which :func:`step_columns` gives beside eq. 34
(``P_in_fin_<b>``) as a check of that approximation.

Units are those of the inputs (SI: W, N, N m, J; per unit span in 2D).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.bodies.geometry import deforms
from finray.errors import ModelError
from finray.mbd import spatial
from finray.mbd.dynamics import inverse_dynamics
from finray.mbd.kinematics import forward_kinematics, hinge_subspaces, kinetic_energy, momentum, world_twists
from finray.mbd.model import BASE_DOFS, Model
from finray.mbd.motion import Constant
from finray.mbd.state import State

__all__ = [
    "Wrenches", "stack_infos", "hydrodynamic_wrenches", "body_twists", "hinge_hydrodynamic_torques",
    "finite_difference_accelerations", "inverse_dynamics_torques", "actuated_hinges", "input_power",
    "fin_input_power", "towing_power", "hydrodynamic_power", "deformation_power", "body_kinetic_energy",
    "swimming_velocity", "output_power", "propulsive_efficiency", "force_coefficients",
    "strouhal_number", "tail_excursion", "FluidEnergy", "fluid_energy", "fluid_power",
    "period_window", "step_columns", "power_columns", "power_summary", "momentum_exchange_force",
]


class Wrenches(NamedTuple):
    """Hydrodynamic wrenches (T, N, n) on every body, world axes, ``[moment; force]`` about
    the body origin (2D: ``[M_z, F_x, F_y]``); zero on bodies without a shape."""

    pressure: np.ndarray
    viscous: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.pressure + self.viscous


# ---------------------------------------------------------------------------- inputs


def stack_infos(infos):
    """One :class:`~finray.coupling.CoupledInfo` with numpy leaves stacked along time.

    ``infos``: the list of per-chunk infos of :func:`finray.coupling.simulate_coupled`
    (each with a leading step axis), or a single chunk.
    """
    if not isinstance(infos, (list, tuple)) or hasattr(infos, "_fields"):
        infos = [infos]
    infos = [jax.device_get(i) for i in infos]
    return jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]), *infos)


def _states(states: State) -> State:
    return State(*(jnp.asarray(np.asarray(x), dtype=float) for x in states))


def _shaped(shapes: Sequence) -> list[int]:
    return [j for j, s in enumerate(shapes) if s is not None]


@jax.jit
def _kinematics_table(model: Model, states: State):
    """Per row: body poses (N, d+1, d+1), world twists (N, n), kinetic energy, total momentum."""
    def one(s):
        kin = forward_kinematics(model, s)
        return kin.poses, world_twists(model, kin), kinetic_energy(model, kin), momentum(model, kin)

    return jax.vmap(one)(states)


def _table(model: Model, states: State):
    return [np.asarray(x) for x in _kinematics_table(model, _states(states))]


# ---------------------------------------------------------------------------- wrenches


def hydrodynamic_wrenches(model: Model, shapes: Sequence, forces) -> Wrenches:
    """Per-body hydrodynamic wrench from the surface-stress forces (``methods.md`` 3.1).

    ``forces``: a stacked :class:`finray.fluid.immersed.Forces` (leaves (T, nb, ...), one
    row per shaped body in body order); :func:`finray.coupling.coupled_step` takes its
    moments about each body origin, so ``W_k = [M_k; F_k]`` needs no transport. Returns
    :class:`Wrenches` of shape (T, N, n), world axes.
    """
    shaped = _shaped(shapes)
    Fp = np.asarray(forces.pressure, dtype=float)
    T, N, n = Fp.shape[0], model.n_bodies, model.nv
    if Fp.shape[1] != len(shaped):
        raise ModelError(f"forces are given for {Fp.shape[1]} bodies, the shapes name {len(shaped)}")

    def wrench(F, M):
        F, M = np.asarray(F, dtype=float), np.asarray(M, dtype=float)
        M = M[..., None] if model.dim == 2 else M
        out = np.zeros((T, N, n))
        out[:, shaped] = np.concatenate([M, F], axis=-1)
        return out

    return Wrenches(wrench(forces.pressure, forces.moment_pressure), wrench(forces.viscous, forces.moment_viscous))


def body_twists(model: Model, states: State) -> np.ndarray:
    """``[omega; v_O]`` of every body in world axes (T, N, n) (eq. 11 rotated to world axes)."""
    return _table(model, states)[1]


def hinge_hydrodynamic_torques(model: Model, states: State, wrenches) -> np.ndarray:
    """Hydrodynamic torque at every hinge (T, N) by the backward wrench sweep (``methods.md`` 3.3).

    ``w_j = W_j + sum_{c child of j} ^cX_j^T w_c`` (body axes), ``tau^h_j = S_j^T w_j``: the
    moment about hinge ``j``'s axis of the fluid's wrenches on the subtree it carries (the
    root entry is 0). ``wrenches`` (T, N, n) world axes about the body origins.
    """
    return np.asarray(_wrench_sweep(model, _states(states), jnp.asarray(wrenches, dtype=float)))


@jax.jit
def _wrench_sweep(model: Model, states: State, wrenches):
    d = model.dim
    S = hinge_subspaces(model)

    def one(s, W):
        kin = forward_kinematics(model, s)
        Rs = kin.poses[:, :d, :d]
        f = list(jax.vmap(lambda R, w: spatial.world_axes_transform(R).T @ w)(Rs, W))
        tau = jnp.zeros(model.n_bodies)
        for j in reversed(model.order[1:]):
            tau = tau.at[j].set(S[j] @ f[j])
            a = model.parent[j]
            f[a] = f[a] + kin.X[j].T @ f[j]
        return tau

    return jax.vmap(one)(states, wrenches)


# ---------------------------------------------------------------------------- torques by inverse dynamics


def finite_difference_accelerations(states: State, scheme: str = "backward"):
    """``d nu/dt`` (T, n) and ``qdd`` (T, N) from the recorded velocities.

    ``backward``: ``(v_n - v_{n-1}) / (t_n - t_{n-1})``, the difference the impulse form of
    the coupled step takes (its constraint impulse turns ``v_{n-1}`` into ``v_n``); the first
    row repeats the second. ``central``: second-order differences (``numpy.gradient``).
    """
    t = np.asarray(states.t, dtype=float)
    out = []
    for v in (np.asarray(states.velocity, dtype=float), np.asarray(states.qd, dtype=float)):
        if len(t) < 2:
            raise ModelError("finite-difference accelerations need at least two recorded steps")
        if scheme == "backward":
            a = np.empty_like(v)
            a[1:] = np.diff(v, axis=0) / np.diff(t)[:, None]
            a[0] = a[1]
        elif scheme == "central":
            a = np.gradient(v, t, axis=0)
        else:
            raise ModelError(f"unknown difference scheme {scheme!r}; use 'backward' or 'central'")
        out.append(a)
    return out[0], out[1]


def inverse_dynamics_torques(model: Model, states: State, wrenches, scheme: str = "backward"):
    """Actuator torques (T, N) and base force (T, n) by inverse dynamics (``methods.md`` 3.3).

    Recursive Newton-Euler (:func:`finray.mbd.inverse_dynamics`) with the hydrodynamic
    wrenches as external wrenches (gravity and buoyancy added from the model) and
    finite-difference accelerations (:func:`finite_difference_accelerations`). For
    ``backward`` differences the state is taken at the middle of the step (velocities
    averaged, configuration of the step's end), where a backward difference is
    second-order. On free base DoFs the returned base force is the residual
    ``I^c_0 a_0 + beta*_0``, which should vanish; on constrained ones it is the force the
    constraint must supply. Uses the model's body inertias (the coupled step at density
    ratio 1 uses the grid-integrated inertia of the masks instead).
    """
    st = _states(states)
    acc, qdd = finite_difference_accelerations(states, scheme)
    if scheme == "backward":
        vel, qd = np.asarray(st.velocity), np.asarray(st.qd)
        vm, qm = vel.copy(), qd.copy()
        vm[1:] = 0.5 * (vel[1:] + vel[:-1])
        qm[1:] = 0.5 * (qd[1:] + qd[:-1])
        st = st._replace(velocity=jnp.asarray(vm), qd=jnp.asarray(qm))
    base, tau = _inverse_dynamics_rows(model, st, jnp.asarray(acc), jnp.asarray(qdd),
                                       jnp.asarray(wrenches, dtype=float))
    return np.asarray(tau), np.asarray(base)


@jax.jit
def _inverse_dynamics_rows(model: Model, states: State, acc, qdd, wrenches):
    return jax.vmap(lambda s, a, b, w: inverse_dynamics(model, s, a, b, w))(states, acc, qdd, wrenches)


# ---------------------------------------------------------------------------- powers


def actuated_hinges(model: Model) -> list[int]:
    """Hinges with an actuator: prescribed hinges (not fixed ones) and torque-driven ones."""
    out = []
    for j in model.order[1:]:
        if model.hinge_mode[j] == "torque":
            out.append(j)
        elif model.hinge_mode[j] == "prescribed" and not isinstance(model.laws[j], Constant):
            out.append(j)
    return out


def _actuator_torque(model: Model, states: State, torque):
    """Torque of each hinge's actuator (T, N): the recorded torque on prescribed hinges, the
    torque law on torque-driven ones (their spring and damper are not actuators)."""
    tau = np.array(torque, dtype=float)
    st = _states(states)
    for j in model.order[1:]:
        if model.hinge_mode[j] == "torque":
            law = model.torque_laws[j]
            tau[:, j] = np.asarray(jax.vmap(lambda t, q, v: law(t, q, v))(st.t, st.q[:, j], st.qd[:, j]))
        elif model.hinge_mode[j] == "passive":
            tau[:, j] = 0.0
    return tau


def fin_input_power(model: Model, shapes: Sequence, states: State, wrenches: Wrenches,
                    include_viscous: bool = False) -> np.ndarray:
    """Input power of every deformable fin (T, N), eq. 34 as the paper takes it.

    ``P = tau phi_dot`` with ``tau = -M^p . k`` the torque that balances the moment of the
    pressure force about the fin's base axis ``k`` (the paper integrates "the moment of
    pressure force along the fin's rotation axis over each fin surface"; fin inertia
    neglected) and ``phi_dot`` the ray-averaged angular velocity of the fin
    (:meth:`finray.bodies.deform.FinRays.mean_angular_velocity`). Zero for other bodies.
    ``include_viscous`` adds the viscous moment.
    """
    from finray.bodies.deform import FinRays

    st = _states(states)
    T = st.t.shape[0]
    out = np.zeros((T, model.n_bodies))
    fins = [j for j, s in enumerate(shapes) if isinstance(s, FinRays)]
    if not fins:
        return out
    poses = _table(model, states)[0]
    W = wrenches.pressure + (wrenches.viscous if include_viscous else 0.0)
    for j in fins:
        fin = shapes[j]
        k = np.eye(3)[2] if fin.axis == "z" else np.eye(3)[0]
        axis = np.einsum("tab,b->ta", poses[:, j, :3, :3], k)
        rate = np.asarray(jax.vmap(fin.mean_angular_velocity)(st.t))
        out[:, j] = -np.sum(W[:, j, :3] * axis, axis=-1) * rate
    return out


def input_power(model: Model, states: State, torque, shapes: Sequence | None = None,
                wrenches: Wrenches | None = None):
    """Input power ``P_in = sum_j tau_j . phi_dot_j`` (eq. 34), total (T,) and per body (T, N).

    Hinges: the actuator torque times the hinge rate, ``tau_j qd_j``, on prescribed hinges
    (``torque`` is the projection's constraint torque, ``info.torque``) and torque-driven
    ones (their torque law); passive springs store and dampers dissipate, they are not
    inputs. Deformable fins (``shapes`` and ``wrenches`` given): :func:`fin_input_power`.
    """
    tau = _actuator_torque(model, states, torque)
    per = tau * np.asarray(states.qd, dtype=float)
    per[:, model.root] = 0.0
    if shapes is not None and wrenches is not None:
        per = per + fin_input_power(model, shapes, states, wrenches)
    return per.sum(axis=1), per


def towing_power(model: Model, states: State, base_force) -> np.ndarray:
    """Power of the base constraints (T,), ``Q_base . nu`` (world axes; zero on a free base).

    ``base_force`` is ``info.base_force``, the generalised force the prescribed or fixed base
    DoFs exert (a towing carriage).
    """
    return np.sum(np.asarray(base_force, dtype=float) * np.asarray(states.velocity, dtype=float), axis=-1)


def hydrodynamic_power(model: Model, states: State, wrenches) -> np.ndarray:
    """``P_h = sum_k W_k . v_k`` (T,), the power of the fluid on the bodies (``methods.md`` 3.3).

    ``W_k`` world axes about the body origin, ``v_k = [omega; v_O]`` world axes. Negative
    when the bodies work on the fluid. The rigid part: the deformation part ``sum_c f_c .
    u_def,c`` of deforming bodies is :func:`deformation_power` (both are in ``P_h`` of
    :func:`step_columns`).
    """
    return np.sum(np.asarray(wrenches, dtype=float) * body_twists(model, states), axis=(1, 2))


def deformation_power(model: Model, shapes: Sequence, power) -> np.ndarray | None:
    """Power of the fluid on the deformation velocity of each body (T, N, 2), pressure and
    viscous parts, ``sum_c f_c . u_def,c`` over the body's interface band (surface stresses;
    zero for rigid bodies), from the stacked ``CoupledInfo.deformation_power`` (T, nb, 2), one
    row per shaped body in body order; ``None`` when no body deforms (``power`` is None)."""
    if power is None:
        return None
    pd = np.asarray(power, dtype=float)
    shaped = _shaped(shapes)
    if pd.shape[1] != len(shaped):
        raise ModelError(f"deformation power is given for {pd.shape[1]} bodies, the shapes name {len(shaped)}")
    out = np.zeros((pd.shape[0], model.n_bodies, 2))
    out[:, shaped] = pd
    return out


def body_kinetic_energy(model: Model, states: State) -> np.ndarray:
    """``KE = 1/2 sum_k v_k^T I_k v_k`` (T,) with the model's body inertias."""
    return _table(model, states)[2]


# ---------------------------------------------------------------------------- swimming numbers


def swimming_velocity(model: Model, states: State) -> np.ndarray:
    """Velocity of the centre of mass (T, d): total linear momentum over total mass."""
    P = _table(model, states)[3]
    return P[:, -model.dim:] / float(np.sum(np.asarray(model.mass)))


def _direction(mean_velocity, direction):
    if direction is not None:
        e = np.asarray(direction, dtype=float)
    else:
        e = np.asarray(mean_velocity, dtype=float)
    n = np.linalg.norm(e)
    return e / n if n > 0 else np.zeros_like(e)


def output_power(propulsive_force, mean_velocity, direction=None) -> np.ndarray:
    """``P_out = F_propulsion,x u_x`` (eq. 32), ``x`` the swimming direction.

    ``propulsive_force`` (T, d) is the sum of the propulsors' forces (eq. 33),
    ``mean_velocity`` (d,) the time-averaged swimming velocity; ``direction`` the unit
    vector ``x`` (default: along ``mean_velocity``, so that ``P_out = F . U_mean``).
    Positive when the propulsors push along the swimming direction.
    """
    e = _direction(mean_velocity, direction)
    return (np.asarray(propulsive_force) @ e) * float(np.asarray(mean_velocity) @ e)


def propulsive_efficiency(mean_output_power, mean_input_power) -> float:
    """``eta = P_out_mean / P_in_mean`` (eq. 31)."""
    return float(mean_output_power) / float(mean_input_power) if mean_input_power else float("nan")


def force_coefficients(forces, rho: float, speed: float, area: float) -> np.ndarray:
    """``C_f = F / (1/2 rho u^2 A)`` (eq. 30): ``area`` the reference area (the paper: the
    largest cross-section of the fish; a length per unit span in 2D), ``speed`` the
    time-averaged swimming speed."""
    return np.asarray(forces, dtype=float) / (0.5 * rho * speed ** 2 * area)


def strouhal_number(frequency: float, excursion: float, speed: float) -> float:
    """``St = f A / U`` with ``A`` the peak-to-peak lateral excursion of the tail
    (Triantafyllou et al. 1993; the case 3 towing speed ``u = f A / St``, eq. 22)."""
    return float(frequency) * float(excursion) / float(speed) if speed else float("nan")


def tail_excursion(model: Model, states: State, body: int, point, direction) -> float:
    """Peak-to-peak excursion of a body-frame ``point`` of ``body`` across ``direction``.

    2D: along the normal of ``direction``; 3D: along the principal direction of the
    displacement normal to ``direction``.
    """
    d = model.dim
    P = _table(model, states)[0][:, body]
    x = np.einsum("tab,b->ta", P[:, :d, :d], np.asarray(point, dtype=float)) + P[:, :d, d]
    e = _direction(direction, None)
    lat = x - np.outer(x @ e, e)
    lat = lat - lat.mean(axis=0)
    if not np.any(lat):
        return 0.0
    n = np.linalg.svd(lat, full_matrices=False)[2][0]
    y = lat @ n
    return float(y.max() - y.min())


# ---------------------------------------------------------------------------- the fluid's energy budget


class FluidEnergy(NamedTuple):
    """Energy of the flow after a step (scalars, or (T,) stacked): ``kinetic`` of the fluid
    outside the bodies (faces weighted by ``1 - chi_face``), ``dissipation`` its viscous
    dissipation rate ``2 mu sum (1 - chi) D:D h^d``, ``total_kinetic`` the kinetic energy of
    the whole momentum field (body interiors included), all times ``rho``."""

    kinetic: object
    dissipation: object
    total_kinetic: object


def fluid_energy(model: Model, shapes: Sequence, grid, cs, prm, mask_shift: float = 0.0,
                 symmetry=()) -> FluidEnergy:
    """:class:`FluidEnergy` of a :class:`~finray.coupling.CoupledState` (jit-able).

    The union mask is rebuilt at the tree's configuration (grid coordinates: the lab poses
    minus the frame displacement when the grid moves). Budget (periodic box or closed box
    with resting walls; open boundaries carry energy fluxes that are not counted):
    ``-P_h = dE_fluid/dt + eps`` (Batchelor 1967, eq. 3.4.5, with the body surface as the
    moving boundary that does the work). ``mask_shift``: the run's ``StepConfig.mask_shift``.
    ``symmetry``: the run's symmetry planes (``simulate_coupled(symmetry=...)``); the grid then
    holds ``1 / 2^m`` of the problem, and the energies returned are the whole problem's.
    """
    from finray.bodies.raster import body_masks, union_of
    from finray.bodies.window import mirror_planes
    from finray.coupling import grid_poses
    from finray.fluid import diagnostics

    whole = prm.rho * 2.0 ** len(mirror_planes(grid, symmetry))  # the planes are checked first
    poses = forward_kinematics(model, cs.mbd).poses
    frame = getattr(cs, "frame", None)
    if frame is not None:
        poses = grid_poses(model, poses, frame)
    un = union_of(grid, body_masks(grid, shapes, poses, cs.mbd.t, shift=mask_shift))
    u = cs.fluid.u
    return FluidEnergy(whole * diagnostics.kinetic_energy(u, grid, un.chi_face),
                       whole * diagnostics.viscous_dissipation(u, grid, prm.nu, un.chi),
                       whole * diagnostics.kinetic_energy(u, grid))


def fluid_power(energy: FluidEnergy, t, t_start: float, t_end: float) -> dict:
    """Mean power received by the fluid over ``[t_start, t_end]`` from :class:`FluidEnergy`
    samples at times ``t`` (every step or every few steps; both ends must be samples):
    ``P_fluid = (E(t_end) - E(t_start)) / span + mean dissipation`` (trapezoid rule), and
    ``dE_field_dt`` of the whole field."""
    t = np.asarray(t, dtype=float)
    tol = 1e-9 * max(1.0, abs(t_end))
    i0, i1 = int(np.argmin(np.abs(t - t_start))), int(np.argmin(np.abs(t - t_end)))
    if abs(t[i0] - t_start) > tol or abs(t[i1] - t_end) > tol or i1 <= i0:
        raise ModelError(f"the fluid energy record has no samples at t = {t_start:g} and {t_end:g}")
    span = float(t[i1] - t[i0])
    E, Et = np.asarray(energy.kinetic, dtype=float), np.asarray(energy.total_kinetic, dtype=float)
    eps = np.asarray(energy.dissipation, dtype=float)[i0:i1 + 1]
    mean_eps = float(np.sum(0.5 * (eps[1:] + eps[:-1]) * np.diff(t[i0:i1 + 1]))) / span
    dE = float(E[i1] - E[i0]) / span
    return {"dE_fluid_dt": dE, "dissipation": mean_eps, "P_fluid": dE + mean_eps,
            "dE_field_dt": float(Et[i1] - Et[i0]) / span}


# ---------------------------------------------------------------------------- tables


def period_window(t, period: float | None, n_periods: float = 1.0) -> np.ndarray:
    """Boolean mask of the rows in the last ``n_periods`` whole periods (all rows if None).

    Row ``n`` stands for the step ending at ``t_n``, so a window of ``m`` rows covers
    ``m`` steps exactly; a rectangle-rule mean over it is exact for a periodic signal
    sampled at a whole number of steps per period.
    """
    t = np.asarray(t, dtype=float)
    if period is None:
        return np.ones(t.shape, dtype=bool)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    m = int(round(n_periods * period / dt)) if dt > 0 else t.size
    if m > t.size:
        raise ModelError(f"the record has {t.size} steps; {n_periods:g} periods need {m}")
    mask = np.zeros(t.shape, dtype=bool)
    mask[t.size - m:] = True
    return mask


def _components(d):
    return ("x", "y") if d == 2 else ("x", "y", "z")


def _moment_names(d):
    return ("z",) if d == 2 else ("x", "y", "z")


def power_columns(model: Model, shapes: Sequence, infos, *, period: float | None = None,
                  body_length: float = 1.0, rho: float = 1.0, reference_area: float | None = None,
                  reference_speed: float | None = None, propulsors: Sequence | None = None,
                  direction=None, n_periods: float = 1.0, scheme: str = "backward") -> dict:
    """Time series of forces, torques and powers, one row per coupled step.

    ``infos``: stacked :class:`~finray.coupling.CoupledInfo` (or the list of chunks);
    ``period`` the gait period (time means below are over the last ``n_periods`` of it,
    the whole record if None); ``rho`` the fluid density of the forces (``FlowParams.rho``);
    ``propulsors`` the bodies (names or indices) whose forces make the propulsive force
    of eq. 33 (default: every body but the reference body, the paper's fins);
    ``direction`` the swimming direction ``x`` of eq. 32 (default: the mean velocity);
    ``reference_area`` and ``reference_speed`` (default: the mean speed) for eq. 30.

    Columns (``<b>`` a body name, ``<h>`` a hinge's body name, ``<c>`` an axis ``x, y(, z)``;
    units for SI inputs, per unit span in 2D):

    ==========================  ======  ==========================================================
    ``t``                       s       time at the end of the step
    ``P_in``                    W       input power, eq. 34 (actuated hinges and fins)
    ``P_in_<h>``                W       ``tau qd`` of each actuated hinge (eq. 34 term)
    ``P_in_fin_<b>``            W       eq. 34 of each fin-ray fin (pressure moment about its axis)
    ``P_base``                  W       power of the base constraints (towing)
    ``P_h``                     W       ``sum W_k . v_k``, fluid on bodies (negative: work on fluid)
    ``P_h_pressure``            W       pressure part of ``P_h``
    ``P_h_viscous``             W       viscous part of ``P_h``
    ``P_h_deformation``         W       part of ``P_h`` on the deformation velocity of deforming bodies
    ``P_def_<b>``               W       ``sum f . u_def`` on deforming body ``b`` (its actuators
                                        deliver ``-P_def`` to the fluid; compare ``P_in_fin_<b>``)
    ``KE_body``                 J       kinetic energy of the bodies
    ``energy_residual``         W       ``dKE/dt - P_in - P_base - P_h`` (backward difference)
    ``P_out``                   W       eq. 32, ``F_prop . x`` times the mean speed along ``x``
    ``F_prop_<c>``              N       propulsive force, eq. 33
    ``U_<c>``                   m/s     velocity of the centre of mass
    ``speed_bl``                1/s     ``|U|`` in body lengths per second
    ``Fp_<c>_<b>``              N       pressure force on body ``b``, world axes
    ``Fv_<c>_<b>``              N       viscous force on body ``b``
    ``Mp_<c>_<b>``              N m     pressure moment about body ``b``'s origin (``z`` in 2D)
    ``Mv_<c>_<b>``              N m     viscous moment about body ``b``'s origin
    ``Cf_<c>_<b>``              1       eq. 30 force coefficient (if ``reference_area``)
    ``tau_h_<h>``               N m     hydrodynamic torque at the hinge (wrench sweep)
    ``tau_id_<h>``              N m     actuator torque by inverse dynamics (cross-check of
                                        ``torque_<h>`` of ``timeseries.csv``)
    ``id_base_<dof>``           N, N m  inverse-dynamics base force (residual on free DoFs)
    ``Pm_<c>_<b>``              N s     linear momentum of body ``b``'s mask (rigid + deformation)
    ``Fc_<c>_<b>``              N       hinge and base reactions the coupling applied to body ``b``
                                        (:func:`momentum_exchange_force`: ``dPm/dt - Fc``)
    ==========================  ======  ==========================================================
    """
    info = stack_infos(infos)
    st = info.state
    d = model.dim
    t = np.asarray(st.t, dtype=float)
    W = hydrodynamic_wrenches(model, shapes, info.forces)
    Wt = W.total
    cols = {"t": t, **step_columns(model, shapes, info, body_length=body_length, propulsors=propulsors,
                                   wrenches=W)}
    ke = cols["KE_body"]
    dke = np.empty_like(ke)
    dke[1:] = np.diff(ke) / np.diff(t)
    dke[0] = np.nan
    cols["energy_residual"] = dke - cols["P_in"] - cols["P_base"] - cols["P_h"]

    short = period is not None and t.size < round(n_periods * period / float(np.median(np.diff(t))))
    win = period_window(t, None if short else period, n_periods)  # a short record: all of it
    U = np.stack([cols[f"U_{c}"] for c in _components(d)], axis=1)
    Umean = U[win].mean(axis=0)
    Fprop = np.stack([cols[f"F_prop_{c}"] for c in _components(d)], axis=1)
    cols["P_out"] = output_power(Fprop, Umean, direction)
    if reference_area is not None:
        speed = reference_speed if reference_speed is not None else float(np.linalg.norm(Umean))
        for j in _shaped(shapes):
            cf = force_coefficients(Wt[:, j, -d:], rho, speed, reference_area)
            for a, c in enumerate(_components(d)):
                cols[f"Cf_{c}_{model.names[j]}"] = cf[:, a]
    tau_id, base_id = inverse_dynamics_torques(model, st, Wt, scheme)
    for j in model.order[1:]:
        cols[f"tau_id_{model.names[j]}"] = tau_id[:, j]
    for name, i in BASE_DOFS[d].items():
        cols[f"id_base_{name}"] = base_id[:, i]
    return cols


def step_columns(model: Model, shapes: Sequence, infos, *, body_length: float = 1.0,
                 propulsors: Sequence | None = None, wrenches=None) -> dict:
    """The columns of :func:`power_columns` that depend on each step alone (no time window,
    no finite difference): powers, body kinetic energy, propulsive force, centre-of-mass
    velocity, per-body forces and moments, hinge hydrodynamic torques. A run driver appends
    them chunk by chunk (``finray.runner``)."""
    info = stack_infos(infos)
    st = info.state
    d = model.dim
    W = hydrodynamic_wrenches(model, shapes, info.forces) if wrenches is None else wrenches
    Wt = W.total
    cols: dict[str, np.ndarray] = {}
    p_in, per = input_power(model, st, info.torque, shapes, W)
    cols["P_in"] = p_in
    fins = fin_input_power(model, shapes, st, W)
    for j in actuated_hinges(model):  # the hinge term alone (a fin on a hinge has both)
        cols[f"P_in_{model.names[j]}"] = per[:, j] - fins[:, j]
    for j in np.flatnonzero(np.any(fins != 0, axis=0)):
        cols[f"P_in_fin_{model.names[j]}"] = fins[:, j]
    cols["P_base"] = towing_power(model, st, info.base_force)
    cols["P_h_pressure"] = hydrodynamic_power(model, st, W.pressure)
    cols["P_h_viscous"] = hydrodynamic_power(model, st, W.viscous)
    pd = deformation_power(model, shapes, getattr(info, "deformation_power", None))
    if pd is not None:  # the deformation part of P_h, split as the rigid part
        cols["P_h_pressure"] = cols["P_h_pressure"] + pd[..., 0].sum(axis=1)
        cols["P_h_viscous"] = cols["P_h_viscous"] + pd[..., 1].sum(axis=1)
        cols["P_h_deformation"] = pd.sum(axis=(1, 2))
        for j in _shaped(shapes):
            if deforms(shapes[j]):
                cols[f"P_def_{model.names[j]}"] = pd[:, j].sum(axis=-1)
    cols["P_h"] = cols["P_h_pressure"] + cols["P_h_viscous"]
    cols["KE_body"] = body_kinetic_energy(model, st)
    U = swimming_velocity(model, st)
    prop = _propulsors(model, propulsors)
    Fprop = Wt[:, prop, -d:].sum(axis=1)
    for a, c in enumerate(_components(d)):
        cols[f"F_prop_{c}"] = Fprop[:, a]
    for a, c in enumerate(_components(d)):
        cols[f"U_{c}"] = U[:, a]
    cols["speed_bl"] = np.linalg.norm(U, axis=1) / body_length
    na = model.nv - d  # angular components first
    for j in _shaped(shapes):
        b = model.names[j]
        for part, Wp in (("p", W.pressure), ("v", W.viscous)):
            for a, c in enumerate(_components(d)):
                cols[f"F{part}_{c}_{b}"] = Wp[:, j, na + a]
            for a, c in enumerate(_moment_names(d)):
                cols[f"M{part}_{c}_{b}"] = Wp[:, j, a]
    tau_h = hinge_hydrodynamic_torques(model, st, Wt)
    for j in model.order[1:]:
        cols[f"tau_h_{model.names[j]}"] = tau_h[:, j]
    if getattr(info, "momentum", None) is not None:  # the momentum-exchange route (momentum_exchange_force)
        for k, j in enumerate(_shaped(shapes)):
            for a, c in enumerate(_components(d)):
                cols[f"Pm_{c}_{model.names[j]}"] = np.asarray(info.momentum)[:, k, a]
                cols[f"Fc_{c}_{model.names[j]}"] = np.asarray(info.constraint_force)[:, k, a]
    return cols


def momentum_exchange_force(table: dict, body: str, axis: str = "x") -> np.ndarray:
    """The fluid force on ``body`` the coupled dynamics feels: ``dP/dt - F_c`` from the columns
    ``Pm_<c>_<b>`` (mask momentum, rigid plus deformation) and ``Fc_<c>_<b>`` (hinge and base
    reactions the projection applied), ``dP/dt`` by central differences in time.

    It is the penalisation momentum exchange (``methods.md`` 3.2) and converges to the
    surface-stress integral ``Fp + Fv`` with the grid; on thin, coarsely resolved fins the two
    differ (``docs/power.md``)."""
    P, Fc = table[f"Pm_{axis}_{body}"], table[f"Fc_{axis}_{body}"]
    return np.gradient(P, table["t"]) - Fc


def _propulsors(model: Model, propulsors) -> list[int]:
    if propulsors is None:
        rest = [j for j in range(model.n_bodies) if j != model.root]
        return rest or [model.root]
    return [model.index(p) if isinstance(p, str) else int(p) for p in propulsors]


def power_summary(model: Model, shapes: Sequence, infos, *, period: float, n_periods: float = 1.0,
                  body_length: float = 1.0, rho: float = 1.0, reference_area: float | None = None,
                  reference_speed: float | None = None, propulsors: Sequence | None = None,
                  direction=None, tail: tuple | None = None, excursion: float | None = None,
                  scheme: str = "backward", columns: dict | None = None) -> dict:
    """Means over the last ``n_periods`` whole periods (see :func:`power_columns` for the inputs).

    Keys: ``P_in``, ``P_base``, ``P_h`` (with ``_pressure``/``_viscous``), ``P_out``
    (eq. 32 with the mean force and speed), ``efficiency`` (eq. 31), ``speed`` and
    ``velocity`` (centre of mass), ``speed_bl_per_s``, ``speed_bl_per_period``,
    ``strouhal`` (``tail = (body, point in its frame)`` or ``excursion``),
    ``thrust`` (mean propulsive force along the swimming direction), ``Cf_<c>_<b>``,
    ``P_h_deformation``, ``P_def_<b>`` and ``P_in_fin_<b>`` (deforming bodies and fins),
    ``energy_balance`` (``(<P_in> + <P_base> + <P_h> - dKE/T_w) / <P_in>``, the relative
    error of the body energy balance over the window, zero in exact arithmetic),
    ``dKE_body_dt`` (the bodies' kinetic-energy change over the window divided by its
    length), ``power_to_fluid_error`` (``(<P_in> + <P_base> + <P_h>) / <P_in>``, the same
    without it) and ``torque_agreement`` per actuated hinge: the rms of
    ``tau_id - torque`` over the rms of ``torque``.
    """
    info = stack_infos(infos)
    cols = columns if columns is not None else power_columns(
        model, shapes, info, period=period, body_length=body_length, rho=rho, reference_area=reference_area,
        reference_speed=reference_speed, propulsors=propulsors, direction=direction, n_periods=n_periods,
        scheme=scheme)
    st = info.state
    d = model.dim
    t = cols["t"]
    win = period_window(t, period, n_periods)
    first = int(np.argmax(win))
    span = float(t[-1] - t[first - 1]) if first > 0 else float(t[-1] - t[0])
    U = np.stack([cols[f"U_{c}"] for c in _components(d)], axis=1)
    Umean = U[win].mean(axis=0)
    speed = float(np.linalg.norm(Umean))
    e = _direction(Umean, direction)
    Fprop = np.stack([cols[f"F_prop_{c}"] for c in _components(d)], axis=1)
    out = {k: float(np.mean(cols[k][win])) for k in ("P_in", "P_base", "P_h", "P_h_pressure", "P_h_viscous")}
    out["P_out"] = float(np.mean(cols["P_out"][win]))
    out["efficiency"] = propulsive_efficiency(out["P_out"], out["P_in"])
    out["thrust"] = float(Fprop[win].mean(axis=0) @ e)
    out["velocity"] = Umean.tolist()
    out["speed"] = speed
    out["speed_bl_per_s"] = speed / body_length
    out["speed_bl_per_period"] = speed * period / body_length
    if excursion is None and tail is not None:
        body, point = tail
        j = model.index(body) if isinstance(body, str) else int(body)
        sel = _select(st, win)
        excursion = tail_excursion(model, sel, j, point, Umean if direction is None else direction)
    if excursion is not None:
        out["tail_excursion"] = float(excursion)
        out["strouhal"] = strouhal_number(1.0 / period, excursion, speed)
    for k in cols:
        if k.startswith(("Cf_", "P_def_", "P_in_fin_")) or k == "P_h_deformation":
            out[k] = float(np.mean(cols[k][win]))
    ke = cols["KE_body"]
    dke = (ke[-1] - ke[first - 1]) / span if first > 0 else float("nan")
    gain = out["P_in"] + out["P_base"]
    out["dKE_body_dt"] = float(dke)
    out["energy_balance"] = float((gain + out["P_h"] - dke) / gain) if gain else float("nan")
    out["power_to_fluid_error"] = (gain + out["P_h"]) / gain if gain else float("nan")
    agree = {}
    for j in actuated_hinges(model):
        if model.hinge_mode[j] != "prescribed":
            continue
        b = model.names[j]
        ref = np.asarray(info.torque, dtype=float)[win, j]
        diff = cols[f"tau_id_{b}"][win] - ref
        agree[b] = float(np.sqrt(np.mean(diff ** 2)) / max(np.sqrt(np.mean(ref ** 2)), 1e-300))
    out["torque_agreement"] = agree
    return out


def _select(states: State, mask) -> State:
    return State(*(np.asarray(x)[mask] for x in states))
