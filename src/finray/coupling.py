"""The coupled step: tree kinematics -> masks -> fluid -> momentum projection -> tree.

Brinkman penalisation with a generalised momentum projection (Gazzola et al. 2011,
extended to the free degrees of freedom of the tree; ``methods.md`` 2.2 and
``docs/coupling.md``). One fluid of density ``rho`` fills the domain, bodies
included; each step:

1. the tree moves with its current velocities: base pose and free hinge angles
   advance by ``dt`` (symplectic Euler), prescribed hinges and base DoFs take their
   laws at ``t + dt``;
2. masks ``chi_k`` at the new configuration (``finray.bodies.raster``);
3. in every Runge-Kutta stage of the fluid step, after convection and diffusion:
   the mask momenta ``h_k = sum W phi^T (u* - u_def)`` and grid inertias
   ``I^W_k = sum W phi^T phi`` with the *same* weights ``W = rho h^d chi_face``
   (pitfall 1) are projected onto the admissible tree velocities
   (:func:`finray.mbd.momentum_projection`, the impulse form of the hybrid
   recursion); the solid velocity is rebuilt from the projected velocities and
   imposed by penalisation; the pressure projection enforces
   ``div u = chi div u_s``;
4. the projected velocities become the tree's new velocities; the actuator
   torques are the constraint impulses of the prescribed hinges over ``dt``.

No hydrodynamic force is integrated explicitly, so there is no added-mass
instability at density ratio 1: body and fluid share one momentum field.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.bodies.raster import body_masks, divergence_target, owner_velocity, union_of
from finray.fluid import flow, immersed
from finray.fluid.grid import Grid
from finray.fluid.poisson import pressure_projection
from finray.mbd import spatial
from finray.mbd.kinematics import forward_kinematics, world_twists
from finray.errors import ModelError
from finray.mbd.model import Model
from finray.mbd.projection import momentum_projection
from finray.mbd.state import State, impose_prescribed

__all__ = ["CoupledState", "CoupledInfo", "advance_configuration", "grid_momenta", "coupled_step",
           "run_coupled", "density_ratios", "validate_swimmer", "simulate_coupled"]


class CoupledState(NamedTuple):
    mbd: State
    fluid: flow.FlowState


class CoupledInfo(NamedTuple):
    state: Any  # the tree's State after the step
    torque: Any  # (N,) hinge torques (actuator torque of prescribed hinges)
    base_force: Any  # (n,) generalised force the base constraints exert (towing force), world axes
    forces: Any  # immersed.Forces on the shaped bodies (surface-stress integral)
    max_div: Any
    umax: Any


def advance_configuration(model: Model, s: State, dt) -> State:
    """Move the tree by ``dt`` with its current velocities (step 1)."""
    nu = s.velocity
    if model.dim == 2:
        ori = s.orientation + dt * nu[0]
        pos = s.position + dt * nu[1:]
    else:
        w = nu[:3]
        ang = jnp.linalg.norm(w) * dt
        axis = w / jnp.maximum(jnp.linalg.norm(w), 1e-300)
        dq = jnp.concatenate([jnp.array([jnp.cos(ang / 2)]), jnp.sin(ang / 2) * axis])
        ori = spatial.quat_multiply(dq, s.orientation)
        ori = ori / jnp.linalg.norm(ori)
        pos = s.position + dt * nu[3:]
    q = s.q + dt * s.qd
    new = State(s.t + dt, pos, ori, nu, q, s.qd)
    return impose_prescribed(model, new)[0]


def grid_momenta(model: Model, shaped: Sequence[int], grid: Grid, u, un: immersed.Union, deformation,
                 poses, rho):
    """Grid inertia ``I^W`` (N, n, n) and mask momentum ``h`` (N, n), body axes about each origin.

    Faces are given to their owning body; the weight of a face is ``rho h^d chi_face`` (the
    solid fraction the penalisation uses for ``lam = inf``).
    """
    d, N, nv = grid.ndim, model.n_bodies, model.nv
    nb = len(shaped)
    hd = grid.h ** d
    IW = jnp.zeros((nb, nv, nv))
    H = jnp.zeros((nb, nv))
    P = jnp.stack([poses[j][:d, d] for j in shaped])  # (nb, d)
    for a in range(d):
        x = grid.face_centers(a)
        own = un.owner_face[a].reshape(-1)
        W = (rho * hd * un.chi_face[a]).reshape(-1).astype(float)
        W = jnp.where(un.chi_face[a].reshape(-1) > 0, W, 0.0)
        r = [x[b].reshape(-1).astype(float) - P[own, b] for b in range(d)]
        ones, zeros = jnp.ones_like(r[0]), jnp.zeros_like(r[0])
        if d == 2:
            ang = [-r[1] if a == 0 else r[0]]
            lin = [ones if b == a else zeros for b in range(2)]
        else:  # u_a = v_a + (r x e_a) . omega
            e = np.eye(3)[a]
            ang = [r[1] * e[2] - r[2] * e[1], r[2] * e[0] - r[0] * e[2], r[0] * e[1] - r[1] * e[0]]
            ang = [jnp.asarray(c) + zeros for c in ang]
            lin = [ones if b == a else zeros for b in range(3)]
        phi = jnp.stack(ang + lin, axis=-1)  # (F, n)
        rel = u[a].reshape(-1).astype(float) - deformation[a].reshape(-1).astype(float)
        IW = IW + jax.ops.segment_sum(W[:, None, None] * phi[:, :, None] * phi[:, None, :], own, nb)
        H = H + jax.ops.segment_sum((W * rel)[:, None] * phi, own, nb)
    # to body axes: I_b = G^T I_w G, h_b = G^T h_w with G = blockdiag(R, R)
    out_I = jnp.zeros((N, nv, nv))
    out_h = jnp.zeros((N, nv))
    for k, j in enumerate(shaped):
        G = spatial.world_axes_transform(poses[j][:d, :d])
        out_I = out_I.at[j].set(G.T @ IW[k] @ G)
        out_h = out_h.at[j].set(G.T @ H[k])
    return out_I, out_h


def density_ratios(model: Model):
    """``rho_body / rho_fluid`` per body from the model's masses and volumes.

    ``None`` (neutral buoyancy, no correction) when the model has no fluid density; bodies
    without volume (virtual bodies the fluid does not see) get 1.
    """
    rho = float(model.fluid_density)
    if rho <= 0:
        return None
    vol = np.asarray(model.volume, dtype=float)
    m = np.asarray(model.mass, dtype=float)
    r = np.where(vol > 0, m / np.where(vol > 0, rho * vol, 1.0), 1.0)
    if np.any(r <= 0) and np.any(vol > 0):
        bad = [model.names[j] for j in range(model.n_bodies) if vol[j] > 0 and r[j] <= 0]
        raise ModelError(f"density ratio must be positive; bodies {bad} have zero mass")
    return None if np.allclose(r, 1.0) else jnp.asarray(r)


def coupled_step(cs: CoupledState, dt, model: Model, shapes: Sequence, grid: Grid,
                 prm: flow.FlowParams, config: flow.StepConfig = flow.StepConfig(),
                 density_ratio=None):
    """One coupled step of size ``dt``; returns ``(CoupledState, CoupledInfo)``.

    ``density_ratio`` (N,) overrides the ratios from the model (:func:`density_ratios`).
    """
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    nb = len(shaped)
    a_s, b_s, c_s = flow._TABLEAUX[config.time_scheme]
    dtf = jnp.asarray(dt, grid.dtype)
    mbd = advance_configuration(model, cs.mbd, dt)
    kin = forward_kinematics(model, mbd)
    chi = body_masks(grid, shapes, kin.poses, mbd.t)
    un = union_of(grid, chi)
    centers = jnp.stack([kin.poses[j][: model.dim, model.dim] for j in shaped]).astype(grid.dtype)
    _, deformation = owner_velocity(grid, shapes, un, kin.poses, world_twists(model, kin), mbd.t)
    u0 = cs.fluid.u
    v = u0
    t0 = cs.fluid.t
    t_prev = t0
    phis, divs = [], []
    stage_torque, stage_force = [], []
    proj = None
    nu0 = nu_prev = mbd.velocity
    qd0 = qd_prev = mbd.qd
    for i in range(len(a_s)):
        R = flow.momentum_rhs(v, grid, t_prev, prm.nu, prm.frame_velocity, config.advection)
        v = tuple(a_s[i] * x0 + b_s[i] * (x + dtf * r) for x0, x, r in zip(u0, v, R))
        t_i = t0 + c_s[i] * dtf
        v = flow.set_boundary_faces(v, grid, t_i)
        IW, h = grid_momenta(model, shaped, grid, v, un, deformation, kin.poses, prm.rho)
        # the body velocity this stage's mask momentum refers to: the same Runge-Kutta
        # combination of the step-start and previous-stage velocities (density correction);
        # external impulses (springs, gravity, torque laws) enter each stage like a body
        # force in the stage's right-hand side: scaled by b_i, so one step adds dt of each
        ref = mbd._replace(velocity=a_s[i] * nu0 + b_s[i] * nu_prev, qd=a_s[i] * qd0 + b_s[i] * qd_prev)
        proj = momentum_projection(model, ref, IW, h, b_s[i] * dt, density_ratio=density_ratio)
        nu_prev, qd_prev = proj.velocity, proj.qd
        stage_torque.append(proj.torque)
        stage_force.append(proj.base_force)
        twists_new = jax.vmap(lambda T, vb: spatial.world_axes_transform(T[:model.dim, :model.dim]) @ vb)(
            kin.poses, proj.twists)
        us, _ = owner_velocity(grid, shapes, un, kin.poses, twists_new, mbd.t)
        un = un._replace(us_face=us)
        target = divergence_target(grid, un, nb)
        v, _ = immersed.penalize(v, un, dtf, config.lam)
        v, phi = pressure_projection(v, grid, target, config.refine)
        dv = flow.divergence(v, grid)
        divs.append(jnp.max(jnp.abs(dv - target)))
        phis.append(phi)
        t_prev = t_i
    n = len(a_s)
    w = [float(np.prod(b_s[i + 1:])) for i in range(n)]
    p = sum(wi * ph for wi, ph in zip(w, phis)) / dtf
    # stage impulses enter u^{n+1} with weight w_i; stage i's impulse is force_i * b_i dt
    torque = sum(w[i] * b_s[i] * stage_torque[i] for i in range(n))
    base_force = sum(w[i] * b_s[i] * stage_force[i] for i in range(n))
    bodies = immersed.Bodies(chi, (), centers)
    Fp, Fv, Mp, Mv = immersed.surface_forces(v, p, bodies, un, grid, prm.nu, prm.rho, config.lift)
    zero = jnp.zeros_like(Fp)
    forces = immersed.Forces(Fp, Fv, zero, Mp, Mv, jnp.zeros_like(Mp))
    new_mbd = mbd._replace(velocity=proj.velocity, qd=proj.qd)
    fluid = flow.FlowState(v, p, t0 + dtf)
    info = CoupledInfo(new_mbd, torque, base_force, forces, jnp.max(jnp.stack(divs)), flow._max_abs(v))
    return CoupledState(new_mbd, fluid), info


def run_coupled(cs: CoupledState, dt, model: Model, shapes: tuple, grid: Grid, prm: flow.FlowParams,
                n_steps: int, config: flow.StepConfig = flow.StepConfig(), density_ratio=None):
    """``n_steps`` coupled steps as one jit-compiled ``lax.scan`` chunk."""
    if density_ratio is None:
        density_ratio = density_ratios(model)
    return _run_chunk(cs, dt, model, shapes, grid, prm, n_steps, config, density_ratio)


@partial(jax.jit, static_argnames=("n_steps", "config"))
def _run_chunk(cs, dt, model, shapes, grid, prm, n_steps, config, density_ratio):
    def body(s, _):
        return coupled_step(s, dt, model, shapes, grid, prm, config, density_ratio)

    return jax.lax.scan(body, cs, None, length=n_steps)


# --------------------------------------------------------------------------- driver


def _min_thickness(shape) -> float | None:
    """The smallest thickness of a shape, where it is known in closed form."""
    from finray.bodies import geometry as geo
    from finray.bodies.deform import FinRays

    if isinstance(shape, FinRays):
        return float(shape.thickness)
    if isinstance(shape, geo.Ellipse):
        return float(min(shape.length, shape.width))
    if isinstance(shape, geo.Ellipsoid):
        return 2 * float(min(shape.a, shape.b, shape.c))
    if isinstance(shape, geo.Box):
        return float(np.min(np.asarray(shape.size)))
    if isinstance(shape, geo.Circle):
        return 2 * float(shape.radius)
    if isinstance(shape, geo.TaperedCapsule):
        return 2 * float(min(shape.r0, shape.r1))
    if isinstance(shape, geo.Extruded):
        return float(shape.thickness)
    return None


def validate_swimmer(model: Model, shapes: Sequence, grid: Grid, state: State, min_cells: float = 2.0):
    """Host-side checks before a coupled run; raises :class:`ModelError` naming what is wrong."""
    from finray.fluid.immersed import validate_bodies

    if len(shapes) != model.n_bodies:
        raise ModelError(f"got {len(shapes)} shapes for {model.n_bodies} bodies {list(model.names)}")
    if all(s is None for s in shapes):
        raise ModelError("no body has a shape: the fluid would not see the swimmer")
    if grid.ndim != model.dim:
        raise ModelError(f"the model is {model.dim}D but the grid is {grid.ndim}D")
    for j, s in enumerate(shapes):
        if s is None:
            continue
        th = _min_thickness(s)
        if th is not None and th < min_cells * grid.h:
            raise ModelError(
                f"body {model.names[j]!r} is {th / grid.h:.2f} cells thick (thickness {th:g}, h = {grid.h:g}); "
                f"the grid can represent at least {min_cells:g} cells: refine the grid or thicken the body")
    density_ratios(model)
    kin = forward_kinematics(model, impose_prescribed(model, state)[0])
    chi = body_masks(grid, shapes, kin.poses, state.t)
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    d = grid.ndim
    vel = tuple(jnp.zeros((len(shaped),) + grid.face_shape(a), grid.dtype) for a in range(d))
    validate_bodies(grid, immersed.Bodies(chi, vel, jnp.zeros((len(shaped), d), grid.dtype)))
    solid = np.asarray(chi) >= 0.5
    for a_, ja in enumerate(shaped):
        for b_, jb in enumerate(shaped[a_ + 1:], start=a_ + 1):
            if model.parent[ja] == jb or model.parent[jb] == ja:
                continue  # neighbours overlap at their joint by design
            n = int(np.count_nonzero(solid[a_] & solid[b_]))
            if n:
                raise ModelError(f"bodies {model.names[ja]!r} and {model.names[jb]!r} overlap in {n} cells at the start")


def simulate_coupled(model: Model, shapes: Sequence, grid: Grid, prm: flow.FlowParams, state: State,
                     dt: float, n_steps: int, chunk: int = 100, config: flow.StepConfig = flow.StepConfig(),
                     fluid: flow.FlowState | None = None, callback=None):
    """Host loop: validate, run chunks of ``lax.scan`` steps, stop on the first non-finite step.

    ``callback(cs, info)`` runs after each chunk (outputs, progress). Returns
    ``(CoupledState, list of per-chunk CoupledInfo)``.
    """
    shapes = tuple(shapes)
    validate_swimmer(model, shapes, grid, state)
    if not (np.isfinite(dt) and dt > 0):
        raise ModelError(f"time step must be positive, got {dt}")
    dt_adv, dt_visc = (float(x) for x in flow._dt_limits(
        (fluid or flow.initial_state(grid)).u, grid, prm))
    if dt > dt_visc * 1.0000001:
        raise ModelError(f"dt = {dt:.4g} exceeds the viscous stability limit {dt_visc:.4g}")
    ratios = density_ratios(model)
    cs = CoupledState(state, fluid if fluid is not None else flow.initial_state(grid))
    history, done = [], 0
    while done < n_steps:
        n = min(chunk, n_steps - done)
        new, info = run_coupled(cs, dt, model, shapes, grid, prm, n, config, ratios)
        umax = np.asarray(info.umax)
        courant = umax * dt / grid.h
        broken = ~np.isfinite(umax) | (courant > 2.0 * flow.CFL_MAX) | ~np.isfinite(np.asarray(info.torque)).all(1)
        if broken.any():
            k = int(np.argmax(broken))
            good = run_coupled(cs, dt, model, shapes, grid, prm, k, config, ratios)[0] if k else cs
            where = flow._locate(good.fluid.u, grid)
            what = "became non-finite" if not np.isfinite(umax[k]) else f"blew up (CFL {courant[k]:.2f})"
            raise ModelError(f"the coupled run {what} at step {done + k + 1} (t = {float(good.mbd.t) + dt:.6g}); "
                             f"largest velocity before it: {where}")
        cs = new
        history.append(info)
        done += n
        if callback is not None:
            callback(cs, info)
    return cs, history
