"""Bodies on the grid: masks and solid velocities from MBD poses and twists.

For every body with a shape, the signed distance at the cell centres (in the body
frame) gives its smoothed mask; the union mask is their maximum and every cell and
face belongs to the body with the largest mask there (CUP2D's ownership rule,
``methods.md`` 2.2 pitfall 2). The solid velocity on a face is the rigid velocity of
its owner, ``v_O + omega x (x - p)``, plus the owner's deformation velocity rotated to
world axes. The fluid layer receives an :class:`finray.fluid.immersed.Union` and
knows nothing about the tree.

The coupled step works in windows (:mod:`finray.bodies.window`): each body's mask,
face masks, deformation and solid velocity, momentum sums, divergence correction and
surface force are evaluated in a box of static size around it (:func:`window_masks`,
:func:`window_union`, :func:`window_solid_velocity`, :func:`window_divergence_target`,
:func:`window_surface_forces`); only the union mask, the ownership and the union solid
velocity the fluid needs are full-grid arrays. The full-grid functions
(:func:`body_masks`, :func:`union_of`, :func:`owner_velocity`,
:func:`divergence_target`) are the reference the windowed ones are tested against and
are used for the host-side checks before a run.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.bodies import window as win
from finray.bodies.geometry import deforms, dot_last
from finray.fluid import immersed
from finray.fluid.grid import Grid, _take, divergence, face_average

__all__ = ["body_masks", "union_of", "owner_velocity", "divergence_target", "BodyWindows", "window_masks",
           "window_union", "window_arms", "window_owned_velocity", "window_solid_velocity", "window_faces",
           "window_penalize", "window_divergence_target", "window_divergence_residual",
           "window_surface_forces", "BandForces"]


def _to_body(points, T, d):
    """World points (d arrays) to body-frame coordinates (..., d): ``R^T (x - p)``."""
    R, p = T[:d, :d], T[:d, d]
    X = [points[a] - p[a] for a in range(d)]
    return jnp.stack([sum(X[i] * R[i, j] for i in range(d)) for j in range(d)], axis=-1)


def _sdf(shape, q, t):
    try:
        return shape.sdf(q, t)
    except TypeError:
        return shape.sdf(q)


@partial(jax.jit, static_argnames=("width", "shift"))
def body_masks(grid: Grid, shapes: Sequence, poses, t, width: float = 1.0, shift: float = 0.0):
    """Masks (nb, *cells) of the shaped bodies (``shapes[j] is None``: not seen by the fluid);
    ``shift``: the transition moved inward by that many cells. One compiled program, also where
    it is called on the host (the checks before a run, the fluid energy of a finished one)."""
    d = grid.ndim
    xc = grid.cell_centers()
    return jnp.stack([immersed.mask_from_sdf(_sdf(s, _to_body(xc, poses[j], d), t), grid.h, width, grid.dtype,
                                             shift=shift)
                      for j, s in enumerate(shapes) if s is not None])


def union_of(grid: Grid, chi, us_face=None) -> immersed.Union:
    """Union mask, ownership of cells and faces (``us_face`` filled in later per stage)."""
    cf, of = [], []
    for a in range(grid.ndim):
        fa = jax.vmap(lambda c: face_average(c, a, grid))(chi)
        of.append(jnp.argmax(fa, axis=0))
        cf.append(jnp.max(fa, axis=0))
    us = us_face if us_face is not None else tuple(jnp.zeros_like(c) for c in cf)
    return immersed.Union(jnp.max(chi, axis=0), jnp.argmax(chi, axis=0), tuple(cf), tuple(us), tuple(of))


def owner_velocity(grid: Grid, shapes: Sequence, un: immersed.Union, poses, twists, t):
    """Solid velocity on every face from its owner's twist, and the deformation part.

    ``poses`` (N, d+1, d+1) and ``twists`` (N, n) world axes ``[omega; v_O]`` of all bodies;
    only the shaped ones own faces (owner index = rank among shaped bodies).
    """
    d = grid.ndim
    na = 1 if d == 2 else 3
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    P = jnp.stack([poses[j][:d, d] for j in shaped])  # (nb, d)
    W = jnp.stack([twists[j][:na] for j in shaped])  # (nb, na)
    V = jnp.stack([twists[j][na:] for j in shaped])  # (nb, d)
    # the deformation velocity at the cells (all components, once per deforming body), averaged
    # to the faces below as the masks are
    u_cells = {k: deformation_world(shapes[j], _to_body(grid.cell_centers(), poses[j], d), poses[j], t, d,
                                    grid.dtype)
               for k, j in enumerate(shaped) if deforms(shapes[j])}
    us, ud = [], []
    for a in range(d):
        x = grid.face_centers(a)
        o = un.owner_face[a]
        r = [x[b] - P[o, b] for b in range(d)]
        if d == 2:
            rig = V[o, a] + (-W[o, 0] * r[1] if a == 0 else W[o, 0] * r[0])
        else:
            b_, e_ = (a + 1) % 3, (a + 2) % 3
            rig = V[o, a] + W[o, b_] * r[e_] - W[o, e_] * r[b_]
        dfm = jnp.zeros_like(rig)
        for k, uc in u_cells.items():
            dfm = jnp.where(o == k, face_average(uc[a], a, grid), dfm)
        us.append((rig + dfm).astype(grid.dtype))
        ud.append(dfm.astype(grid.dtype))
    return tuple(us), tuple(ud)


def divergence_target(grid: Grid, un: immersed.Union, nb: int):
    """Poisson source ``chi div u_s`` of the union solid velocity, per-body compatible.

    Includes the divergence of the deformation velocity and of any velocity jump between
    neighbouring bodies (``methods.md`` 2.2 pitfall 3); each body's part is shifted by a
    constant times its mask so that it integrates to zero over the body (CUP3D).
    """
    div = divergence(un.us_face, grid)
    ids = jnp.arange(nb).reshape((nb,) + (1,) * grid.ndim)
    w = jnp.where((un.owner[None] == ids) & (un.chi[None] > 0), un.chi[None], 0.0)
    axes = tuple(range(1, grid.ndim + 1))
    s = w * div[None]
    corr = jnp.sum(s, axis=axes) / jnp.maximum(jnp.sum(w, axis=axes), 1e-30)
    return jnp.sum(s - corr.reshape((nb,) + (1,) * grid.ndim) * w, axis=0)


# --------------------------------------------------------------------------- windows


class BodyWindows(NamedTuple):
    """The shaped bodies in their windows, stacked: arrays (nb, *window) in the order of the
    shaped bodies (all windows have the plan's size).

    ``chi`` cell masks and ``chi_face`` face masks (per component; face ``j`` is the low face of
    window cell ``j``) of each body alone; ``deformation`` the deformation velocity on the window
    faces in world axes (per component; ``None`` when no body deforms); ``own``/``own_face`` the
    window cells and faces each body owns in the union (filled by :func:`window_union`);
    ``origin`` (nb, d) body origins in grid coordinates; ``edge`` (nb,) largest mask on each
    window's boundary layer (0 when the body fits in its window).
    """

    place: win.Placement
    outer: win.Placement
    chi: Any
    chi_face: tuple
    deformation: Any
    own: Any
    own_face: Any
    origin: Any
    edge: Any


def _shift_low(c, a):
    """``c[j - 1]`` along window axis ``a`` (array axis ``a + 1``) with zero at ``j = 0``."""
    ax, n = a + 1, c.shape[a + 1]
    return jnp.concatenate([jnp.zeros_like(_take(c, ax, 0, 1)), _take(c, ax, 0, n - 1)], axis=ax)


def _stack_group(shapes, ranks, dtype=None):
    """Leaves of same-structure shapes stacked along a new axis, and their structure (the shapes
    are rebuilt inside ``vmap``, where their host-side checks see tracers and stand aside)."""
    flat = [jax.tree_util.tree_flatten(shapes[k]) for k in ranks]
    leaves = [jnp.stack([jnp.asarray(f[0][i]) for f in flat]) for i in range(len(flat[0][0]))]
    if dtype is not None:  # evaluate the distance in the grid's precision
        leaves = [x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x for x in leaves]
    return leaves, flat[0][1]


def _regroup(parts, groups, nb):
    """Concatenate per-group stacks back into the order of the bodies."""
    order = [k for g in groups for k in g]
    out = jnp.concatenate(parts) if len(parts) > 1 else parts[0]
    if order == list(range(nb)):
        return out
    return out[np.argsort(order)]


def _map_points(f, leaves, T, xs, size, chunks: int = 2):
    """``vmap(f)(leaves, T, *xs)`` for a pointwise ``f`` of window points ``xs`` (each
    (nb, *size)), evaluated as a ``lax.map`` over ``chunks`` slices: of the bodies when their
    number divides evenly, else of the flattened points.

    The loop makes the masks and deformation velocities materialised arrays: evaluated inline,
    XLA's CPU backend fuses the distance function into each of their many consumers (the union's
    window updates, the weights, the band search) and evaluates it again in each (2D 10-body
    eel, 512 x 256: the coupled step 1.6-1.7x the bare fluid step with it inline)."""
    g = T.shape[0]
    if g % chunks == 0:  # whole bodies per slice: the splits and joins are free reshapes
        def split_bodies(x):
            return jnp.reshape(x, (chunks, g // chunks) + x.shape[1:])

        out = jax.lax.map(lambda a: jax.vmap(f)(*a[:2], *a[2]),
                          (jax.tree_util.tree_map(split_bodies, leaves), split_bodies(T), [split_bodies(x) for x in xs]))
        return jax.tree_util.tree_map(lambda y: jnp.reshape(y, (g,) + y.shape[2:]), out)
    n = int(np.prod(size))
    m = -(-n // chunks)

    def split(x):  # (g, *size) -> (chunks, g, m); the tail padded with the last point
        x = jnp.pad(jnp.reshape(x, (g, n)), ((0, 0), (0, chunks * m - n)), mode="edge")
        return jnp.swapaxes(x.reshape(g, chunks, m), 0, 1)

    def join(y):  # (chunks, g, ..., m) -> (g, ..., *size)
        y = jnp.moveaxis(y, 0, -2)
        return y.reshape(y.shape[:-2] + (chunks * m,))[..., :n].reshape(y.shape[:-2] + tuple(size))

    out = jax.lax.map(lambda xx: jax.vmap(f)(leaves, T, *xx), [split(x) for x in xs])
    return jax.tree_util.tree_map(join, out)


def window_masks(grid: Grid, plan: win.WindowPlan, shapes: Sequence, poses, t, width: float = 1.0,
                 shift: float = 0.0) -> BodyWindows:
    """Masks, face masks and deformation velocities of the shaped bodies in their windows.

    ``poses`` (N, d+1, d+1) of all bodies in *grid* coordinates (lab pose minus the frame
    displacement); the mask is the smoothed Heaviside of the signed distance at the window's
    cell centres (:func:`finray.fluid.immersed.mask_from_sdf`), the face mask the average of
    the two cells either side (the full-grid :func:`union_of` rule); ``shift`` moves the mask's
    transition inward by that many cells. Bodies whose shapes have the same structure are
    evaluated together (``vmap``).
    """
    d = grid.ndim
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    sh = [shapes[j] for j in shaped]
    nb = len(shaped)
    P = jnp.stack([poses[j] for j in shaped])
    pl, po = win.place(grid, plan, P), win.place(grid, plan, P, outer=True)
    Pg = P.astype(grid.dtype)
    W = (nb,) + tuple(plan.size)
    xc = [jnp.broadcast_to(x, W) for x in win.cell_coords(grid, plan.size, pl)]
    chis, defs = [], []
    deforming = any(deforms(x) for x in sh)
    for g in plan.groups:
        idx = np.asarray(g)
        (stacked, tree), Tg = _stack_group(sh, g, grid.dtype), Pg[idx]
        moving = deforming and deforms(sh[g[0]])

        def mask(leaves, T, *x, tree=tree, moving=moving):
            shape = tree.unflatten(leaves)
            q = _to_body(x, T, d)
            both = getattr(shape, "sdf_and_velocity", None) if moving else None
            if both is not None:  # one evaluation of the body's map for both
                phi, u_body = both(q, t)
            else:
                phi, u_body = _sdf(shape, q, t), shape.velocity(q, t) if moving else None
            chi = immersed.mask_from_sdf(phi, grid.h, width, grid.dtype, shift=shift)
            # the deformation velocity at the same cell centres, in world axes
            return chi, None if u_body is None else _world(u_body, T, d, grid.dtype)

        c, u = _map_points(mask, stacked, Tg, [x[idx] for x in xc], tuple(plan.size))
        chis.append(c)
        if deforming:
            defs.append(u if moving else jnp.zeros((len(g), d) + tuple(plan.size), grid.dtype))
    chi = _regroup(chis, plan.groups, nb)
    uc = None if not deforming else _regroup(defs, plan.groups, nb)
    faces = tuple(0.5 * (chi + _shift_low(chi, a)) for a in range(d))
    dfm = None if uc is None else tuple(0.5 * (uc[:, a] + _shift_low(uc[:, a], a)) for a in range(d))
    return BodyWindows(pl, po, chi, faces, dfm, None, None, P[:, :d, d],
                       win.edge_max(chi, win.edge_exempt(grid, plan, pl)))


def deformation_world(shape, q, T, t, d: int, dtype):
    """Deformation velocity (d, ...) in world axes of a deforming ``shape`` at body-frame points
    ``q`` (..., d): ``R u_body(q, t)``. The solid velocity's deformation part is evaluated at the
    cell centres and averaged to the faces, as the masks are (a second-order interpolation of a
    smooth field; one evaluation of the body's map per cell instead of one per face
    component)."""
    return _world(shape.velocity(q, t), T, d, dtype)


def _world(u_body, T, d: int, dtype):
    """Body-axes vectors (..., d) to world axes, stacked (d, ...): ``R u``."""
    return jnp.stack([dot_last(u_body, T[a, :d]) for a in range(d)]).astype(dtype)


def window_union(grid: Grid, plan: win.WindowPlan, bw: BodyWindows):
    """Union mask and ownership on the full grid from the windows, and each body's owned part.

    The same ``max``/``argmax`` over bodies as :func:`union_of` (ties to the lower index),
    accumulated window by window (float32 masks as int64 keys that carry the owner,
    :func:`~finray.bodies.window.owner_key`). Returns ``(Union, BodyWindows)`` with
    ``own``/``own_face``.
    """
    d, nb = grid.ndim, plan.count
    ids = jnp.arange(nb, dtype=jnp.int32).reshape((nb,) + (1,) * d)  # the owners' dtype (fold_max)

    def union(w, shape, fill):
        if win.packs(grid.dtype):  # value and owner from one buffer of int64 keys
            keys = win.owner_key(w, ids, nb)
            kb = win.zeros_buffer(shape, grid, plan, jnp.int64, fill=fill)
            for k in range(nb):
                kb = win.maximum_into(kb, keys[k], bw.place.index[k])
            kb = win.fold_maximum(kb, shape, grid)
            c, o = win.unpack_keys(kb, nb)  # the key's high word is the largest mask's bits
        else:
            buf = win.zeros_buffer(shape, grid, plan, grid.dtype, channels=2)  # (value, owner)
            for k in range(nb):
                buf = win.max_into(buf, w[k], k, bw.place.index[k])
            c, o = win.fold_max(buf, shape, grid)
        # ownership read from the owners (not from the keys: XLA would then copy a key buffer)
        return c, o, (win.take(win.extend(o, grid, plan), plan.size, bw.place) == ids) & (w > 0)

    # each key buffer starts from its own key of value 0 (fills below 2**32): from one buffer of
    # zeros XLA would copy a fresh one for each, every step
    chi, owner, own = union(bw.chi, grid.shape, 0)
    cf, of, own_face = zip(*[union(bw.chi_face[a], grid.face_shape(a), a + 1) for a in range(d)])
    us = tuple(jnp.zeros_like(c) for c in cf)
    un = immersed.Union(chi, owner, tuple(cf), us, tuple(of))
    return un, bw._replace(own=own, own_face=tuple(own_face))


def _rigid_component(a, d, r, omega, v):
    """Component ``a`` of ``v + omega x r`` (``omega`` (nb, 1) in 2D, (nb, 3) in 3D; ``r``
    per axis, broadcastable to (nb, *window))."""
    e = (slice(None),) + (None,) * d
    if d == 2:
        return v[:, a][e] + (-omega[:, 0][e] * r[1] if a == 0 else omega[:, 0][e] * r[0])
    b, c = (a + 1) % 3, (a + 2) % 3
    return v[:, a][e] + omega[:, b][e] * r[c] - omega[:, c][e] * r[b]


def window_arms(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, a: int, dtype=None):
    """``x - p_k`` on the window faces of component ``a``, one array per axis (nb, ...)."""
    d = grid.ndim
    dtype = dtype or bw.origin.dtype
    x = win.face_coords(grid, plan.size, bw.place, a, dtype=dtype)
    return [x[b] - bw.origin[:, b].astype(dtype).reshape((-1,) + (1,) * d) for b in range(d)]


def window_owned_velocity(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, twists, arms=None):
    """Each body's solid velocity on the window faces it owns, 0 elsewhere: a tuple per face
    component of (nb, *window) arrays, the rigid velocity ``v_O + omega x (x - p)`` of
    ``twists`` (nb, n) world axes ``[omega; v_O]`` of the shaped bodies plus the deformation
    velocity (``arms`` per component the :func:`window_arms`, made here if not given)."""
    d = grid.ndim
    na = 1 if d == 2 else 3
    out = []
    for a in range(d):
        r = arms[a] if arms is not None else window_arms(grid, plan, bw, a)
        us = _rigid_component(a, d, r, twists[:, :na], twists[:, na:])
        if bw.deformation is not None:
            us = us + bw.deformation[a]
        out.append(jnp.where(bw.own_face[a], us, 0.0).astype(grid.dtype))
    return tuple(out)


def window_solid_velocity(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, twists, arms=None, owned=None,
                          onto=None):
    """Union solid velocity on the faces: each owned face gets its owner's rigid velocity
    ``v_O + omega x (x - p)`` plus its deformation velocity (:func:`window_owned_velocity`,
    or ``owned`` if given). Faces no body owns get 0 (their mask is 0).

    ``onto``: a union solid velocity made earlier from the same windows ``bw`` (the previous
    Runge-Kutta stage of the step): its owned faces are overwritten in place, window by window,
    and its other faces are 0 already, so no new full-grid buffer is made (when no window
    wraps)."""
    owned = owned if owned is not None else window_owned_velocity(grid, plan, bw, twists, arms)
    if onto is None or any(plan.pad):
        # zeros of alternating sign: XLA would make one buffer of zeros for components of the same
        # shape and copy it for each (x + -0.0 = x, so the sums are those on +0.0)
        return tuple(_scatter_add(grid, plan, bw, us, grid.face_shape(a), fill=-0.0 if a % 2 else 0.0)
                     for a, us in enumerate(owned))
    out = []
    for a, us in enumerate(owned):
        buf = onto[a]
        for k in range(plan.count):
            buf = win.select_into(buf, bw.own_face[a][k], us[k], bw.place.index[k])
        out.append(buf)
    return tuple(out)


def _scatter_add(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, w, shape, onto=None, fill=0.0):
    """``sum_k`` of the windows ``w`` (nb, *window) on the full-grid array of ``shape``
    (``onto`` + the sum when given; added in place when the windows do not wrap; otherwise
    on a buffer of ``fill``, a zero)."""
    in_place = onto is not None and not any(plan.pad)
    buf = onto if in_place else win.zeros_buffer(shape, grid, plan, w.dtype, fill=fill)
    for k in range(plan.count):
        buf = win.add_into(buf, w[k], bw.place.index[k])
    if in_place:
        return buf
    buf = win.fold_add(buf, shape, grid)
    return buf if onto is None else onto + buf


def window_faces(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, u):
    """The windows of a full-grid face field ``u``: a tuple per component of (nb, *window)."""
    return tuple(win.take(win.extend(x, grid, plan), plan.size, bw.place) for x in u)


def window_penalize(u, grid: Grid, plan: win.WindowPlan, bw: BodyWindows, u_windows, owned, dt, lam: float):
    """:func:`finray.fluid.immersed.penalize` of the union done in the windows: each face
    body ``k`` owns gets ``alpha(chi_k) (u_s,k - u)``, ``u_windows`` the windows of ``u``
    (:func:`window_faces`), ``owned`` the owners' solid velocities
    (:func:`window_owned_velocity`).

    The union's mask and solid velocity on a face are its owner's, and a face no body owns
    has mask 0, so this is the full-grid update face by face (the same floating-point
    operations); a face gets a nonzero increment from one window at most. It reads and writes
    only the windows, not the whole grid."""
    out = []
    for a in range(grid.ndim):
        alpha = jnp.where(bw.own_face[a], immersed.penalty_fraction(bw.chi_face[a], dt, lam), 0.0)
        inc = (alpha * (owned[a] - u_windows[a])).astype(u[a].dtype)
        out.append(_scatter_add(grid, plan, bw, inc, grid.face_shape(a), onto=u[a]))
    return tuple(out)


def window_divergence_target(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, un: immersed.Union):
    """Poisson source ``chi (div u_s - c_k)`` of the union solid velocity (:func:`divergence_target`).

    ``c_k = sum_k chi div u_s / sum_k chi`` over the cells body ``k`` owns (summed in its
    window) makes each body's source integrate to zero (CUP3D; ``methods.md`` 2.2 pitfall 3).
    The source is nonzero only on owned cells, so it is made in the windows: the divergence
    of the windows of ``u_s`` (every owned cell lies inside its window's last layer, where the
    mask vanishes) and each owned cell's source, placed on a zero grid.
    """
    return _scatter_add(grid, plan, bw, _window_source(grid, plan, bw, un), grid.shape)


def window_divergence_residual(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, un: immersed.Union):
    """The source of :func:`window_divergence_target` as the projection's callable target
    ``residual(div) -> div - source`` (:func:`finray.fluid.poisson.divergence_residual`): the
    windows' sources are subtracted from the divergence in place (when no window wraps), so the
    step makes no full-grid array of the source, and reads and writes only the windows."""
    neg = -_window_source(grid, plan, bw, un)
    return lambda div: _scatter_add(grid, plan, bw, neg, grid.shape, onto=div)


def _window_source(grid: Grid, plan: win.WindowPlan, bw: BodyWindows, un: immersed.Union):
    """Each window's source ``chi (div u_s - c_k)`` on the cells its body owns (nb, *window)."""
    uw = window_faces(grid, plan, bw, un.us_face)
    dk = 0.0
    for a, x in enumerate(uw):  # the full-grid divergence's operations, in the windows
        ax, n = a + 1, x.shape[a + 1]
        dk = dk + jnp.concatenate([_take(x, ax, 1, n) - _take(x, ax, 0, n - 1), jnp.zeros_like(_take(x, ax, 0, 1))],
                                  axis=ax)
    dk = dk / jnp.asarray(grid.h, uw[0].dtype)
    wgt = jnp.where(bw.own, bw.chi, 0.0)
    axes = tuple(range(1, grid.ndim + 1))
    corr = jnp.sum(wgt * dk, axis=axes) / jnp.maximum(jnp.sum(wgt, axis=axes), 1e-30)
    # each cell has one owner: the windows' sources do not overlap
    return wgt * dk - (corr.reshape((-1,) + (1,) * grid.ndim) * wgt).astype(dk.dtype)


def _central_window(c, a, h):
    """Central difference along window axis ``a`` of (nb, *window) (edge layers one-sided, unused)."""
    ax, n = a + 1, c.shape[a + 1]
    ext = jnp.concatenate([_take(c, ax, 0, 1), c, _take(c, ax, n - 1, n)], axis=ax)
    return (_take(ext, ax, 2, None) - _take(ext, ax, 0, -2)) / (2 * h)


def _window_grid(grid: Grid, size) -> Grid:
    """A grid on an (outer) window: periodic along an axis the window covers entirely when the
    grid is periodic there, bounded elsewhere (its edge layers are never sampled); origin 0."""
    bcs = [("periodic", "periodic") if grid.is_periodic(a) and size[a] == grid.shape[a] else ("slip", "slip")
           for a in range(grid.ndim)]
    return Grid(size, grid.h, bcs, origin=(0.0,) * grid.ndim, dtype=grid.dtype)


def _running_count(x, B: int):
    """Inclusive running sum along the rows of ``x`` (rows, n), float32 of small integers
    (at most ``2**24`` in all, so the sums are exact), in blocks of ``B``.

    Returns ``(count, within)``: ``count`` (rows, n) float32, and ``within`` (rows, m, B) the
    running sums within each block, a product with a triangular matrix of ones, to which the
    running sum of the block totals (by the same method when there are many blocks) is added.
    (XLA's CPU ``cumsum`` over a long axis costs several times more.)"""
    rows, n = x.shape
    m = -(-n // B)
    xb = x if m * B == n else jnp.pad(x, ((0, 0), (0, m * B - n)))
    within = xb.reshape(rows, m, B) @ jnp.triu(jnp.ones((B, B), jnp.float32))
    last = within[:, :, -1]
    before = (_running_count(last, 64)[0] if m > 64 else jnp.cumsum(last, axis=1)) - last
    return (within + before[:, :, None]).reshape(rows, m * B)[:, :n], within


def _first_true(mask, size: int, with_count: bool = False, block: int | None = None):
    """Indices of the first ``size`` True entries of each row of ``mask`` (nb, n), padded with
    0 (``jnp.nonzero(size=, fill_value=0)`` per row): a running count (:func:`_running_count`),
    then each True entry of rank ``r <= size`` is scattered to slot ``r - 1``.

    ``block``: the count's block length (the window's last axis, so that the blocks need no
    padding when it divides ``n``; 64 otherwise). The True entries are read back from the
    running count within blocks (its steps), which is materialised for the product, so that
    ``mask`` -- a fused expression of the caller's arrays -- is evaluated once.
    ``with_count``: also the number of True entries per row."""
    nb, n = mask.shape
    B = block if block is not None and n % block == 0 else 64
    count, within = _running_count(mask.astype(jnp.float32), B)
    step = within - jnp.concatenate([jnp.zeros_like(within[:, :, :1]), within[:, :, :-1]], axis=2)
    true = (step.reshape(nb, -1)[:, :n] > 0.5)
    count = count.astype(jnp.int32)
    slot = jnp.where(true & (count <= size), count - 1, size)
    j = jnp.arange(n, dtype=jnp.int32)
    # the slots kept are distinct (the others are out of range and dropped)
    i = jax.vmap(lambda s: jnp.zeros(size, jnp.int32).at[s].set(j, mode="drop", unique_indices=True))(slot)
    return (i, count[:, -1]) if with_count else i


def _bilinear(F, coords, shape):
    """Multilinear interpolation of ``F`` (*shape, m) at ``coords`` (d arrays (K,)), indices
    clamped to the array (``map_coordinates(order=1, mode="nearest")``, all ``m`` fields at once)."""
    d = len(shape)
    lo = [jnp.floor(c) for c in coords]
    t = [c - l for c, l in zip(coords, lo)]
    lo = [l.astype(jnp.int32) for l in lo]
    out = 0.0
    for corner in range(2 ** d):
        idx, wgt = [], 1.0
        for a in range(d):
            up = (corner >> a) & 1
            idx.append(jnp.clip(lo[a] + up, 0, shape[a] - 1))
            wgt = wgt * (t[a] if up else 1.0 - t[a])
        out = out + wgt[:, None] * F[tuple(idx)]
    return out


def _continued_sample(sample, F, coords, start, grid: Grid, pairs):
    """``sample(F, coords)`` (window coordinates of the outer windows that start at cell ``start``,
    (nb, d)) continued across the grid's slip faces
    (:func:`finray.fluid.immersed.continue_across_slip_faces`): a body cut by a symmetry plane,
    where its surface is concave across the plane (the cupped fin's), samples beyond it. The
    channels of ``F`` are the pressure (even) and the rates of strain of ``pairs``."""
    coords, odd = immersed.continue_across_slip_faces(
        coords, grid, [start[:, a, None].astype(coords[a].dtype) for a in range(grid.ndim)])
    if not odd:
        return sample(F, coords)
    factor = jnp.stack([jnp.ones_like(coords[0])] + [jnp.broadcast_to(immersed.odd_factor(odd, b, c), coords[0].shape)
                                                     for b, c in pairs], axis=-1)
    return sample(F, coords) * factor.astype(F.dtype)


def window_surface_forces(u, p, grid: Grid, plan: win.WindowPlan, bw: BodyWindows, un: immersed.Union,
                          nu, rho=1.0, lift=(2.0, 3.0), lift_origin: str = "band", shift=0.0):
    """Pressure and viscous force and moment (about each body origin) per body, in windows.

    The surface-stress integral of :func:`finray.fluid.immersed.surface_forces` (methods.md
    3.1, the lifted surface of Verma et al. 2017): ``F_p = sum omega_k p^fluid grad(chi) h^d``,
    ``F_v = -sum omega_k 2 nu D^fluid grad(chi) h^d``, the pressure and rate of strain sampled
    (multilinear) at :func:`~finray.fluid.immersed.lift_points` cells along the outward normal
    and extrapolated back with :func:`~finray.fluid.immersed.extrapolate_to_surface` (linearly
    through the first two pressure samples, quadratically through the strain samples). Only the
    cells where the summand is nonzero are visited: those body ``k`` owns where ``grad chi != 0``,
    at most ``plan.band`` of them; the rate of strain is computed on the body's outer window.
    Returns :class:`BandForces`: ``(Fp, Fv, Mp, Mv, excess)``, ``excess`` (nb,) the number of
    band cells beyond the static size (0 unless the band estimate of :func:`plan_windows` was too
    small), and where bodies deform (``bw.deformation``) the power of the pressure and viscous
    tractions on each body's deformation velocity, ``P_def = sum f_c . u_def,c`` (nb,), ``u_def``
    at the band cells the mean of the two faces either side (``methods.md`` 3.3: the deformation
    term of ``P_h``); ``None`` otherwise. ``lift_origin``, ``shift``: where the lift distances are
    measured from (:func:`finray.fluid.immersed.lift_offset`: each band cell, or the surface).
    """
    d, h, nb = grid.ndim, grid.h, plan.count
    ls = immersed.lift_points(lift)
    dt_ = u[0].dtype
    dV = h ** d
    pairs = [(a, b) for a in range(d) for b in range(a, d)]
    col = {ab: 1 + i for i, ab in enumerate(pairs)}
    wg = _window_grid(grid, plan.outer)
    po, pl = bw.outer, bw.place
    uk = [jax.vmap(lambda i, x=x, a=a: jax.lax.dynamic_slice(x, tuple(i), wg.face_shape(a)))(po.index)
          for a, x in enumerate(win.extend(c, grid, plan) for c in u)]
    D = jax.vmap(lambda *v: immersed.strain_rate_pairs(v, wg))(*uk)
    F = jnp.stack([win.take(win.extend(p, grid, plan), plan.outer, po)] + [D[ab] for ab in pairs], axis=-1)
    chi = win.take(win.extend(un.chi, grid, plan), plan.size, pl)
    grads = [_central_window(chi, a, h) for a in range(d)]
    gchi = jnp.stack(grads, axis=-1).reshape(nb, -1, d)
    band = bw.own.reshape(nb, -1) & (sum(x * x for x in grads).reshape(nb, -1) > 0)
    K = plan.band
    cells, count = _first_true(band, K, with_count=True, block=plan.size[-1])
    valid = jnp.take_along_axis(band, cells, axis=1).astype(dt_)  # fill entries: the corner, never owned
    excess = jnp.maximum(count - K, 0)
    g = jnp.take_along_axis(gchi, cells[..., None], axis=1)
    norm = jnp.sqrt(jnp.sum(g ** 2, axis=-1, keepdims=True))
    n = -g / jnp.where(norm > 0, norm, 1.0)
    off = immersed.lift_offset(jnp.take_along_axis(chi.reshape(nb, -1), cells, axis=1), lift_origin, shift)
    ij = jnp.unravel_index(cells, plan.size)
    pos = [ij[a].astype(dt_) + (pl.start[:, a] - po.start[:, a]).astype(dt_)[:, None] for a in range(d)]
    sample = jax.vmap(partial(_bilinear, shape=plan.outer))
    samples = [_continued_sample(sample, F, [pos[a] + (delta + off) * n[..., a] for a in range(d)], po.start, grid, pairs)
               for delta in ls]
    # extrapolated to the surface: the pressure linearly through the first two samples, the
    # rate of strain quadratically through all (one weighted sum over the stacked samples, with
    # a weight table per channel, in place of one extrapolation per channel)
    coef = np.stack([immersed.extrapolation_weights(ls[:2]) + (0.0,) * (len(ls) - 2)]
                    + [immersed.extrapolation_weights(ls)] * len(pairs), axis=-1)  # (lift, channel)
    E = jnp.sum(jnp.asarray(coef.T, dt_) * jnp.stack(samples, axis=-1), axis=-1)
    pw = E[..., 0]
    Dw = {ab: E[..., col[ab]] for ab in pairs}
    fp = rho * pw[..., None] * g * dV
    fv = jnp.stack([sum(Dw[min(a, b), max(a, b)] * g[..., b] for b in range(d)) for a in range(d)], axis=-1)
    fv = -rho * 2 * nu * fv * dV
    x = jnp.stack([grid.origin[a] + h * ((pl.start[:, a, None] + ij[a]).astype(dt_) + 0.5) for a in range(d)],
                  axis=-1)
    r = x - bw.origin.astype(dt_)[:, None, :]
    out = [jnp.sum(valid[..., None] * fp, axis=1), jnp.sum(valid[..., None] * fv, axis=1)]
    for f in (fp, fv):
        m = immersed._cross(r, f, d)
        out.append(jnp.sum(valid * m, axis=1) if d == 2 else jnp.sum(valid[..., None] * m, axis=1))
    dpp = dpv = None
    if bw.deformation is not None:
        ud = jnp.stack([jnp.take_along_axis(_cell_mean(bw.deformation[a], a).reshape(nb, -1), cells, axis=1)
                        for a in range(d)], axis=-1)
        dpp, dpv = (jnp.sum(valid * jnp.sum(f * ud, axis=-1), axis=1) for f in (fp, fv))
    return BandForces(out[0], out[1], out[2], out[3], excess, dpp, dpv)


class BandForces(NamedTuple):
    """What :func:`window_surface_forces` returns, per shaped body: pressure and viscous force
    (nb, d) and moment about the body origin ((nb,) in 2D, (nb, 3) in 3D), the band cells beyond
    the static size (nb,), and the pressure and viscous power on the deformation velocity (nb,),
    ``None`` when no body deforms."""

    pressure: Any
    viscous: Any
    moment_pressure: Any
    moment_viscous: Any
    excess: Any
    deformation_power_pressure: Any = None
    deformation_power_viscous: Any = None


def _cell_mean(f, a: int):
    """Cell-centre mean of a window face field (nb, *size) along window axis ``a`` (face ``j`` the
    low face of cell ``j``; the high face of the last cell, outside the window, taken as 0)."""
    ax, n = a + 1, f.shape[a + 1]
    high = jnp.concatenate([_take(f, ax, 1, n), jnp.zeros_like(_take(f, ax, 0, 1))], axis=ax)
    return 0.5 * (f + high)
