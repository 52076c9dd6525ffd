"""The coupled step: tree kinematics -> masks -> fluid -> momentum projection -> tree.

Brinkman penalisation with a generalised momentum projection (Gazzola et al. 2011,
extended to the free degrees of freedom of the tree; ``methods.md`` 2.2 and
``docs/coupling.md``). One fluid of density ``rho`` fills the domain, bodies
included; each step:

1. the tree moves with its current velocities: base pose and free hinge angles
   advance by ``dt`` (symplectic Euler), prescribed hinges and base DoFs take their
   laws at ``t + dt``;
2. masks ``chi_k`` at the new configuration, each in a window of static size around
   its body (``finray.bodies.window``, ``finray.bodies.raster``), at the body's pose
   relative to the grid: the lab pose minus the frame displacement ``X_f`` when the grid
   follows the swimmer (``methods.md`` 4.4);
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

from finray.bodies import window as win
from finray.bodies.raster import (body_masks, divergence_target, owner_velocity, union_of, window_arms,
                                  window_divergence_residual, window_faces, window_masks, window_owned_velocity,
                                  window_penalize, window_solid_velocity, window_surface_forces, window_union)
from finray.fluid import flow, immersed
from finray.fluid.grid import Grid
from finray.fluid.poisson import pressure_projection
from finray.mbd import spatial
from finray.mbd.kinematics import centres_of_mass, forward_kinematics
from finray.errors import ModelError
from finray.mbd.model import Model
from finray.mbd.projection import momentum_projection
from finray.mbd.state import State, impose_prescribed

__all__ = ["CoupledState", "CoupledInfo", "advance_configuration", "face_weights", "grid_inertia", "grid_momentum",
           "coupled_step", "run_coupled", "density_ratios", "validate_swimmer", "check_coupled_run", "simulate_coupled",
           "fill_masks", "moves_freely", "initial_fluid", "check_mirror_symmetry", "mirror_signs", "mirror_vectors",
           "mirror_matrices"]


class _CoupledFields(NamedTuple):
    mbd: State
    fluid: flow.FlowState
    frame: Any


class CoupledState(_CoupledFields):
    """The tree (lab frame), the fluid (lab-frame velocities on the grid) and the frame
    displacement ``frame = X_f(t) = int_0^t U_f dt`` (d,) of the grid, which translates with
    the frame velocity ``U_f`` of :class:`finray.fluid.flow.FlowParams` (``methods.md`` 4.4).

    ``CoupledState(mbd, fluid)`` starts with ``X_f = 0`` (a fixed grid).
    """

    __slots__ = ()

    def __new__(cls, mbd, fluid, frame=None):
        if frame is None and hasattr(getattr(mbd, "position", None), "shape"):
            frame = jnp.zeros(jnp.shape(mbd.position), dtype=float)
        return super().__new__(cls, mbd, fluid, frame)


class CoupledInfo(NamedTuple):
    state: Any  # the tree's State after the step
    torque: Any  # (N,) hinge torques (actuator torque of prescribed hinges)
    base_force: Any  # (n,) generalised force the base constraints exert (towing force), world axes
    forces: Any  # immersed.Forces on the shaped bodies (surface-stress integral)
    max_div: Any
    umax: Any
    frame: Any  # (d,) frame displacement X_f after the step (grid position = lab position - X_f)
    window_edge: Any  # (nb,) largest mask on each body's window edge (0: the body fits in its window)
    band_excess: Any  # (nb,) interface cells beyond each body's static band size (0: forces complete)
    momentum: Any = None  # (nb, d) linear momentum of each body's mask after the step (rigid + deformation), world
    constraint_force: Any = None  # (nb, d) non-fluid force the projection applied to each body (hinges, base), world
    deformation_power: Any = None  # (nb, 2) pressure and viscous power of the fluid on each body's deformation
    #                                velocity (surface stress; None when no body deforms)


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


def _ang_terms(a: int, d: int):
    """The angular part of ``phi`` for velocity component ``a``: ``u_a = v_a + omega . (r x e_a)``.

    One entry per angular component, ``(sign, b)`` for ``sign * r_b`` or ``None`` for 0.
    """
    if d == 2:
        return [(-1.0, 1)] if a == 0 else [(1.0, 0)]
    out = []
    for i in range(3):
        if i == a:
            out.append(None)
            continue
        b = 3 - i - a
        out.append((1.0 if (i, b, a) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0, b))
    return out


def face_weights(grid: Grid, plan, bw, rho):
    """Per face component ``a``: the weights ``W = rho h^d chi_face`` (nb, *window) on the faces
    each body owns and the arms ``x - p`` from its origin (one array per axis), in the grid's
    precision: on a float32 grid the window products are float32, as the fluid velocity they
    weigh, at half the memory traffic of float64 products (the window sums of
    :func:`grid_inertia` and :func:`window_momentum` are float64 sums over marginals taken in
    the grid's precision, :func:`_marginal`)."""
    dt_ = grid.dtype
    scale = (jnp.asarray(rho, float) * grid.h ** grid.ndim).astype(dt_)
    # one loop over the components, so that the weights are materialised once: inline, XLA's
    # CPU backend fuses the ownership and face-mask work into each window sum that reads them
    W = jax.lax.map(lambda oc: jnp.where(oc[0], scale * oc[1].astype(dt_), jnp.zeros((), dt_)),
                    (jnp.stack(bw.own_face), jnp.stack(bw.chi_face)))
    return tuple((W[a], window_arms(grid, plan, bw, a, dtype=dt_)) for a in range(grid.ndim))


def mirror_signs(d: int, axis: int) -> np.ndarray:
    """Diagonal of the mirror ``S`` about the plane normal to ``axis`` acting on a spatial vector
    ``[omega; v]`` (twist) or ``[M; F]`` (wrench, momentum) in world axes: ``v -> R v`` with
    ``R = I - 2 e_a e_a^T``, and the angular part, a pseudovector, ``omega -> det(R) R omega``
    (in 2D the scalar ``omega -> -omega``)."""
    lin = [-1.0 if b == axis else 1.0 for b in range(d)]
    ang = [-1.0] if d == 2 else [1.0 if b == axis else -1.0 for b in range(3)]
    return np.array(ang + lin)


def mirror_vectors(x, mirror, d: int):
    """Complete window sums (..., n) of spatial vectors in world axes, taken about points on the
    symmetry planes ``mirror`` (``(axis, side)`` pairs) over the half of each body on the grid's
    side, with their mirror images: ``x + S x`` per plane (:func:`mirror_signs`). The components
    the mirror reverses cancel; the others double."""
    for a, _ in mirror:
        x = x + x * jnp.asarray(mirror_signs(d, a), x.dtype)
    return x


def mirror_matrices(M, mirror, d: int):
    """:func:`mirror_vectors` for (..., n, n) grid inertias: ``M + S M S`` per plane."""
    for a, _ in mirror:
        S = jnp.asarray(mirror_signs(d, a), M.dtype)
        M = M + S[:, None] * M * S[None, :]
    return M


def _mirror_wrench(M, F, mirror, d: int):
    """:func:`mirror_vectors` of the wrenches ``[M; F]`` of moments ``M`` ((nb,) in 2D, (nb, 3) in
    3D) and forces ``F`` (nb, d); returns ``(M, F)`` in the same shapes."""
    nb = F.shape[0]
    W = mirror_vectors(jnp.concatenate([M.reshape(nb, -1), F], axis=-1), mirror, d)
    return W[:, :-d].reshape(M.shape), W[:, -d:]


def _to_body_axes(model: Model, shaped, poses, mats=None, vecs=None):
    """Rotate (nb, n, n) grid inertias or (nb, n) momenta to body axes: ``G^T I G``, ``G^T h``,
    ``G = blockdiag(R, R)``; rows of the unshaped bodies are 0."""
    d, N, nv = model.dim, model.n_bodies, model.nv
    G = jax.vmap(lambda T: spatial.world_axes_transform(T[:d, :d]))(poses[np.asarray(shaped)])
    idx = np.asarray(shaped)
    if mats is not None:
        return jnp.zeros((N, nv, nv)).at[idx].set(jnp.einsum("kji,kjl,klm->kim", G, mats, G))
    return jnp.zeros((N, nv)).at[idx].set(jnp.einsum("kji,kj->ki", G, vecs))


def _marginal(x, a: int):
    """Sum of window array ``x`` (nb, *window) over window axis ``a``, as float64. The arms
    ``r_b`` vary along their own axis only, and the terms of face component ``a`` use the arms
    of the other axes only, so each weighted sum over the window is a sum over this marginal
    (one pass over the window instead of one per term). The pass accumulates in the precision
    of ``x`` (one window width of terms: on a float32 grid a relative error of order 1e-7, that
    of the float32 products themselves, at 40% of the cost of a float64 pass); the sums over
    the marginal are float64."""
    return jnp.sum(x, axis=a + 1, keepdims=True).astype(float)


def _arm_moments(M, r, a: int, d: int):
    """``{(): sum M, (b,): sum M r_b, (b, c): sum M r_b r_c}`` over axes ``b, c != a`` of a
    marginal ``M`` (:func:`_marginal`), ``r`` the arms (float64)."""
    axes = tuple(range(1, d + 1))
    others = [b for b in range(d) if b != a]
    out = {(): jnp.sum(M, axis=axes)}
    for b in others:
        Mb = M * r[b]
        out[(b,)] = jnp.sum(Mb, axis=axes)
        for c in others:
            if c >= b:
                out[(b, c)] = jnp.sum(Mb * r[c], axis=axes)
    return out


def grid_inertia(model: Model, shaped: Sequence[int], grid: Grid, weights, poses, mirror=()):
    """Grid inertia ``I^W_k = sum W phi^T phi`` (N, n, n), body axes about each body origin.

    Summed over the faces body ``k`` owns in its window, with the penalisation's weights
    ``W = rho h^d chi_face`` (:func:`face_weights`; ``methods.md`` 2.2 pitfall 1: the same weights
    as :func:`grid_momentum`); ``phi_a = [r x e_a; e_a]`` (3D) or ``[-r_y | r_x; e_a]`` (2D), ``r``
    from the body origin. The sums are taken over the marginal of ``W`` along axis ``a``
    (:func:`_marginal`), in float64. ``mirror``: symmetry planes that cut the bodies (the window
    plan's ``mirror``), whose images complete the sums (:func:`mirror_matrices`).
    """
    d, nv = grid.ndim, model.nv
    na = nv - d
    I = [[0.0] * nv for _ in range(nv)]
    for a in range(d):
        W, r = weights[a]
        mom = _arm_moments(_marginal(W, a), [x.astype(float) for x in r], a, d)
        ang = _ang_terms(a, d)
        la = na + a
        I[la][la] = I[la][la] + mom[()]
        for i, ti in enumerate(ang):
            if ti is None:
                continue
            s1 = ti[0] * mom[(ti[1],)]
            I[i][la] = I[i][la] + s1
            I[la][i] = I[la][i] + s1
            for j, tj in enumerate(ang):
                if tj is not None and j >= i:
                    s2 = ti[0] * tj[0] * mom[tuple(sorted((ti[1], tj[1])))]
                    I[i][j] = I[i][j] + s2
                    if j != i:
                        I[j][i] = I[j][i] + s2
    nb = len(shaped)
    mats = jnp.stack([jnp.stack([jnp.broadcast_to(jnp.asarray(x, float), (nb,)) for x in row], -1) for row in I], -2)
    return _to_body_axes(model, shaped, poses, mats=mirror_matrices(mats, mirror, d))


def grid_momentum(model: Model, shaped: Sequence[int], grid: Grid, plan, bw, weights, u, poses):
    """Mask momentum ``h_k = sum W phi^T (u - u_def)`` (N, n), body axes about each body origin.

    ``u`` a full-grid face velocity tuple (lab frame); sums over the faces each body owns in
    its window, with the weights of :func:`grid_inertia`.
    """
    return window_momentum(model, shaped, weights, _relative(bw, window_faces(grid, plan, bw, u)), poses,
                           plan.mirror)


def _relative(bw, u_windows):
    """Window face velocities relative to the deformation velocity (``u - u_def``)."""
    if bw.deformation is None:
        return u_windows
    return tuple(x - dfm for x, dfm in zip(u_windows, bw.deformation))


def window_momentum(model: Model, shaped: Sequence[int], weights, rel, poses, mirror=()):
    """``sum W phi^T rel`` (N, n), body axes about each body origin, of per-body window
    face fields ``rel[a]`` (each body's window, the weights of :func:`grid_inertia`; ``mirror``
    as there)."""
    d, nv = model.dim, model.nv
    na = nv - d
    axes = tuple(range(1, d + 1))
    H = [0.0] * nv
    for a in range(d):
        W, r = weights[a]
        M = _marginal(W * rel[a], a)  # the arms of the terms vary across axis a only
        H[na + a] = H[na + a] + jnp.sum(M, axis=axes)
        for i, ti in enumerate(_ang_terms(a, d)):
            if ti is not None:
                H[i] = H[i] + ti[0] * jnp.sum(M * r[ti[1]].astype(float), axis=axes)
    nb = len(shaped)
    vecs = jnp.stack([jnp.broadcast_to(jnp.asarray(x, float), (nb,)) for x in H], -1)
    return _to_body_axes(model, shaped, poses, vecs=mirror_vectors(vecs, mirror, d))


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


def grid_poses(model: Model, poses, frame):
    """Body poses in grid coordinates: the lab poses translated by ``-X_f`` (methods.md 4.4)."""
    d = model.dim
    return poses.at[:, :d, d].add(-jnp.asarray(frame, poses.dtype))


# Host-side checks and the start of a run evaluate the tree and the masks once. Run op by op,
# each of their hundreds of small operations is compiled and dispatched on its own (about 30 s of
# a 3D case's start on 2 CPU cores); each is one compiled program here.

@jax.jit
def _start_poses(model: Model, state: State, frame=None):
    """World poses (or grid poses, ``frame`` given) of the bodies with the prescribed motions
    imposed at ``state.t``."""
    poses = forward_kinematics(model, impose_prescribed(model, state)[0]).poses
    return poses if frame is None else grid_poses(model, poses, frame)


@partial(jax.jit, static_argnames=("plan", "shift"))
def _start_window_edge(grid: Grid, plan, shapes, poses, t, shift: float = 0.0):
    return window_masks(grid, plan, shapes, poses, t, shift=shift).edge


@jax.jit
def _shape_sdf(shape, q, t):
    from finray.bodies.raster import _sdf

    return _sdf(shape, q, t)


def coupled_step(cs: CoupledState, dt, model: Model, shapes: Sequence, grid: Grid,
                 prm: flow.FlowParams, config: flow.StepConfig = flow.StepConfig(),
                 density_ratio=None, windows: win.WindowPlan | None = None):
    """One coupled step of size ``dt``; returns ``(CoupledState, CoupledInfo)``.

    ``density_ratio`` (N,) overrides the ratios from the model (:func:`density_ratios`).
    ``windows`` is the static window plan (:func:`finray.bodies.window.plan_windows`); it is
    made from ``shapes`` when not given (then the shapes must be concrete, not traced).
    The grid moves by ``dt U_f`` (``prm.frame_velocity``): ``X_f(t + dt) = X_f(t) + dt U_f``,
    and the bodies are rasterised at their lab poses minus ``X_f(t + dt)``.
    """
    shapes = tuple(shapes)
    plan = windows if windows is not None else win.plan_windows(grid, shapes, lift=config.lift,
                                                                names=model.names)
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    d = grid.ndim
    if config.time_scheme not in flow._TABLEAUX:
        raise ModelError(f"time scheme {config.time_scheme!r} is for fluid-only runs: the coupled step "
                         f"projects every stage ({', '.join(flow._TABLEAUX)})")
    if config.prescribed_only:
        # the momentum projection weighs each face by its mask (alpha = chi), and the velocity the
        # projection leaves inside a free body is how the pressure moves it
        raise ModelError(f"{' and '.join(config.prescribed_only)} apply to bodies with prescribed motion "
                         "(the fluid step) only, not to a coupled run")
    a_s, b_s = flow._TABLEAUX[config.time_scheme][:2]
    dtf = jnp.asarray(dt, grid.dtype)
    mbd = advance_configuration(model, cs.mbd, dt)
    frame0 = jnp.zeros((d,)) if cs.frame is None else jnp.asarray(cs.frame)
    frame = frame0 + dt * jnp.asarray(prm.frame_velocity, frame0.dtype)
    kin = forward_kinematics(model, mbd)
    poses = grid_poses(model, kin.poses, frame)
    bw = window_masks(grid, plan, shapes, poses, mbd.t, shift=config.mask_shift)
    un, bw = window_union(grid, plan, bw)
    weights = face_weights(grid, plan, bw, prm.rho)
    mirror = plan.mirror
    IW = grid_inertia(model, shaped, grid, weights, poses, mirror)
    stage_torque, stage_force, stage_impulse = [], [], []
    proj = None
    nu0 = nu_prev = mbd.velocity
    qd0 = qd_prev = mbd.qd
    idx = np.asarray(shaped)

    def constrain(i, v, t_i):
        # the momentum projection of the bodies in stage i (methods.md 2), then the penalisation
        # towards the projected body velocities and the divergence target of their masks
        nonlocal proj, nu_prev, qd_prev, un
        vw = window_faces(grid, plan, bw, v)  # read once: the mask momentum and the penalisation
        h = window_momentum(model, shaped, weights, _relative(bw, vw), poses, mirror)
        # the body velocity this stage's mask momentum refers to: the same Runge-Kutta
        # combination of the step-start and previous-stage velocities (density correction);
        # external impulses (springs, gravity, torque laws) enter each stage like a body
        # force in the stage's right-hand side: scaled by b_i, so one step adds dt of each
        ref = mbd._replace(velocity=a_s[i] * nu0 + b_s[i] * nu_prev, qd=a_s[i] * qd0 + b_s[i] * qd_prev)
        proj = momentum_projection(model, ref, IW, h, b_s[i] * dt, density_ratio=density_ratio)
        nu_prev, qd_prev = proj.velocity, proj.qd
        stage_torque.append(proj.torque)
        stage_force.append(proj.base_force)
        # what penalisation adds to each mask: I^W nu - h (zero for a free body; hinge and base
        # reactions otherwise), the non-fluid part of the mask momentum's change
        stage_impulse.append(jax.vmap(spatial.mv)(IW, proj.twists) - h)
        twists = jax.vmap(lambda T, v: spatial.world_axes_transform(T[:d, :d]) @ v)(kin.poses[idx], proj.twists[idx])
        owned = window_owned_velocity(grid, plan, bw, twists, [w[1] for w in weights])
        # the first stage places the solid velocity on zeros, later ones overwrite it in place
        un = un._replace(us_face=window_solid_velocity(grid, plan, bw, twists, owned=owned,
                                                       onto=un.us_face if i > 0 else None))
        target = window_divergence_residual(grid, plan, bw, un)
        return window_penalize(v, grid, plan, bw, vw, owned, dtf, config.lam), target

    st = flow.projected_stages(cs.fluid.u, cs.fluid.t, dtf, grid, prm, config, cs.fluid.p, constrain)
    v, p, w = st.u, st.p, st.weights
    n = len(w)
    # stage impulses enter u^{n+1} with weight w_i; stage i's impulse is force_i * b_i dt
    torque = sum(w[i] * b_s[i] * stage_torque[i] for i in range(n))
    base_force = sum(w[i] * b_s[i] * stage_force[i] for i in range(n))
    bf = window_surface_forces(v, p, grid, plan, bw, un, prm.nu, prm.rho, config.lift,
                               config.lift_origin, config.mask_shift)
    Fp, Fv, Mp, Mv, excess = bf[:5]
    p_def = None if bf.deformation_power_pressure is None else jnp.stack(
        [bf.deformation_power_pressure, bf.deformation_power_viscous], axis=-1)
    if mirror:  # the bodies' mirror halves: each (moment, force) pair completed as a wrench [M; F]
        (Mp, Fp), (Mv, Fv) = (_mirror_wrench(M, F, mirror, d) for M, F in ((Mp, Fp), (Mv, Fv)))
        p_def = None if p_def is None else p_def * 2 ** len(mirror)
    # the momentum exchange the coupled dynamics feels: F_fluid = dP/dt - constraint_force per body,
    # with P the mask momentum (rigid + deformation); power.momentum_exchange_force differentiates
    P_body = jax.vmap(spatial.mv)(IW, proj.twists)
    if bw.deformation is not None:  # plus the deformation momentum of deforming bodies
        P_body = P_body + window_momentum(model, shaped, weights, bw.deformation, poses, mirror)
    J = sum(w[i] * stage_impulse[i] for i in range(n))
    R = kin.poses[idx, :d, :d]
    na = model.nv - d
    momentum = jnp.einsum("kij,kj->ki", R, P_body[idx, na:])
    constraint = jnp.einsum("kij,kj->ki", R, J[idx, na:]) / dtf
    zero = jnp.zeros_like(Fp)
    forces = immersed.Forces(Fp, Fv, zero, Mp, Mv, jnp.zeros_like(Mp))
    new_mbd = mbd._replace(velocity=proj.velocity, qd=proj.qd)
    fluid = flow.FlowState(v, p, cs.fluid.t + dtf)
    info = CoupledInfo(new_mbd, torque, base_force, forces, st.max_div, flow._max_abs(v),
                       frame, bw.edge, excess, momentum, constraint, p_def)
    return CoupledState(new_mbd, fluid, frame), info


def run_coupled(cs: CoupledState, dt, model: Model, shapes: tuple, grid: Grid, prm: flow.FlowParams,
                n_steps: int, config: flow.StepConfig = flow.StepConfig(), density_ratio=None,
                windows: win.WindowPlan | None = None, remat: bool = False):
    """``n_steps`` coupled steps as one jit-compiled ``lax.scan`` chunk.

    The window plan is made on the host from ``shapes`` unless given; ``prm`` (viscosity,
    frame velocity, density) is traced, so a new frame velocity does not recompile.

    The chunk is differentiable: ``jax.grad`` of a scalar of the result (a displacement, a
    torque) with respect to any leaf of ``model``, ``shapes``, ``prm`` or ``cs`` (a motion
    law's amplitude or phase, a hinge stiffness, the viscosity) goes back through the fluid,
    the masks and the tree (``tests/coupling/test_gradients.py``). Reverse mode keeps each
    step's intermediates; ``remat=True`` recomputes them from each step's state in the
    backward pass (``jax.checkpoint``), so the memory kept is the state per step, at about
    one more forward step per step.
    """
    if not isinstance(remat, bool):
        raise ModelError(f"remat must be True or False, got {remat!r}")
    shapes = tuple(shapes)
    if density_ratio is None:
        density_ratio = density_ratios(model)
    if windows is None:
        windows = win.plan_windows(grid, shapes, lift=config.lift, names=model.names)
    if cs.frame is None:
        cs = cs._replace(frame=jnp.zeros((grid.ndim,)))
    return _run_chunk(cs, dt, model, shapes, grid, prm, n_steps, config, density_ratio, windows, remat)


@partial(jax.jit, static_argnames=("n_steps", "config", "windows", "remat"))
def _run_chunk(cs, dt, model, shapes, grid, prm, n_steps, config, density_ratio, windows, remat=False):
    def body(s, _):
        return coupled_step(s, dt, model, shapes, grid, prm, config, density_ratio, windows)

    return jax.lax.scan(jax.checkpoint(body) if remat else body, cs, None, length=n_steps)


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


def validate_swimmer(model: Model, shapes: Sequence, grid: Grid, state: State, min_cells: float = 2.0,
                     frame=None, windows: win.WindowPlan | None = None, mask_shift: float = 0.0, symmetry=()):
    """Host-side checks before a coupled run; raises :class:`ModelError` naming what is wrong.

    ``frame``: the frame displacement ``X_f`` (bodies are checked at their grid poses);
    ``windows``: the window plan of the run (each body must fit in its window);
    ``mask_shift`` (cells, ``StepConfig.mask_shift``): the mask is thinner by twice that, so a
    body must be ``min_cells + 2 mask_shift`` cells thick; ``symmetry``: the symmetry planes
    that cut the bodies (:func:`check_mirror_symmetry`; the plan's ``mirror`` when ``windows``
    is given).
    """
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
        need = min_cells + 2.0 * mask_shift
        if th is not None and th < need * grid.h:
            shifted = f" with mask_shift = {mask_shift:g}" if mask_shift else ""
            raise ModelError(
                f"body {model.names[j]!r} is {th / grid.h:.2f} cells thick (thickness {th:g}, h = {grid.h:g}); "
                f"the grid can represent at least {need:g} cells{shifted}: refine the grid or thicken the body")
    density_ratios(model)
    mirror = win.mirror_planes(grid, symmetry)
    if windows is not None and symmetry and tuple(windows.mirror) != mirror:
        raise ModelError(f"the window plan's symmetry planes {list(windows.mirror)} are not the run's {list(mirror)}")
    mirror = tuple(windows.mirror) if windows is not None else mirror
    if mirror:
        check_mirror_symmetry(model, shapes, grid, state, mirror, frame)
    poses = _start_poses(model, state, None if frame is None else jnp.asarray(frame))
    chi = body_masks(grid, shapes, poses, state.t, shift=float(mask_shift))
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    d = grid.ndim
    vel = tuple(jnp.zeros((len(shaped),) + grid.face_shape(a), grid.dtype) for a in range(d))
    validate_bodies(grid, immersed.Bodies(chi, vel, jnp.zeros((len(shaped), d), grid.dtype)),
                    names=[model.names[j] for j in shaped], symmetry=mirror)
    solid = np.asarray(chi) >= 0.5
    poses_np = np.asarray(poses)
    for a_, ja in enumerate(shaped):
        for b_, jb in enumerate(shaped[a_ + 1:], start=a_ + 1):
            both = solid[a_] & solid[b_]
            n = int(np.count_nonzero(both))
            if not n:
                continue
            if model.parent[ja] == jb or model.parent[jb] == ja:
                # neighbours may overlap at their joint (rounded segment ends, a fin's root in the body)
                parent, child = (ja, jb) if model.parent[jb] == ja else (jb, ja)
                reach, allowed = _joint_overlap(model, grid, poses_np, parent, child, solid[a_], solid[b_])
                if reach <= allowed:
                    continue
                raise ModelError(
                    f"bodies {model.names[ja]!r} and {model.names[jb]!r} overlap in {n} cells at the start, up to "
                    f"{reach / grid.h:.1f} cells from their hinge; at a joint they may overlap within "
                    f"{allowed / grid.h:.1f} cells of it (twice the hinge's depth in the deeper body, plus 2 cells): check the "
                    f"hinge position and the child's offset")
            raise ModelError(f"bodies {model.names[ja]!r} and {model.names[jb]!r} overlap in {n} cells at the start")
    plan = windows if windows is not None else win.plan_windows(grid, shapes, names=model.names, symmetry=mirror)
    edge = np.asarray(_start_window_edge(grid, plan, shapes, poses, state.t, shift=float(mask_shift)))
    for k in range(len(shaped)):
        if edge[k] > 0:
            raise ModelError(_window_message(model, grid, plan, shaped, k, "at the start"))


_MIRROR_TIMES = (0.0, 0.137, 0.291, 0.613, 1.29, 2.71)  # offsets from the start at which the planes are checked


def check_mirror_symmetry(model: Model, shapes: Sequence, grid: Grid, state: State, mirror, frame=None,
                          n_points: int = 64, rtol: float = 1e-6):
    """Check that symmetry planes may cut the bodies: every shaped body's origin lies on each
    plane of ``mirror`` (``(axis, side)`` pairs, :func:`finray.bodies.window.mirror_planes`) and its
    shape is symmetric about it (the signed distance at ``n_points`` points of its bounding box
    equals that at their images, to ``rtol`` of the box's size), at the start and at the poses the
    prescribed motions give a few moments later (offsets ``_MIRROR_TIMES`` of time); raises
    :class:`ModelError` naming the body, the plane and the number that is off.

    The coupled step then takes each body's window sums (grid inertia, mask momentum, surface
    forces) over its half on the grid and completes them with the mirror images
    (:func:`mirror_vectors`): exact for a flow symmetric about the plane, which the slip face
    keeps so (its ghost cells are the mirror images, :func:`finray.fluid.grid.pad_component`).
    Free degrees of freedom that the mirror reverses receive no load and keep no velocity."""
    d = grid.ndim
    rng = np.random.default_rng(0)
    grid_frame = None if frame is None else jnp.asarray(frame)
    for dt_ in _MIRROR_TIMES:
        poses = np.array(_start_poses(model, state._replace(t=state.t + dt_), grid_frame), dtype=float)
        for j, shape in enumerate(shapes):
            if shape is None:
                continue
            lo, hi = (np.asarray(x, dtype=float) for x in shape.bounds())
            size = float(np.linalg.norm(hi - lo))
            R, p = poses[j, :d, :d], poses[j, :d, d]
            q = lo + (hi - lo) * rng.random((n_points, d))
            for a, side in mirror:
                plane = grid.origin[a] + (grid.shape[a] * grid.h if side else 0.0)
                face = f"{'xyz'[a]}{'-+'[side]}"
                when = "at the start" if dt_ == 0 else f"at t = {float(state.t) + dt_:.4g} (its prescribed motion)"
                if abs(p[a] - plane) > rtol * max(size, grid.h):
                    raise ModelError(f"body {model.names[j]!r} has its origin {p[a] - plane:+.4g} off the symmetry "
                                     f"plane {face} {when}: a body cut by a mirror plane must have its origin on it")
                x = q @ R.T + p
                xm = x.copy()
                xm[:, a] = 2.0 * plane - xm[:, a]
                qm = (xm - p) @ R
                t = float(state.t) + dt_
                f, fm = (np.asarray(_shape_sdf(shape, jnp.asarray(v), t), dtype=float) for v in (q, qm))
                off = float(np.max(np.abs(f - fm)))
                if off > rtol * size:
                    raise ModelError(f"body {model.names[j]!r} is not symmetric about the symmetry plane {face} {when}: "
                                     f"its signed distance differs from its mirror image's by up to {off:.3g} "
                                     f"(the body is {size:.3g} across)")


def _joint_overlap(model: Model, grid: Grid, poses, parent: int, child: int, solid_a, solid_b):
    """How far the overlap of a parent and its child (``solid_a``, ``solid_b``: their cells with
    masks >= 1/2, in either order) reaches
    from their hinge, and how far a joint overlap may reach: twice the hinge point's depth inside
    the deeper of the two bodies (its distance to the nearest cell outside that body), plus two
    cells. A root buried at depth ``delta`` that leaves the other body's surface at 30 degrees or
    more reaches ``delta / sin 30 = 2 delta`` from the hinge (a fin whose front rays lean along
    the body, as the pufferfish's dorsal fin does); a child placed too close to its parent
    overlaps far beyond that. The allowance is a length, so it holds at every resolution.
    The hinge point is the hinge frame's origin in 2D, the point of the hinge axis nearest to the
    child's origin in 3D."""
    d = grid.ndim
    H = poses[parent] @ np.asarray(model.parent_pose[child])
    c = H[:d, d]
    if d == 3:
        z = H[:3, 2]
        c = c + z * float(z @ (poses[child][:3, 3] - c))
    r = np.sqrt(sum((np.asarray(x) - c[a]) ** 2 for a, x in enumerate(grid.cell_centers())))
    depth = max(float(r[~solid].min()) if (~solid).any() else 0.0 for solid in (solid_a, solid_b))
    return float(r[solid_a & solid_b].max()), 2.0 * depth + 2.0 * grid.h


def _window_message(model: Model, grid: Grid, plan: win.WindowPlan, shaped, k: int, when: str) -> str:
    size = plan.size
    clipped = [f"{'xyz'[a]} ({size[a]} cells)" for a in range(grid.ndim) if size[a] == grid.shape[a]]
    why = (f"its window is the whole grid along {', '.join(clipped)}: the body is too large for the domain"
           if clipped else "it reaches a domain boundary" +
           (" or crosses a periodic boundary (plan the windows with wrap=True, or let the frame follow the "
            "swimmer)" if any(grid.is_periodic(a) and not plan.wrap[a] for a in range(grid.ndim)) else ""))
    return (f"body {model.names[shaped[k]]!r} does not fit in its window of {' x '.join(map(str, size))} cells "
            f"{when}: its mask is nonzero on the window's edge; {why}")


def moves_freely(model: Model, state: State) -> bool:
    """True when a free degree of freedom of the tree (a free base DoF, a passive or
    torque-driven hinge) starts with a nonzero velocity: the case of :func:`fill_masks`.
    Prescribed velocities need no filling (the projection imposes them)."""
    v = np.asarray(state.velocity)[list(model.free_base_dofs)]
    q = np.asarray(state.qd)[list(model.free_hinges)]
    return bool(np.any(v != 0) or np.any(q != 0))


def fill_masks(model: Model, shapes: Sequence, grid: Grid, state: State, fluid: flow.FlowState | None = None,
               frame=None, mask_shift: float = 0.0) -> flow.FlowState:
    """The fluid with its masks set in motion with the tree, then projected:
    ``u <- P(u + chi_face (u_s - u))``, ``P`` the projection onto ``div u = chi div u_s``.

    In the one-field scheme a body's velocity *is* the fluid momentum in its mask (the
    projection of step 3 reads it from there), so a tree given initial velocities in fluid at
    rest would stop dead at the first step. Filling the masks and projecting is the impulsive
    start of a body released with a velocity: the projection keeps the total momentum and
    shares the body's with the fluid it sets in motion, so that a free body continues with
    ``m U_0 / (m + m_a)`` (half of ``U_0`` for a neutrally buoyant circle, whose added mass is
    its own mass). ``frame``: the frame displacement ``X_f`` (bodies at their grid poses)."""
    fluid = fluid if fluid is not None else flow.initial_state(grid)
    return _fill_masks(model, tuple(shapes), grid, state, fluid, None if frame is None else jnp.asarray(frame),
                       mask_shift=float(mask_shift))


@partial(jax.jit, static_argnames=("mask_shift",))
def _fill_masks(model: Model, shapes: tuple, grid: Grid, state: State, fluid: flow.FlowState, frame,
                mask_shift: float) -> flow.FlowState:
    from finray.mbd.kinematics import world_twists

    s = impose_prescribed(model, state)[0]
    kin = forward_kinematics(model, s)
    poses = kin.poses if frame is None else grid_poses(model, kin.poses, frame)
    un = union_of(grid, body_masks(grid, shapes, poses, s.t, shift=mask_shift))
    us, _ = owner_velocity(grid, shapes, un, poses, world_twists(model, kin), s.t)
    u = tuple((x + c * (v - x)).astype(x.dtype) for x, c, v in zip(fluid.u, un.chi_face, us))
    target = divergence_target(grid, un._replace(us_face=us), sum(x is not None for x in shapes))
    u = flow.set_boundary_faces(u, grid, s.t)
    return fluid._replace(u=pressure_projection(u, grid, target.astype(grid.dtype))[0])


def initial_fluid(model: Model, shapes: Sequence, grid: Grid, state: State, frame=None,
                  mask_shift: float = 0.0) -> flow.FlowState:
    """The fluid a fresh coupled run starts from: at rest, or :func:`fill_masks` when the tree
    moves freely at the start (:func:`moves_freely`)."""
    if moves_freely(model, state):
        return fill_masks(model, shapes, grid, state, frame=frame, mask_shift=mask_shift)
    return flow.initial_state(grid)


def _follow_axes(follow, d: int):
    if follow is None or follow is False:
        return None
    if follow is True:
        return (True,) * d
    f = tuple(bool(x) for x in follow)
    if len(f) != d:
        raise ModelError(f"follow needs one flag per axis ({d}), got {follow!r}")
    return f if any(f) else None


def check_coupled_run(model: Model, shapes: Sequence, grid: Grid, prm: flow.FlowParams, state: State, dt: float,
                      config: flow.StepConfig = flow.StepConfig(), frame=None,
                      follow=None, follow_time: float | None = None, windows: win.WindowPlan | None = None,
                      symmetry=()) -> win.WindowPlan:
    """The host-side checks :func:`simulate_coupled` makes before anything is compiled (the
    swimmer, :func:`validate_swimmer`; the time step against the viscous limit; the followed
    axes against the symmetry planes); raises :class:`ModelError` naming what is wrong and
    returns the run's window plan. ``finray run --dry-run`` makes the same checks."""
    shapes = tuple(shapes)
    d = grid.ndim
    frame = np.zeros(d) if frame is None else np.asarray(frame, dtype=float)
    plan = windows if windows is not None else win.plan_windows(grid, shapes, lift=config.lift, names=model.names,
                                                                symmetry=symmetry)
    validate_swimmer(model, shapes, grid, state, frame=frame, windows=plan, mask_shift=config.mask_shift,
                     symmetry=symmetry)
    if not (np.isfinite(dt) and dt > 0):
        raise ModelError(f"time step must be positive, got {dt}")
    dt_visc = float(flow.viscous_dt(grid, prm.nu))
    if dt > dt_visc * 1.0000001:
        raise ModelError(f"dt = {dt:.4g} exceeds the viscous stability limit {dt_visc:.4g}")
    axes = _follow_axes(follow, d)
    normal = [a for a, _ in plan.mirror if axes is not None and axes[a]]
    if normal:
        a = normal[0]
        raise ModelError(f"the frame cannot follow the swimmer along {'xyz'[a]}: that axis is normal to a "
                         f"symmetry plane, which must stay where the bodies' origins are")
    if follow_time is not None and not (np.isfinite(follow_time) and follow_time > 0):
        raise ModelError(f"follow_time must be positive, got {follow_time}")
    return plan


def simulate_coupled(model: Model, shapes: Sequence, grid: Grid, prm: flow.FlowParams, state: State,
                     dt: float, n_steps: int, chunk: int = 100, config: flow.StepConfig = flow.StepConfig(),
                     fluid: flow.FlowState | None = None, callback=None, start: CoupledState | None = None,
                     follow=None, follow_time: float | None = None, windows: win.WindowPlan | None = None,
                     follow_state: dict | None = None, symmetry=()):
    """Host loop: validate, run chunks of ``lax.scan`` steps, stop on the first non-finite step.

    ``callback(cs, info)`` runs after each chunk (outputs, progress). ``start``: a complete
    coupled state to continue from (a checkpoint); it replaces ``state`` and ``fluid``. Without
    ``fluid`` the fluid starts at rest, except in the masks of a tree whose free degrees of
    freedom are given initial velocities (:func:`initial_fluid`).
    ``follow_state``: a dict holding the follow filter (its centre-of-mass history, reference
    position and current frame velocity, JSON-able); it is updated in place after each chunk,
    and a filled one continues the filter, so that a run resumed from a checkpoint with the
    dict saved beside it follows the swimmer exactly as the uninterrupted run.

    ``follow`` (one flag per axis, or ``True`` for all): the grid follows the swimmer along
    those axes (``methods.md`` 4.4). Before each chunk the frame velocity on a followed axis
    is set to ``U_f = (x_c(t) - x_c(t - T)) / T + (x_c - X_f - x_ref) / (2 T)``, with ``x_c``
    the centre of mass of the tree, ``T`` = ``follow_time`` (default: the chunk's duration;
    a swimming period filters the oscillations out) and ``x_ref`` the centre of mass's grid
    position at the start: the mean swimming velocity, plus a relaxation that brings the
    swimmer back to where it started on the grid. The frame velocity is a traced leaf of
    ``prm``, so changing it does not recompile; the other axes keep ``prm``'s value.
    ``windows``: the window plan (default :func:`finray.bodies.window.plan_windows`).
    ``symmetry``: slip faces that are mirror planes cutting the bodies, e.g. ``("z-",)``: the run
    computes the half of a symmetric problem on the grid's side of the plane, and the bodies'
    loads and momenta are the whole bodies' (:func:`check_mirror_symmetry`).
    Returns ``(CoupledState, list of per-chunk CoupledInfo)``.
    """
    shapes = tuple(shapes)
    d = grid.ndim
    if start is not None:
        state, fluid = start.mbd, start.fluid
    frame0 = np.zeros(d) if start is None or start.frame is None else np.asarray(start.frame, dtype=float)
    plan = check_coupled_run(model, shapes, grid, prm, state, dt, config, frame=frame0, follow=follow,
                             follow_time=follow_time, windows=windows, symmetry=symmetry)
    axes = _follow_axes(follow, d)
    ratios = density_ratios(model)
    if start is None and fluid is None:
        fluid = initial_fluid(model, shapes, grid, state, frame=frame0, mask_shift=config.mask_shift)
    cs = start if start is not None else CoupledState(state, fluid)
    if cs.frame is None:
        cs = cs._replace(frame=jnp.asarray(frame0))
    if axes is not None:
        com = partial(centres_of_mass, model)
        fstate = follow_state if follow_state is not None else {}
        if fstate.get("t"):  # continue the filter of an interrupted run
            t_hist = [float(x) for x in fstate["t"]]
            c_hist = [np.asarray(c, dtype=float) for c in fstate["c"]]
            x_ref = np.asarray(fstate["x_ref"], dtype=float)
            prm = prm._replace(frame_velocity=jnp.asarray(fstate["frame_velocity"], prm.frame_velocity.dtype))
        else:
            t_hist = [float(state.t)]
            c_hist = [np.asarray(com(jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], state)))[0]]
            x_ref = c_hist[0] - frame0
    history, done = [], 0
    while done < n_steps:
        n = min(chunk, n_steps - done)
        new, info = run_coupled(cs, dt, model, shapes, grid, prm, n, config, ratios, plan)
        umax = np.asarray(info.umax)
        courant = umax * dt / grid.h
        broken = ~np.isfinite(umax) | (courant > 2.0 * flow.CFL_MAX) | ~np.isfinite(np.asarray(info.torque)).all(1)
        if broken.any():
            k = int(np.argmax(broken))
            good = run_coupled(cs, dt, model, shapes, grid, prm, k, config, ratios, plan)[0] if k else cs
            where = flow._locate(good.fluid.u, grid)
            what = "became non-finite" if not np.isfinite(umax[k]) else f"blew up (CFL {courant[k]:.2f})"
            raise ModelError(f"the coupled run {what} at step {done + k + 1} (t = {float(good.mbd.t) + dt:.6g}); "
                             f"largest velocity before it: {where}")
        edge = np.asarray(info.window_edge)
        if (edge > 0).any():
            step, k = np.unravel_index(int(np.argmax((edge > 0).reshape(-1))), edge.shape)
            t_bad = float(np.asarray(info.state.t)[step])
            raise ModelError(_window_message(model, grid, plan, [j for j, s in enumerate(shapes) if s is not None],
                                             int(k), f"at step {done + int(step) + 1} (t = {t_bad:.6g})"))
        excess = np.asarray(info.band_excess)
        if (excess > 0).any():
            step, k = np.unravel_index(int(np.argmax((excess > 0).reshape(-1))), excess.shape)
            j = [j for j, s in enumerate(shapes) if s is not None][int(k)]
            raise ModelError(f"body {model.names[j]!r} has {int(excess[step, k])} more interface cells than its "
                             f"static band of {plan.band} at step {done + int(step) + 1}: its surface forces "
                             f"would be incomplete; pass windows=plan_windows(..., band_factor=3)")
        cs = new
        history.append(info)
        done += n
        if axes is not None and done < n_steps:
            t_hist.extend(np.asarray(info.state.t, dtype=float).tolist())
            c_hist.extend(np.asarray(com(info.state)))
            T = follow_time if follow_time is not None else n * dt
            keep = max(0, int(np.searchsorted(np.asarray(t_hist), t_hist[-1] - 2 * T)) - 1)
            t_hist, c_hist = t_hist[keep:], c_hist[keep:]
            prm = _follow(prm, grid, axes, np.asarray(t_hist), np.asarray(c_hist), np.asarray(cs.frame, dtype=float),
                          x_ref, T)
            fstate.update(t=[float(x) for x in t_hist], c=[[float(y) for y in c] for c in c_hist],
                          x_ref=[float(y) for y in x_ref],
                          frame_velocity=[float(y) for y in np.asarray(prm.frame_velocity)])
            dt_adv = float(flow._dt_limits(cs.fluid.u, grid, prm)[0])
            if dt > flow.CFL_MAX * dt_adv:
                raise ModelError(f"the frame velocity {np.asarray(prm.frame_velocity).tolist()} makes the advective "
                                 f"CFL number {dt / dt_adv:.3g} > {flow.CFL_MAX} at t = {float(cs.mbd.t):.6g}: "
                                 f"reduce dt")
        if callback is not None:
            callback(cs, info)
    return cs, history


def _follow(prm: flow.FlowParams, grid: Grid, axes, t, c, frame, x_ref, T: float) -> flow.FlowParams:
    """New frame velocity: mean centre-of-mass velocity over the last ``T`` plus a relaxation
    of the swimmer's grid position to ``x_ref`` over ``2 T`` (see :func:`simulate_coupled`)."""
    t_then = max(t[-1] - T, t[0])
    span = t[-1] - t_then
    uf = np.asarray(prm.frame_velocity, dtype=float).copy()
    for a in range(grid.ndim):
        if not axes[a]:
            continue
        mean = (c[-1, a] - np.interp(t_then, t, c[:, a])) / span if span > 0 else 0.0
        uf[a] = mean + (c[-1, a] - frame[a] - x_ref[a]) / (2.0 * max(T, span))
    return prm._replace(frame_velocity=jnp.asarray(uf, dtype=prm.frame_velocity.dtype))
