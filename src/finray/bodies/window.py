"""Windows of static size around each body: plan on the host, placement at run time.

A body's mask is nonzero only within ``width`` cells of its shape, and its shape lies
inside the ball of radius ``R`` (the half-diagonal of its body-frame bounding box)
about the box centre ``c``, whatever its orientation. So everything a body needs on
the grid (its mask, the faces it owns, its solid velocity, its momentum, its surface
force) lives in a box of ``n = 2 (ceil(R/h) + m) + 1`` cells per axis centred on the
cell that contains ``x_c = R_k c + p_k``, with ``m = ceil(width) + 2`` cells of margin:
the smoothing band, a layer of zero mask on the window's edge and one cell for the
rounding of the centre and for distance functions that are exact only near the surface
(CUP2D/CUP3D evaluate each obstacle only in the blocks its bounding box touches, for
the same reason). All bodies share one window size, the largest, so that the per-body
work is one batched (``vmap``-ed) operation over a stacked ``(nb, *window)`` array; the
size is static (computed once on the host from ``Shape.bounds()``), the window's
position a traced integer, so a step with windows stays one pure function of the state
(``jit``, ``lax.scan``, ``grad``: the mask is the same function of the pose whichever
cells are evaluated, as long as it vanishes on the window's edge).

The surface-force routine visits only the cells of a window where a body's mask has a
nonzero gradient (its smoothed interface); their number is bounded by a static ``band``
size, estimated on the host from each body's mask at a set of orientations, sub-cell
offsets and deformation phases, with a safety factor (the coupled step reports any
excess, which the driver turns into an error).

A window larger than the grid along an axis is the whole axis. Along a bounded axis
the window is clamped into the grid. Along a periodic axis it is clamped too by
default (``wrap=False``: the cheapest, no full-grid copies; a body must then not cross
the periodic boundary, and one that reaches it shows as a nonzero mask on its window's
edge, :func:`edge_max`, which the coupled driver reports as an error); with
``wrap=True`` it wraps: full-grid arrays are extended by ``pad`` cells (their first
``pad`` layers appended) before a window is read, and window contributions are
accumulated into an extended buffer whose tail is folded back onto its head (about
three extra full-grid passes per array). Window coordinates are unwrapped (continuous
across a periodic boundary), so a body straddling it sees its own neighbourhood.

A slip face named a symmetry plane (``symmetry=("z-",)``, :func:`finray.fluid.immersed.symmetry_faces`)
may cut the bodies: each body is then the half (on the grid's side) of a body symmetric about
the plane, with its origin on it. Its window is clamped to the grid there, the window's layer on
that face is exempt from the edge check (:func:`edge_max`), and ``plan.mirror`` tells the
coupled step to complete each body's window sums with their mirror images
(:func:`finray.coupling.mirror_vectors`).
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.fluid.grid import FluidError, Grid, _take

__all__ = ["WindowPlan", "Placement", "plan_windows", "place", "cell_coords", "face_coords", "extend", "take",
           "zeros_buffer", "add_into", "select_into", "max_into", "fold_add", "fold_max", "packs", "owner_key",
           "maximum_into", "fold_maximum", "unpack_keys", "edge_max", "edge_exempt", "mirror_planes"]


@dataclasses.dataclass(frozen=True)
class WindowPlan:
    """Static windows of the shaped bodies (hashable: a static argument of the jitted chunk).

    ``size``: cells per axis of every body's window; ``half``: cells from its centre cell to
    each side (before clipping to the grid); ``outer``/``halo``: the larger windows (``halo``
    more cells on each side) from which the surface-force routine samples the fluid;
    ``centers``: body-frame centre of each body's bounding ball; ``pad``: periodic extension
    per axis (0 unless ``wrap``); ``band``: static size of each body's interface band;
    ``groups``: ranks of the shaped bodies with the same shape structure (evaluated together);
    ``mirror``: the symmetry planes ``(axis, side)`` that cut the bodies (at most one per axis).
    """

    size: tuple
    half: int
    outer: tuple
    halo: int
    centers: tuple
    pad: tuple
    wrap: tuple
    band: int
    groups: tuple
    mirror: tuple = ()

    @property
    def count(self) -> int:
        return len(self.centers)


class Placement(NamedTuple):
    """Where the windows sit at run time: ``index`` (nb, d) first cell in the (extended)
    arrays, ``start`` (nb, d) unwrapped index of the first cell (for coordinates)."""

    index: jax.Array
    start: jax.Array


def _bounding_ball(shape, where: str):
    """``(centre, radius)`` of a ball holding ``shape`` in its frame: its ``bounding_ball()``
    where it has one (tighter than the box's for circles and capsules), else the ball
    through the corners of its ``bounds()``."""
    try:
        lo, hi = shape.bounds()
    except NotImplementedError:
        raise ModelError(f"{where}: the shape has no bounds(); it cannot be given a window on the grid") from None
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo.shape != hi.shape or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(hi < lo):
        raise ModelError(f"{where}: the shape's bounds() {lo.tolist()}..{hi.tolist()} are not a finite box")
    ball = getattr(shape, "bounding_ball", None)
    if ball is None:
        return 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    c, R = ball()
    c, R = np.asarray(c, dtype=float), float(R)
    if c.shape != lo.shape or not (np.all(np.isfinite(c)) and math.isfinite(R) and R > 0):
        raise ModelError(f"{where}: the shape's bounding_ball() gives centre {c.tolist()} and radius {R}: "
                         f"expected a finite centre of {lo.size} coordinates and a positive radius")
    return c, R


def _lift_points(lift):
    from finray.fluid import immersed

    points = getattr(immersed, "lift_points", None)  # the distances the surface-force routine samples
    return tuple(points(lift)) if points is not None else tuple(lift)


def plan_windows(grid: Grid, shapes: Sequence, width: float = 1.0, lift=(2.0, 3.0),
                 names: Sequence[str] | None = None, wrap: bool = False, band_factor: float = 1.5,
                 symmetry=()) -> WindowPlan:
    """Static windows of the shaped bodies (``shapes[j] is None``: no window).

    ``width`` is the mask smoothing half-width in cells, ``lift`` the fluid-side sampling
    distances of the surface-force routine (they set the halo of the outer windows);
    ``wrap``: windows wrap around periodic axes (bodies may cross a periodic boundary);
    ``band_factor``: safety factor on the sampled size of each body's interface band;
    ``symmetry``: slip faces that are mirror planes cutting the bodies (names such as ``"z-"``
    or ``(axis, side)`` pairs; at most one per axis).
    Plans are cached on the grid, the shapes' values and the options. The plan is made on the
    host from concrete values, also when called while a caller's function is being traced
    (``jax.jit`` or ``jax.vmap`` around ``coupling.run_coupled``).
    """
    if any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tuple(shapes))):
        raise ModelError("the windows are planned from concrete shapes, and these are traced (a shape "
                         "parameter under jax.grad, jit or vmap): plan them outside from concrete shapes, "
                         "windows = plan_windows(grid, shapes), and pass windows=... to the coupled run")
    mirror = mirror_planes(grid, symmetry)
    key = _plan_key(grid, shapes, (width, tuple(lift), wrap, band_factor, mirror))
    if key in _PLANS:
        return _PLANS[key]
    with jax.ensure_compile_time_eval():
        plan = dataclasses.replace(_plan_windows(grid, shapes, width, lift, names, wrap, band_factor),
                                   mirror=mirror)
    if len(_PLANS) >= 64:
        _PLANS.pop(next(iter(_PLANS)))
    _PLANS[key] = plan
    return plan


_PLANS: dict = {}


def mirror_planes(grid: Grid, symmetry) -> tuple:
    """The symmetry planes of ``symmetry`` as sorted ``(axis, side)`` pairs, each a slip face
    (:func:`finray.fluid.immersed.symmetry_faces`), at most one per axis (two parallel mirror
    planes would make every body an infinite row of images)."""
    from finray.fluid.immersed import symmetry_faces

    try:
        faces = tuple(sorted(symmetry_faces(grid, symmetry)))
    except FluidError as exc:  # the same message, as a model error of the coupled run
        raise ModelError(str(exc)) from None
    axes = [a for a, _ in faces]
    if len(set(axes)) != len(axes):
        a = next(a for a in axes if axes.count(a) > 1)
        raise ModelError(f"symmetry planes on both {'xyz'[a]} faces: a body may be cut by one mirror plane per "
                         f"axis only")
    return faces


def _plan_key(grid: Grid, shapes, options):
    """A hashable key of the grid's geometry and the shapes' structure and concrete values."""
    leaves, tree = jax.tree_util.tree_flatten(tuple(shapes), is_leaf=lambda x: x is None)
    vals = []
    for x in leaves:
        if x is None:
            vals.append(None)
            continue
        a = np.asarray(x)
        vals.append((a.dtype.str, a.shape, a.tobytes()))
    kinds = tuple(grid.kind(a, s) for a in range(grid.ndim) for s in (0, 1))
    return (grid.shape, grid.h, grid.origin, kinds, str(grid.dtype), tree, tuple(vals), options)


def _plan_windows(grid, shapes, width, lift, names, wrap, band_factor) -> WindowPlan:
    d, h = grid.ndim, grid.h
    margin = int(math.ceil(width)) + 2
    halo = int(math.ceil(max(_lift_points(lift)))) + 2
    shaped = [j for j, s in enumerate(shapes) if s is not None]
    if not shaped:
        raise ModelError("no body has a shape: nothing to place on the grid")
    centers, halves = [], []
    for j in shaped:
        where = f"body {names[j]!r}" if names is not None else f"body {j}"
        c, R = _bounding_ball(shapes[j], where)
        if c.shape != (d,):
            raise ModelError(f"{where}: a {c.shape[0]}D shape on a {d}D grid")
        centers.append(tuple(float(x) for x in c))
        halves.append(int(math.ceil(R / h)) + margin)
    half = max(halves)
    size = tuple(min(2 * half + 1, grid.shape[a]) for a in range(d))
    outer = tuple(min(2 * (half + halo) + 1, grid.shape[a]) for a in range(d))
    wraps = tuple(bool(wrap) and grid.is_periodic(a) for a in range(d))
    pad = tuple(min(outer[a] + 1, grid.shape[a]) if wraps[a] else 0 for a in range(d))
    groups: dict = {}
    for k, j in enumerate(shaped):
        leaves, tree = jax.tree_util.tree_flatten(shapes[j])
        groups.setdefault((tree, tuple(np.shape(x) for x in leaves)), []).append(k)
    # each body's band is counted in its own window (its ball plus the margin holds all of it):
    # the same count as in the shared, largest window, at a fraction of the points for small bodies
    most = max(_band_cells(shapes[j], grid, np.asarray(c), hk, width) for j, c, hk in zip(shaped, centers, halves))
    band = int(min(np.prod(size), math.ceil(band_factor * most) + 32))
    return WindowPlan(size, half, outer, halo, tuple(centers), pad, wraps, band,
                      tuple(tuple(g) for g in groups.values()))


def _rotations(d: int) -> np.ndarray:
    """Orientations at which a body's band is sampled: 2D every pi/16 over a quarter turn (the
    grid's symmetry); 3D the identity, quarter-diagonal turns about each axis and two generic."""
    if d == 2:
        a = np.arange(8) * np.pi / 16
        return np.stack([np.stack([np.cos(a), -np.sin(a)], -1), np.stack([np.sin(a), np.cos(a)], -1)], -2)

    def rot(axis, ang):
        c, s = np.cos(ang), np.sin(ang)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R = np.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R

    Rs = [np.eye(3)] + [rot(a, np.pi / 4) for a in range(3)]
    Rs += [rot(0, 0.3) @ rot(1, 0.7) @ rot(2, 1.1), rot(2, 2.0) @ rot(0, 0.9) @ rot(1, 0.4)]
    return np.stack(Rs)


def _band_cells(shape, grid: Grid, c, half: int, width: float) -> int:
    """Largest number of cells with a positive mask and a nonzero mask gradient of ``shape`` in
    a window of ``2 half + 1`` cells, over sampled orientations, sub-cell offsets and (for a
    shape with a rate ``omega``) four phases of its deformation."""
    d = grid.ndim
    omega = getattr(shape, "omega", None)
    times = [0.0] if omega is None else list(np.arange(4) * 0.5 * np.pi / float(omega))
    offs = np.array([[0.0] * d, [0.25] * d, [0.5] * d])
    counts = _band_counts(shape, jnp.asarray(_rotations(d), grid.dtype), jnp.asarray(offs, grid.dtype),
                          jnp.asarray(times, grid.dtype), jnp.asarray(c, grid.dtype), 2 * half + 1, grid.h, width)
    return int(np.max(np.asarray(counts)))


@partial(jax.jit, static_argnames=("n", "h", "width"))
def _band_counts(shape, rots, offs, times, c, n: int, h: float, width: float):
    from finray.bodies.raster import _sdf
    from finray.fluid.immersed import mask_from_sdf

    d = c.shape[0]
    j = (jnp.arange(n, dtype=c.dtype) - n // 2) * h
    X = jnp.stack(jnp.meshgrid(*[j] * d, indexing="ij"), axis=-1)

    def count(R, off, t):
        q = (X + off * h) @ R + c  # body frame: R^T (x - p), the window centred on the box centre
        chi = mask_from_sdf(_sdf(shape, q, t), h, width)
        g = 0.0
        for a in range(d):  # |central difference| along each axis, 0 on the window's edge layers
            m = chi.shape[a]
            diff = jnp.abs(_take(chi, a, 2, m) - _take(chi, a, 0, m - 2))
            g = g + jnp.pad(diff, [(1, 1) if b == a else (0, 0) for b in range(d)])
        return jnp.sum((chi > 0) & (g > 0))

    # the orientations one after another (lax.map), the offsets and phases of each together: a
    # batch of all the samples would hold 72 windows of n^d points at once in 3D
    per_rotation = jax.vmap(jax.vmap(count, (None, None, 0)), (None, 0, None))
    return jax.lax.map(lambda R: per_rotation(R, offs, times), rots)


def place(grid: Grid, plan: WindowPlan, poses, outer: bool = False) -> Placement:
    """Placement of the (inner or ``outer``) windows of bodies at ``poses`` (nb, d+1, d+1),
    grid coordinates. An outer window is also read on the faces, one more along each axis,
    so along a periodic axis it is not wrapped and not whole it stops one cell short."""
    d = grid.ndim
    size, half = (plan.outer, plan.half + plan.halo) if outer else (plan.size, plan.half)
    poses = jnp.asarray(poses)
    c = jnp.asarray(plan.centers, poses.dtype)
    xc = jnp.einsum("kij,kj->ki", poses[:, :d, :d], c) + poses[:, :d, d]
    ic = (xc - jnp.asarray(grid.origin, poses.dtype)) / grid.h - 0.5
    centre = jax.lax.stop_gradient(jnp.round(ic)).astype(jnp.int32)
    index, start = [], []
    for a in range(d):
        n, N = size[a], grid.shape[a]
        s = centre[:, a] - (half if n > 2 * half else n // 2)
        if plan.wrap[a]:
            index.append(jnp.mod(s, N))
            start.append(s)
        else:
            short = 1 if outer and grid.is_periodic(a) and n < N else 0
            s = jnp.clip(s, 0, N - n - short)
            index.append(s)
            start.append(s)
    return Placement(jnp.stack(index, -1), jnp.stack(start, -1))


def _coord(grid: Grid, a: int, start, n: int, staggered: bool, dtype):
    off = 0.0 if staggered else 0.5
    i = start[:, None].astype(dtype) + jnp.arange(n, dtype=dtype)[None] + off
    x = grid.origin[a] + grid.h * i
    shape = [-1] + [1] * grid.ndim
    shape[1 + a] = n
    return x.reshape(shape)


def cell_coords(grid: Grid, size, pl: Placement, dtype=None):
    """Cell-centre coordinates of the windows, one array per axis broadcastable to (nb, *size)."""
    dtype = dtype or grid.dtype
    return tuple(_coord(grid, a, pl.start[:, a], size[a], False, dtype) for a in range(grid.ndim))


def face_coords(grid: Grid, size, pl: Placement, axis: int, dtype=None):
    """Coordinates of the windows' ``axis``-faces (face ``j`` is the low face of cell ``j``)."""
    dtype = dtype or grid.dtype
    return tuple(_coord(grid, a, pl.start[:, a], size[a], a == axis, dtype) for a in range(grid.ndim))


def extend(x, grid: Grid, plan: WindowPlan):
    """Append the first ``pad`` layers of a full-grid array (cells or faces) along periodic axes."""
    for a in range(grid.ndim):
        if plan.pad[a]:
            x = jnp.concatenate([x, _take(x, a, 0, plan.pad[a])], axis=a)
    return x


def take(x_ext, size, pl: Placement):
    """The windows (nb, *size) of an extended array (:func:`extend`)."""
    return jax.vmap(lambda i: jax.lax.dynamic_slice(x_ext, tuple(i), tuple(size)))(pl.index)


def zeros_buffer(shape, grid: Grid, plan: WindowPlan, dtype, channels: int | None = None, fill=0):
    """An extended accumulation buffer for a full-grid array of ``shape`` (``channels``: a
    leading axis, 2 for the (value, owner) buffers of :func:`max_into`), filled with ``fill``: a
    zero, or for :func:`owner_key` buffers any key of value 0 (below 2**32)."""
    ext = tuple(n + plan.pad[a] for a, n in enumerate(shape))
    return jnp.full(ext if channels is None else (channels,) + ext, fill, dtype)


def add_into(buf, w, index):
    """``buf[window at index] += w``."""
    idx = tuple(index)
    return jax.lax.dynamic_update_slice(buf, jax.lax.dynamic_slice(buf, idx, w.shape) + w, idx)


def select_into(buf, where, w, index):
    """``buf[window at index] = where(where, w, buf[window])``."""
    idx = tuple(index)
    return jax.lax.dynamic_update_slice(buf, jnp.where(where, w, jax.lax.dynamic_slice(buf, idx, w.shape)), idx)


def max_into(buf, w, k: int, index):
    """Pointwise maximum with ownership into ``buf`` = (value, owner) stacked on a leading axis:
    where ``w`` exceeds the value, take it and owner ``k`` (stored as a float).

    Bodies are added in increasing ``k``, so ties keep the lower index (``argmax``'s rule).
    One buffer for both, so that each update is done in place.
    """
    idx = (jnp.zeros((), index.dtype),) + tuple(index)
    cur = jax.lax.dynamic_slice(buf, idx, (2,) + w.shape)
    new = w > cur[0]
    upd = jnp.stack([jnp.where(new, w, cur[0]), jnp.where(new, jnp.asarray(k, buf.dtype), cur[1])])
    return jax.lax.dynamic_update_slice(buf, upd, idx)


def _fold(buf, shape, grid: Grid, combine):
    """Fold the periodic tails of an extended buffer onto its head with ``combine``."""
    for a in range(grid.ndim):
        N = shape[a]
        if buf.shape[a] == N:
            continue
        head, tail = _take(buf, a, 0, N), _take(buf, a, N, None)
        P = tail.shape[a]
        buf = jax.lax.dynamic_update_slice(head, combine(_take(head, a, 0, P), tail), (0,) * buf.ndim)
    return buf


def fold_add(buf, shape, grid: Grid):
    """Fold the periodic tails of an extended buffer back onto the array of ``shape``."""
    return _fold(buf, shape, grid, jnp.add)


def packs(dtype) -> bool:
    """Whether a mask of ``dtype`` and its owner pack into one int64 key (:func:`owner_key`):
    float32 masks do."""
    return jnp.dtype(dtype) == jnp.float32


def owner_key(w, k, nb: int):
    """int64 keys of a float32 window ``w >= 0`` of body ``k`` (of ``nb``; an int or an array
    that broadcasts against ``w``) that order as (value, then lower owner): the value's bits in
    the high word (non-negative floats order as their bit patterns), ``nb - 1 - k`` in the low
    word; 0 (value 0, owner 0) where ``w <= 0``.

    The maximum of keys (:func:`maximum_into`) is then :func:`max_into`'s (value, owner)
    update as one ``maximum`` (the two-channel update compares, selects and stacks), and a body
    owns a cell exactly where the union's key is its own."""
    bits = jax.lax.bitcast_convert_type(w.astype(jnp.float32), jnp.int32).astype(jnp.int64)
    return jnp.where(w > 0, (bits << 32) | (nb - 1 - jnp.asarray(k, jnp.int64)), jnp.zeros((), jnp.int64))


def maximum_into(buf, w, index):
    """``buf[window at index] = max(buf[window], w)`` (mask values, or int64 keys of
    :func:`owner_key`)."""
    idx = tuple(index)
    return jax.lax.dynamic_update_slice(buf, jnp.maximum(jax.lax.dynamic_slice(buf, idx, w.shape), w), idx)


def fold_maximum(buf, shape, grid: Grid):
    """:func:`fold_add` for a :func:`maximum_into` buffer, with ``maximum``."""
    return _fold(buf, shape, grid, jnp.maximum)


def unpack_keys(keys, nb: int):
    """``(value, owner)`` of keys (:func:`owner_key`): a float32 value and an int32 owner, 0
    where the value is 0 (as :func:`fold_max` gives them)."""
    hi = (keys >> 32).astype(jnp.int32)
    owner = jnp.where(hi > 0, nb - 1 - (keys & 0xFFFFFFFF), 0).astype(jnp.int32)
    return jax.lax.bitcast_convert_type(hi, jnp.float32), owner


def fold_max(buf, shape, grid: Grid):
    """:func:`fold_add` for a (value, owner) buffer (:func:`max_into`): lexicographic maximum
    (larger value, then lower owner), so the result is the ``max``/``argmax`` over bodies
    whatever the order. Returns ``(value, owner)`` with an integer owner."""
    for a in range(grid.ndim):
        N = shape[a]
        if buf.shape[a + 1] == N:
            continue
        head, tail = _take(buf, a + 1, 0, N), _take(buf, a + 1, N, None)
        P = tail.shape[a + 1]
        h0 = _take(head, a + 1, 0, P)
        new = (tail[0] > h0[0]) | ((tail[0] == h0[0]) & (tail[1] < h0[1]))
        buf = jax.lax.dynamic_update_slice(head, jnp.where(new[None], tail, h0), (0,) * buf.ndim)
    return buf[0], buf[1].astype(jnp.int32)


def edge_max(w, exempt=None):
    """Largest value on the boundary layer of each window, (nb,) from (nb, *size) (0 when the
    body fits in its window). ``exempt`` (nb, d, 2) bool: window faces left out (a window's layer
    on a symmetry plane that cuts the body, :func:`edge_exempt`)."""
    m = jnp.zeros(w.shape[:1], w.dtype)
    axes = tuple(range(1, w.ndim))
    for a in axes:
        n = w.shape[a]
        for side, layer in enumerate((_take(w, a, 0, 1), _take(w, a, n - 1, n))):
            v = jnp.max(layer, axis=axes)
            if exempt is not None:
                v = jnp.where(exempt[:, a - 1, side], jnp.zeros((), w.dtype), v)
            m = jnp.maximum(m, v)
    return m


def edge_exempt(grid: Grid, plan: WindowPlan, pl: Placement):
    """(nb, d, 2) bool: the window faces that lie on one of ``plan.mirror``'s planes (the window
    clamped against it), or ``None`` without mirror planes."""
    if not plan.mirror:
        return None
    nb, d = pl.index.shape
    ex = [[jnp.zeros((nb,), bool), jnp.zeros((nb,), bool)] for _ in range(d)]
    for a, side in plan.mirror:
        ex[a][side] = pl.index[:, a] == (0 if side == 0 else grid.shape[a] - plan.size[a])
    return jnp.stack([jnp.stack(e, -1) for e in ex], 1)
