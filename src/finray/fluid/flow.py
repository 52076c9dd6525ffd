"""One incompressible Navier-Stokes step on the MAC grid, chunks of steps, and the driver.

Equations (lab-frame velocity ``u`` on a grid translating with the frame velocity ``U_f``, so the
transport velocity is ``u - U_f`` and no fictitious force appears; methods.md 4.4):

    du/dt + div((u - U_f) (x) u) = -grad p + nu lap u,   div u = chi div u_s,

with bodies imposed by implicit Brinkman penalisation (Gazzola et al. 2011).  Time stepping is a
strong-stability-preserving Runge-Kutta scheme (Shu & Osher 1988; ``rk2`` = Heun, ``rk3``) with one
penalisation and one exact projection per stage (the "projection per stage" fractional-step RK of
e.g. Le & Moin 1991):

    v_i = a_i u^n + b_i (v_{i-1} + dt R(v_{i-1}, t + c_{i-1} dt))     (R: convection + diffusion)
    v_i <- boundary faces at t + c_i dt;  penalise;  project onto div v_i = chi div u_s.

The pressure reported is ``sum_i w_i phi_i / dt`` with ``w_i = prod_{j>i} b_j`` (the weight with
which stage ``i``'s projection enters ``u^{n+1}``); the same weights sum the penalisation
increments for the momentum-exchange force.

A step is a pure function (no data-dependent Python control flow, no ``while_loop``), so it can be
``jit``-ed, ``scan``-ned (:func:`run_chunk`) and differentiated.  The time step is chosen between
chunks (:func:`stable_dt`), on the device; :func:`simulate` is the host loop that checks inputs and
stops with the step and place where the velocity first becomes non-finite.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from finray.fluid import immersed
from finray.fluid.advection import SCHEMES, convective_flux
from finray.fluid.diffusion import viscous_flux
from finray.fluid.grid import FluidError, Grid, _take, divergence, gradient, pad_component
from finray.fluid.poisson import divergence_residual, pressure_projection, solve_poisson

__all__ = [
    "FlowState", "FlowParams", "StepConfig", "StepInfo", "momentum_rhs", "projected_stages", "step", "run_chunk",
    "stable_dt", "simulate", "initial_state", "params", "CFL_MAX", "TIME_SCHEMES", "ONE_PROJECTION",
]

#: largest advective CFL number (sum over axes of |u| dt / h) the schemes are run at
CFL_MAX = 1.0
#: viscous limit dt <= FOURIER * h^2 / (d nu) (RK2/RK3 on the 3-point Laplacian: 0.5 is the bound)
FOURIER = 0.4

_TABLEAUX = {  # a_i, b_i, c_i (stage end times), SSP form
    "rk2": ((0.0, 0.5), (1.0, 0.5), (1.0, 1.0)),
    "rk3": ((0.0, 0.75, 1.0 / 3.0), (1.0, 0.25, 2.0 / 3.0), (1.0, 0.5, 1.0)),
}
#: Heun's stages with one projection per step, the predictor stage carrying the previous step's
#: pressure gradient (:func:`_one_projection_stages`); fluid-only runs (the coupled step projects
#: every stage)
ONE_PROJECTION = "rk2-lagged-pressure"
TIME_SCHEMES = (*_TABLEAUX, ONE_PROJECTION)


class FlowState(NamedTuple):
    """Velocity (face tuple), kinematic pressure (cells) of the last step, time (scalar)."""

    u: tuple
    p: jax.Array
    t: jax.Array


class FlowParams(NamedTuple):
    """Differentiable parameters: kinematic viscosity, frame velocity (d,), fluid density."""

    nu: jax.Array
    frame_velocity: jax.Array
    rho: jax.Array


@dataclasses.dataclass(frozen=True)
class StepConfig:
    """Static choices: advection scheme, time scheme, penalisation factor ``lam`` (inf allowed),
    fluid-side lift distances (cells) of the surface pressure and viscous stress (a pair is
    continued to three points, ``immersed.lift_points``), iterative refinements of each projection
    (``None``: in float32 each projection is warm-started from the pressure of the previous stage
    or step, :func:`stage_projection`, which keeps |div u| <= 1e-5 on grids up to ~128^2 at
    |u| ~ 1 at the cost of one gradient; in float64 none; an integer: that many refinement
    solves, no warm start); ``mask_shift``: cells by which the coupled bodies' mask transition
    is moved inward (:func:`finray.fluid.immersed.mask_from_sdf`, 0 to 1.5; 0 puts the mask's
    1/2 level on the surface); ``lift_origin``: where the lift distances are measured from,
    ``"band"`` (each band cell) or ``"surface"`` (the surface point nearest each band cell, found
    from the mask, :func:`finray.fluid.immersed.lift_offset`).

    Two options of bodies with prescribed motion (:func:`step`; a coupled run refuses them),
    which together make the steady state of a penalised flow independent of ``dt``
    (docs/fluid.md): ``band_time``, the relaxation time of the penalised band
    (:func:`finray.fluid.immersed.penalty_fraction`; None: each stage imposes the solid
    fraction, ``alpha = chi``), and ``pressure_guess``: each stage penalises towards
    ``u_s + grad(b_i dt p_last)``, the gradient its projection is about to subtract, so that the
    solid's velocity after the projection is ``u_s`` up to the change of the pressure over the
    step instead of ``u_s - dt grad p``."""

    advection: str = "quick"
    time_scheme: str = "rk2"
    lam: float = math.inf
    lift: tuple = (2.0, 3.0)
    lift_origin: str = "band"
    refine: int | None = None
    mask_shift: float = 0.0
    band_time: float | None = None
    pressure_guess: bool = False

    def __post_init__(self):
        if self.advection not in SCHEMES:
            raise FluidError(f"unknown advection scheme {self.advection!r}; valid: {', '.join(SCHEMES)}")
        if self.time_scheme not in TIME_SCHEMES:
            raise FluidError(f"unknown time scheme {self.time_scheme!r}; valid: {', '.join(TIME_SCHEMES)}")
        if not self.lam > 0:
            raise FluidError(f"penalisation factor lam must be positive (inf allowed), got {self.lam}")
        if self.lift_origin not in immersed.LIFT_ORIGINS:
            raise FluidError(f"unknown lift origin {self.lift_origin!r}; valid: {', '.join(immersed.LIFT_ORIGINS)}")
        if not 0.0 <= self.mask_shift <= 1.5:
            raise FluidError(f"mask_shift must be between 0 and 1.5 cells, got {self.mask_shift}")
        if self.band_time is not None:
            if not (isinstance(self.band_time, (int, float)) and math.isfinite(self.band_time)
                    and self.band_time > 0):
                raise FluidError(f"band_time must be a positive time (or None), got {self.band_time!r}")
            if not math.isinf(self.lam):
                raise FluidError(f"band_time applies to lam = inf only (the mask as a volume fraction), "
                                 f"got lam = {self.lam}")

    @property
    def prescribed_only(self) -> tuple:
        """The options set that only the fluid step with prescribed bodies implements."""
        return tuple(n for n, on in (("band_time", self.band_time is not None),
                                     ("pressure_guess", self.pressure_guess)) if on)


class StepInfo(NamedTuple):
    """Per-step record: time after the step, max |u|, max |div u - target| over all stages, forces."""

    t: jax.Array
    umax: jax.Array
    max_div: jax.Array
    forces: immersed.Forces | None


def params(grid: Grid, nu, frame_velocity=None, rho=1.0) -> FlowParams:
    """Build :class:`FlowParams` in the grid's dtype, checking that ``nu`` is positive."""
    if not isinstance(nu, jax.core.Tracer):
        nu_v = float(np.asarray(nu))
        if not (np.isfinite(nu_v) and nu_v > 0):
            raise FluidError(f"kinematic viscosity must be positive and finite, got {nu_v}")
    fv = jnp.zeros((grid.ndim,), grid.dtype) if frame_velocity is None else \
        jnp.broadcast_to(jnp.asarray(frame_velocity, grid.dtype), (grid.ndim,))
    return FlowParams(jnp.asarray(nu, grid.dtype), fv, jnp.asarray(rho, grid.dtype))


def initial_state(grid: Grid, u=None, t=0.0, project: bool = True) -> FlowState:
    """State from a face velocity tuple (zeros by default), boundary faces set and projected."""
    u = grid.zeros_velocity() if u is None else tuple(jnp.asarray(c, grid.dtype) for c in u)
    for a in range(grid.ndim):
        if tuple(u[a].shape) != grid.face_shape(a):
            raise FluidError(f"velocity component {a} must have shape {grid.face_shape(a)}, got {u[a].shape}")
    t = jnp.asarray(t, grid.dtype)
    return FlowState(_start_faces(u, grid, t, project), jnp.zeros(grid.shape, grid.dtype), t)


@partial(jax.jit, static_argnames=("project",))
def _start_faces(u, grid: Grid, t, project: bool):
    """The boundary faces set and (``project``) the field projected, as one compiled program
    (run op by op, its many small operations were each compiled on their own)."""
    u = set_boundary_faces(u, grid, t)
    return pressure_projection(u, grid)[0] if project else u


# ------------------------------------------------------------------------------------------------
# boundary faces
# ------------------------------------------------------------------------------------------------

def _set_layer(x, axis, index, value):
    idx = [slice(None)] * x.ndim
    idx[axis] = index
    return x.at[tuple(idx)].set(value)


def set_boundary_faces(u, grid: Grid, t):
    """Impose the normal velocity on wall (0) and inflow (given) boundary faces."""
    out = list(u)
    for a in range(grid.ndim):
        if grid.is_periodic(a):
            continue
        for side in (0, 1):
            kind = grid.kind(a, side)
            if kind in ("noslip", "slip"):
                out[a] = _set_layer(out[a], a, 0 if side == 0 else -1, 0.0)
            elif kind == "inflow":
                out[a] = _set_layer(out[a], a, 0 if side == 0 else -1,
                                    grid.bc_value(a, side, t)[a].astype(out[a].dtype))
    return tuple(out)


def _outflow_tendency(ua, a, grid, uf_a):
    """Convective outflow ``du/dt + U_c du/dn = 0`` on the outflow faces of component ``a``.

    ``U_c`` is the mean outward normal velocity relative to the grid over the face (>= 0).
    Returns the tendency on the two boundary layers (lo, hi); zero on non-outflow faces.
    """
    h = grid.h
    n = ua.shape[a]
    res = []
    for side in (0, 1):
        if grid.kind(a, side) != "outflow":
            res.append(None)
            continue
        b0 = _take(ua, a, 0, 1) if side == 0 else _take(ua, a, n - 1, n)
        b1 = _take(ua, a, 1, 2) if side == 0 else _take(ua, a, n - 2, n - 1)
        sgn = -1.0 if side == 0 else 1.0
        uc = jnp.maximum(jnp.mean(sgn * (b0 - uf_a)), 0.0)
        res.append(-uc * (b0 - b1) / h)
    return res


# ------------------------------------------------------------------------------------------------
# momentum right-hand side
# ------------------------------------------------------------------------------------------------

def _after(u, dep):
    """``u`` unchanged, but computed after ``dep`` (``u + 0 sum(dep)``): orders the components.

    Without it XLA's CPU scheduler builds the padded copies of every component before the first
    tendency (201 instead of 122 bytes per cell for a 3D step at 64^3, docs/fluid.md); an
    ``optimization_barrier`` does not survive to scheduling there.  The dependency is a full
    reduction, which XLA computes once: a single element of ``dep`` is fused into every
    consumer and recomputed there (a 3D periodic step ran 6x slower that way).  A non-finite
    ``dep`` makes ``u`` NaN, which the run's check stops on anyway.
    """
    z = 0.0 * jnp.sum(dep)
    return tuple(x + z for x in u)


def momentum_rhs(u, grid: Grid, t, nu, frame_velocity, scheme: str = "quick"):
    """Convection + diffusion tendency ``-div((u - U_f) (x) u - nu grad u)`` for every face.

    Conservative finite-volume form on the MAC grid (Harlow & Welch 1965): the flux of ``u_a`` is
    evaluated at cell centres (direction ``a``) and at cell edges (other directions) with the
    transport velocity interpolated there.  Boundary faces of walls/inflow get zero tendency (their
    value is imposed); outflow faces get the convective outflow tendency.
    """
    d, h = grid.ndim, grid.h
    out = []
    for a in range(d):
        ua = u[a]
        tend = jnp.zeros_like(ua)
        for b in range(d):
            # one direction's padded copies are made after the previous direction's share of
            # the tendency, so that only they are alive (XLA keeps all of a component's copies
            # otherwise: a 3D chunk needed 20 to 32 more bytes per cell, docs/fluid.md); ``ub`` is the
            # transport component, padded below
            ua_b, ub = (ua, u[b]) if b == 0 else _after((ua, u[b]), tend)
            P = pad_component(ua_b, a, b, grid, t, ng=2)
            L = P.shape[b]
            qm1, q0, q1, q2 = (_take(P, b, k, L - 3 + k) for k in range(4))
            if b == a:
                vel = 0.5 * (q0 + q1) - frame_velocity[a]
            else:
                Q = pad_component(ub, b, a, grid, t, ng=1)
                m = ua.shape[a]
                vb = 0.5 * (_take(Q, a, 0, m) + _take(Q, a, 1, m + 1))
                if grid.is_periodic(b):
                    vb = jnp.concatenate([vb, _take(vb, b, 0, 1)], axis=b)
                vel = vb - frame_velocity[b]
            flux = convective_flux(qm1, q0, q1, q2, vel, scheme) + viscous_flux(q0, q1, nu, h)
            tend = tend - (_take(flux, b, 1, None) - _take(flux, b, 0, -1)) / h
        if not grid.is_periodic(a):
            n = ua.shape[a]
            ob = _outflow_tendency(ua, a, grid, frame_velocity[a])
            for side, layer in ((0, 0), (1, n - 1)):
                val = 0.0 if ob[side] is None else jnp.squeeze(ob[side], axis=a)
                tend = _set_layer(tend, a, layer, val)
        out.append(tend)
        if a < d - 1:
            u = _after(u, tend)
    return tuple(out)


# ------------------------------------------------------------------------------------------------
# one step
# ------------------------------------------------------------------------------------------------

def _max_abs(u):
    """``max |u|`` over the components (by :func:`_max_magnitude`, one pass over each)."""
    return jnp.max(jnp.stack([_max_magnitude(c) for c in u]))


def _max_magnitude(x):
    """``max |x|`` as ``max(max x, -min x)``.

    Written as ``max(abs(x))`` over the divergence, XLA's CPU backend hands the reduction its
    operands as materialised slices of every face component (six full-size copies in 3D, 24 bytes
    per cell at the peak of a step); with two reductions of the one stencil result it stores that
    result once (4 bytes per cell; docs/fluid.md).
    """
    return jnp.maximum(jnp.max(x), -jnp.min(x))


def _warm_started(config: StepConfig, grid: Grid) -> bool:
    """Whether projections start from the previous potential (``refine=None`` in float32)."""
    return config.refine is None and grid.dtype == jnp.float32


def stage_projection(v, grid: Grid, target, config: StepConfig, i: int, dt, p_last, phi_prev):
    """Projection of Runge-Kutta stage ``i`` (:func:`finray.fluid.poisson.pressure_projection`).

    With ``config.refine = None`` in float32 it is warm-started from the potential the stage
    approximates: ``b_0 dt p_last`` in stage 0 (``p_last``, the previous step's pressure) and
    ``(b_i / b_{i-1}) phi_{i-1}`` after (stage ``i`` projects ``b_i`` times a step's pressure
    impulse).  The round-off of the solve then scales with the change of the potential, not with
    the potential, so no refinement solve is needed.  Where ``p_last`` is zero everywhere (a start
    from rest: no guess, and stage 0's potential holds the impulsive start) every stage adds one
    refinement solve under ``lax.cond``.  Otherwise each projection does ``config.refine``
    refinement solves.
    """
    if not _warm_started(config, grid):
        return pressure_projection(v, grid, target, config.refine)
    b_s = _TABLEAUX[config.time_scheme][1]
    start = b_s[0] * dt * p_last if i == 0 else (b_s[i] / b_s[i - 1]) * phi_prev
    return pressure_projection(v, grid, target, 0, start=start, refine_if=jnp.all(p_last == 0))


class Stages(NamedTuple):
    """What :func:`projected_stages` returns: the projected velocity after the last stage, the
    step's pressure ``p = sum_i w_i phi_i / dt``, the weights ``w_i = prod_{j>i} b_j`` with which
    stage ``i``'s impulses enter ``u^{n+1}``, and the largest ``|div u - target|`` over the stages."""

    u: tuple
    p: jax.Array
    weights: list
    max_div: jax.Array


def projected_stages(u0, t0, dt, grid: Grid, prm: FlowParams, config: StepConfig, p_last,
                     constrain: Callable | None = None) -> Stages:
    """The Runge-Kutta stages of one step in SSP form (``v_i = a_i u0 + b_i (v_{i-1} + dt R(v_{i-1}))``),
    each followed by its boundary faces, ``constrain`` and a projection (:func:`stage_projection`).

    ``constrain(i, v, t_i) -> (v, target)`` is where immersed bodies act on stage ``i``: it returns
    the penalised velocity and the divergence target of the projection (``None``: zero).  The
    fluid step penalises given masks (:func:`step`); the coupled step solves the bodies' motion
    there (``finray.coupling.coupled_step``).
    """
    if config.time_scheme == ONE_PROJECTION:
        return _one_projection_stages(u0, t0, dt, grid, prm, config, p_last, constrain)
    a_s, b_s, c_s = _TABLEAUX[config.time_scheme]
    v = u0
    t_prev = t0
    phis, divs = [], []
    for i in range(len(a_s)):
        R = momentum_rhs(v, grid, t_prev, prm.nu, prm.frame_velocity, config.advection)
        v = tuple(a_s[i] * x0 + b_s[i] * (x + dt * r) for x0, x, r in zip(u0, v, R))
        t_i = t0 + c_s[i] * dt
        v = set_boundary_faces(v, grid, t_i)
        target = None
        if constrain is not None:
            v, target = constrain(i, v, t_i)
        v, phi = stage_projection(v, grid, target, config, i, dt, p_last, phis[-1] if phis else None)
        dv = divergence(v, grid)
        divs.append(_max_magnitude(divergence_residual(dv, target)))
        phis.append(phi)
        t_prev = t_i
    n = len(a_s)
    w = [float(np.prod(b_s[i + 1:])) for i in range(n)]
    p = sum(wi * phi for wi, phi in zip(w, phis)) / dt
    return Stages(v, p, w, jnp.max(jnp.stack(divs)))


def _one_projection_stages(u0, t0, dt, grid: Grid, prm: FlowParams, config: StepConfig, p_last,
                           constrain: Callable | None = None) -> Stages:
    """Heun's two stages with one projection per step (``ONE_PROJECTION``).

    The predictor replaces the projected tendency ``P R(u^n)`` by ``R(u^n) - grad p_last``:

        v_1 = u^n + dt (R(u^n) - grad p_last),
        u^{n+1} = P[(u^n + v_1 + dt grad p_last + dt R(v_1)) / 2]   (= P[u^n + dt (R(u^n) + R(v_1))/2]),

    where ``P`` projects onto ``div u = chi div u_s`` (Heun's ``u^n/2 + (v_1 + dt R(v_1))/2`` with
    the gradient part of ``v_1``, which ``P`` removes, taken out).  Since ``p_last`` (the previous
    step's pressure) differs from the pressure at ``t^n`` by O(dt), ``v_1`` differs from Heun's projected
    stage by O(dt^2), ``R(v_1)`` likewise, and the step keeps Heun's local error O(dt^3): second
    order, as the incremental pressure-correction schemes of Van Kan (1986) and Armfield & Street
    (1999), which also start each step from the previous pressure gradient.  The step's velocity
    is exactly projected (its divergence at round-off); ``v_1`` is not (its divergence is O(dt^2),
    and it is only used to evaluate ``R``).  One pressure solve per step instead of two.  Where
    ``p_last`` is zero (a start from rest) the first step takes the pressure of ``t^n`` instead,
    ``lap p = div R(u^n)`` (one more solve, under ``lax.cond``; in float32 the projection then adds
    a refinement solve, as :func:`stage_projection` does); without it the first step's lag is O(1)
    and the run's error, still second order, about 700 times that of ``rk2`` on the Taylor-Green
    vortex (85 times with it).
    Bodies are penalised in both stages (``constrain``): ``v_1`` where ``R(v_1)`` is evaluated,
    and ``u^{n+1}`` before the projection; only the second enters ``u^{n+1}`` (weights ``(0, 1)``:
    the sum takes the unpenalised ``v_1``, whose ``- dt grad p_last`` the added gradient cancels;
    taking the penalised one would leave ``chi (1 - chi) dt grad p_last / 2`` in the interface
    band).
    The pressure reported is ``phi / dt``.
    """
    t1 = t0 + dt
    R0 = momentum_rhs(u0, grid, t0, prm.nu, prm.frame_velocity, config.advection)
    # a start from rest has no pressure yet: the one of t^n, lap p = div R(u^n), under lax.cond
    fresh = jnp.all(p_last == 0)
    p_last = jax.lax.cond(fresh, lambda p: solve_poisson(divergence(R0, grid), grid), lambda p: p, p_last)
    g = gradient(p_last, grid)
    v1 = set_boundary_faces(tuple(x + dt * (r - ga) for x, r, ga in zip(u0, R0, g)), grid, t1)
    R1 = momentum_rhs(v1 if constrain is None else constrain(0, v1, t1)[0], grid, t1, prm.nu,
                      prm.frame_velocity, config.advection)
    # u^n + dt (R0 + R1) / 2 written with v_1 (not penalised), so that R0 need not stay alive
    v = tuple(0.5 * (x0 + x1 + dt * (ga + r1)) for x0, x1, ga, r1 in zip(u0, v1, g, R1))
    v = set_boundary_faces(v, grid, t1)
    target = None
    if constrain is not None:
        v, target = constrain(1, v, t1)
    if _warm_started(config, grid):
        v, phi = pressure_projection(v, grid, target, 0, start=dt * p_last, refine_if=fresh)
    else:
        v, phi = pressure_projection(v, grid, target, config.refine)
    dv = divergence(v, grid)
    max_div = _max_magnitude(divergence_residual(dv, target))
    return Stages(v, phi / dt, [0.0, 1.0], max_div)


def step(state: FlowState, dt, grid: Grid, prm: FlowParams, bodies: immersed.Bodies | None = None,
         config: StepConfig = StepConfig(), bodies_prev: immersed.Bodies | None = None):
    """Advance ``state`` by ``dt``; returns ``(new_state, StepInfo)``.

    ``bodies`` (masks and solid velocities at ``t + dt``) are penalised in every stage and their
    forces computed; ``bodies_prev`` (the same bodies at ``t``), if given, adds the unsteady
    internal-momentum term ``rho d/dt sum chi u_s h^d`` to the momentum-exchange force.
    """
    dt = jnp.asarray(dt, grid.dtype)
    constrain, incs = None, []
    if bodies is not None:
        un = immersed.union(bodies, grid)
        target = immersed.divergence_source(bodies, un, grid)

        guess = _pressure_guess_factors(config.time_scheme) if config.pressure_guess else None

        def constrain(i, v, t_i):
            shift = gradient(guess[i] * dt * state.p, grid) if guess is not None and guess[i] else None
            v, inc = immersed.penalize(v, un, dt, config.lam, config.band_time, shift)
            incs.append(inc)
            return v, target

    st = projected_stages(state.u, state.t, dt, grid, prm, config, state.p, constrain)
    v, p, w = st.u, st.p, st.weights
    forces = None
    if bodies is not None:
        inc = tuple(sum(w[i] * incs[i][a] for i in range(len(w))) for a in range(grid.ndim))
        Fpen, Mpen = immersed.penalty_forces(inc, dt, bodies, un, grid, prm.rho)
        if bodies_prev is not None:
            dF, dM = _internal_momentum_rate(bodies, bodies_prev, grid, dt, prm.rho)
            Fpen, Mpen = Fpen + dF, Mpen + dM
        Fp, Fv, Mp, Mv = immersed.surface_forces(v, p, bodies, un, grid, prm.nu, prm.rho, config.lift,
                                                 config.lift_origin)
        forces = immersed.Forces(Fp, Fv, Fpen, Mp, Mv, Mpen)
    new = FlowState(v, p, state.t + dt)
    return new, StepInfo(new.t, _max_abs(v), st.max_div, forces)


def _pressure_guess_factors(time_scheme: str) -> tuple:
    """Stage ``i``'s projection potential in units of ``dt p`` (``StepConfig.pressure_guess``):
    ``b_i`` of the SSP tableau (the warm start of :func:`stage_projection`); with one projection
    per step, 0 for the predictor (it already carries ``- dt grad p_last``) and 1 after."""
    if time_scheme == ONE_PROJECTION:
        return (0.0, 1.0)
    return _TABLEAUX[time_scheme][1]


def _internal_momentum_rate(b1, b0, grid, dt, rho):
    """``rho d/dt sum_faces chi_k u_s,k h^d`` per body (and its moment), by a backward difference."""
    def mom(b):
        un = immersed.union(b, grid)
        inc = tuple(-c * s for c, s in zip(un.chi_face, un.us_face))  # -(momentum) as "increment"
        return immersed.penalty_forces(inc, 1.0, b, un, grid, rho)

    F1, M1 = mom(b1)
    F0, M0 = mom(b0)
    return (F1 - F0) / dt, (M1 - M0) / dt


# ------------------------------------------------------------------------------------------------
# chunks and time-step control
# ------------------------------------------------------------------------------------------------

@partial(jax.jit, static_argnames=("n_steps", "config", "bodies_fn"))
def run_chunk(state: FlowState, dt, grid: Grid, prm: FlowParams, n_steps: int,
              bodies: immersed.Bodies | None = None, config: StepConfig = StepConfig(),
              bodies_fn: Callable | None = None):
    """``n_steps`` steps of size ``dt`` as one ``lax.scan``; returns ``(state, StepInfo stacked)``.

    Bodies are either fixed (``bodies``) or given by a static function ``bodies_fn(t) -> Bodies``
    evaluated at the end of each step (prescribed motion; the internal-momentum term of the
    momentum-exchange force is then included).
    """
    def body(s, _):
        if bodies_fn is not None:
            b1, b0 = bodies_fn(s.t + dt), bodies_fn(s.t)
            return step(s, dt, grid, prm, b1, config, bodies_prev=b0)
        return step(s, dt, grid, prm, bodies, config)

    return jax.lax.scan(body, state, None, length=n_steps)


@jax.jit
def viscous_dt(grid: Grid, nu):
    """The explicit diffusion limit ``dt <= FOURIER h^2 / (d nu)`` (independent of the flow; an
    array where ``nu`` is one)."""
    return FOURIER * grid.h * grid.h / (grid.ndim * nu)


def _dt_limits(u, grid: Grid, prm: FlowParams):
    h = grid.h
    speed = sum(jnp.max(jnp.abs(u[a] - prm.frame_velocity[a])) for a in range(grid.ndim))
    for a in range(grid.ndim):  # boundary velocities also move fluid
        for side in (0, 1):
            if grid.kind(a, side) in ("inflow", "noslip"):
                speed = jnp.maximum(speed, jnp.sum(jnp.abs(grid.bc_value(a, side, 0.0) - prm.frame_velocity)))
    dt_adv = h / jnp.maximum(speed, 1e-30)
    return dt_adv, viscous_dt(grid, prm.nu)


def stable_dt(state: FlowState, grid: Grid, prm: FlowParams, cfl: float = 0.5, dt_max=None) -> float:
    """Largest ``dt`` with ``dt sum_a max|u_a - U_f,a| / h <= cfl`` and the viscous limit.

    Computed on the device from the current state (between chunks) and returned to the host.
    """
    _check_cfl(cfl)
    dt_adv, dt_visc = _dt_limits(state.u, grid, prm)
    dt = min(float(cfl * dt_adv), float(dt_visc))
    if dt_max is not None:
        dt = min(dt, float(dt_max))
    return dt


def _check_cfl(cfl):
    if not (np.isfinite(cfl) and 0 < cfl <= CFL_MAX):
        raise FluidError(f"CFL number {cfl} can never be met by a stable run: it must lie in "
                         f"(0, {CFL_MAX}] for the {'/'.join(SCHEMES)} schemes with RK2/RK3")


def _locate(u, grid: Grid, score=None):
    """(component, face index, position) of the largest entry of ``score`` (default: non-finite/|u|)."""
    u = [np.asarray(c) for c in u]
    score = score if score is not None else [np.where(np.isfinite(c), np.abs(c), np.inf) for c in u]
    a = int(np.argmax([s.max() for s in score]))
    idx = np.unravel_index(np.argmax(score[a]), u[a].shape)
    x = [grid.coords(b, staggered=(b == a))[idx[b]] for b in range(grid.ndim)]
    return (f"u_{'xyz'[a]} = {u[a][idx]:.3g} at face index {tuple(int(i) for i in idx)}, position "
            f"({', '.join(f'{v:.4g}' for v in x)})")


def _failure_report(good: FlowState, dt, grid: Grid, prm: FlowParams, config: StepConfig,
                    step_index: int, t, finite: bool) -> str:
    """Describe where step ``step_index`` (starting from the last good state ``good``) fails.

    The projection spreads a local blow-up over the whole box within one step, so the place is
    taken from the *predictor* of that step (before projection): the face whose velocity changes
    most, or is first non-finite.
    """
    R = momentum_rhs(good.u, grid, good.t, prm.nu, prm.frame_velocity, config.advection)
    change = [np.asarray(r) * float(dt) for r in R]
    score = [np.where(np.isfinite(c), np.abs(c), np.inf) for c in change]
    v = [np.asarray(c) + d for c, d in zip(good.u, change)]
    what = "became non-finite" if not finite else "blew up (|u| dt / h > 2: numerically unstable)"
    return f"velocity {what} at step {step_index} (t = {float(t):.6g}): predictor {_locate(v, grid, score)}"


def simulate(state: FlowState, grid: Grid, prm: FlowParams, t_end: float | None = None,
             n_steps: int | None = None, dt: float | None = None, cfl: float = 0.5,
             chunk: int = 100, bodies=None, bodies_fn=None, config: StepConfig = StepConfig(),
             dt_min: float = 0.0, callback: Callable | None = None, symmetry=(),
             history: list | None = None, t_start: float | None = None, on_chunk: Callable | None = None):
    """Host loop: run until ``t_end`` (or for ``n_steps``), choosing ``dt`` between chunks.

    To resume a run, ``history`` holds the per-chunk records of the chunks already run (they
    count towards ``n_steps`` and open the returned history) and ``t_start`` the host time of
    ``state`` (float64; ``state.t`` may be float32); the run then goes on as it would have
    without the interruption. ``on_chunk(state, history, t)`` is called after each chunk (after
    ``callback``) with the whole history so far and the host time: what a checkpoint needs.

    ``symmetry`` names slip faces that are mirror planes of the problem, which bodies may cross
    (``immersed.symmetry_faces``; e.g. a quarter of a sphere's domain, ``("y-", "z-")``).

    ``dt`` fixes the step (checked against the CFL and viscous limits); otherwise the step is the
    stable one at ``cfl`` recomputed before every chunk, and the first chunk is a single step: the
    first step can change the velocity by O(1) (a body penalised into a uniform stream turns it
    into the flow around the body, twice as fast at its flanks), and a whole chunk at the ``dt``
    of the starting field would run at twice the Courant number asked for (at the viscous limit
    that is unstable: the Re 40 cylinder at D/40 blew up after 45 steps).  Within two chunks of
    ``t_end`` the rest is one chunk, its ``dt`` the stable one shortened to end on ``t_end``
    (by less than one step in all).  After each chunk the velocity is checked:
    a non-finite value stops the run with a :class:`FluidError` naming the step and the place where
    it first appeared.  Returns ``(state, list of per-chunk StepInfo)``.
    """
    _check_cfl(cfl)
    nu = float(np.asarray(prm.nu))
    if not (np.isfinite(nu) and nu > 0):
        raise FluidError(f"kinematic viscosity must be positive and finite, got {nu}")
    if (t_end is None) == (n_steps is None):
        raise FluidError("give exactly one of t_end and n_steps")
    if not all(bool(jnp.all(jnp.isfinite(c))) for c in state.u):
        raise FluidError(f"initial velocity is non-finite: {_locate(state.u, grid)}")
    if bodies is not None:
        immersed.validate_bodies(grid, bodies, symmetry=symmetry)
    if bodies_fn is not None:
        immersed.validate_bodies(grid, bodies_fn(state.t), symmetry=symmetry)
    if dt is not None:
        dt_adv, dt_visc = (float(x) for x in _dt_limits(state.u, grid, prm))
        if not dt > 0:
            raise FluidError(f"time step must be positive, got {dt}")
        if dt > dt_visc * 1.0000001:
            raise FluidError(f"dt = {dt:.4g} exceeds the viscous stability limit {dt_visc:.4g}")
        if dt > CFL_MAX * dt_adv:
            raise FluidError(f"dt = {dt:.4g} gives CFL {dt / dt_adv:.3g} > {CFL_MAX} at the start; "
                             "this CFL can never be met")
    history = list(history or [])
    done = sum(len(i.t) for i in history)
    t = float(state.t) if t_start is None else float(t_start)
    while True:
        if t_end is not None:
            remaining = t_end - t
            if remaining <= 1e-6 * max(1.0, abs(t_end)):
                break
        elif done >= n_steps:
            break
        h_dt = dt if dt is not None else stable_dt(state, grid, prm, cfl)
        cap = 1 if dt is None and done == 0 else chunk  # then dt is chosen again after the start
        if not (np.isfinite(h_dt) and h_dt > dt_min):
            raise FluidError(f"stable time step {h_dt:.3g} at t = {t:.6g} is below dt_min = {dt_min:.3g}: "
                             f"the CFL {cfl} cannot be met (the velocity has grown too large)")
        if t_end is not None:
            # a last step shorter than ~dt/100 would amplify round-off (p = phi / dt); absorb it
            need = max(1, int(math.ceil(remaining / h_dt - 1e-2)))
            # within two chunks of the end, one last chunk of all the steps left: dt then shrinks
            # by less than 1/need instead of up to 1/2 in a short last chunk (a penalised body's
            # surface pressure jumps after a sudden change of dt and relaxes over a few steps,
            # which would bias the statistics of the run's last steps)
            n = need if (need <= cap or (cap > 1 and need <= 2 * cap)) else cap
            if n == need:
                h_dt = remaining / n
        else:
            n = min(cap, n_steps - done)
        new, info = run_chunk(state, h_dt, grid, prm, n, bodies, config, bodies_fn)
        umax = np.asarray(info.umax)
        courant = umax * h_dt / grid.h
        broken = ~np.isfinite(umax) | (courant > 2.0 * CFL_MAX)
        if broken.any():
            k = int(np.argmax(broken))
            # rerun up to the last good step, then locate the failure in the next predictor
            good = run_chunk(state, h_dt, grid, prm, k, bodies, config, bodies_fn)[0] if k else state
            raise FluidError(_failure_report(good, h_dt, grid, prm, config, done + k + 1,
                                             t + (k + 1) * h_dt, bool(np.isfinite(umax[k]))))
        state = new
        history.append(info)
        done += n
        t = t + n * h_dt  # host time in float64 (state.t may be float32)
        if callback is not None:
            callback(state, info)
        if on_chunk is not None:
            on_chunk(state, history, t)
    return state, history
