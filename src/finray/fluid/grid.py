"""Uniform staggered (MAC) grid, boundary conditions and the discrete operators.

Layout (Harlow & Welch 1965; the same as WaterLily.jl and JAX-CFD's staggered grid):

* cell ``i`` (multi-index) has its centre at ``origin + (i + 1/2) h``; pressure, masks and
  all scalar diagnostics live there;
* the velocity component ``u_a`` lives on the faces normal to axis ``a``.  Along axis ``a`` it has
  ``N_a + 1`` entries (faces ``0..N_a``, both boundary faces included) when the axis is bounded and
  ``N_a`` entries (face ``i`` between cells ``i-1`` and ``i``, wrapping) when it is periodic; along the
  other axes it has ``N_b`` entries (cell-centred).

A velocity field is a tuple ``(u_x, u_y[, u_z])`` of such arrays.  The operators below are pure JAX
functions of arrays and a :class:`Grid`; the grid's static data (shape, spacing, boundary kinds) is
pytree auxiliary data, boundary *values* (wall/inflow velocities) are pytree leaves, so a gradient can
be taken with respect to an inflow speed.

Boundary conditions, per face (``x-``, ``x+``, ``y-`` ...):

=============  ============================================  ===================
kind           velocity                                      pressure
=============  ============================================  ===================
``periodic``   periodic (both faces of the axis)              periodic (FFT)
``noslip``     u = wall velocity (normal part must be 0)      Neumann (DCT)
``slip``       u_n = 0, d(u_t)/dn = 0                         Neumann (DCT)
``inflow``     u = given velocity, optionally ``profile(t)``  Neumann (DCT)
``outflow``    du/dt + U_c du/dn = 0 (convective), p = 0      Dirichlet (DST)
=============  ============================================  ===================

All boundary velocities are *lab-frame* velocities (methods.md 4.4).
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import FinrayError

__all__ = [
    "FluidError",
    "BC",
    "BC_KINDS",
    "Grid",
    "periodic",
    "noslip",
    "slip",
    "inflow",
    "outflow",
    "divergence",
    "gradient",
    "laplacian",
    "pad_component",
    "face_average",
    "cell_average",
]

BC_KINDS = ("periodic", "noslip", "slip", "inflow", "outflow")
#: pressure boundary type for each velocity boundary kind (Schumann & Sweet 1988)
PRESSURE_BC = {"periodic": "periodic", "noslip": "neumann", "slip": "neumann",
               "inflow": "neumann", "outflow": "dirichlet"}
AXES = "xyz"


class FluidError(FinrayError, ValueError):
    """Bad input to the fluid solver (grid, boundary conditions, parameters, bodies)."""


def face_name(axis: int, side: int) -> str:
    return f"{AXES[axis]}{'-+'[side]}"


@jax.tree_util.register_pytree_node_class
class BC:
    """Boundary condition of one face.

    ``kind`` is one of :data:`BC_KINDS`.  ``velocity`` is the lab-frame velocity vector of the face
    (wall velocity for ``noslip``, inflow velocity for ``inflow``; ignored otherwise); ``profile``
    (inflow and walls) is an optional function ``t -> velocity vector`` that replaces ``velocity`` for a
    time-dependent boundary (a ramp, an oscillation).
    """

    def __init__(self, kind: str, velocity=None, profile: Callable | None = None):
        if not isinstance(kind, str):
            raise FluidError(f"boundary condition kind must be a string, got {kind!r}")
        self.kind = kind
        self.velocity = velocity
        self.profile = profile

    def tree_flatten(self):
        return (self.velocity,), (self.kind, self.profile)

    @classmethod
    def tree_unflatten(cls, aux, children):
        obj = object.__new__(cls)
        obj.kind, obj.profile = aux
        (obj.velocity,) = children
        return obj

    def value(self, t, ndim: int, dtype) -> jax.Array:
        """Lab-frame boundary velocity at time ``t`` as an array of shape ``(ndim,)``."""
        if self.profile is not None:
            v = jnp.asarray(self.profile(t), dtype=dtype)
        elif self.velocity is None:
            v = jnp.zeros((ndim,), dtype)
        else:
            v = jnp.asarray(self.velocity, dtype=dtype)
        return jnp.broadcast_to(v, (ndim,))

    def __repr__(self):
        return f"BC({self.kind!r}, velocity={self.velocity!r}, profile={self.profile!r})"


def periodic() -> BC:
    return BC("periodic")


def noslip(velocity=None, profile=None) -> BC:
    """No-slip wall, optionally moving tangentially (a lid) with ``velocity`` or ``profile(t)``."""
    return BC("noslip", velocity, profile)


def slip() -> BC:
    return BC("slip")


def inflow(velocity, profile=None) -> BC:
    """Prescribed velocity ``velocity`` (or ``profile(t)``) on the face."""
    return BC("inflow", velocity, profile)


def outflow() -> BC:
    """Convective outflow with p = 0 on the face."""
    return BC("outflow")


def _as_bc(spec, face: str) -> BC:
    if isinstance(spec, BC):
        bc = spec
    elif isinstance(spec, str):
        bc = BC(spec)
    else:
        raise FluidError(f"boundary condition of face {face} must be a BC or a name, got {spec!r}")
    if bc.kind not in BC_KINDS:
        raise FluidError(
            f"unknown boundary condition {bc.kind!r} on face {face}; valid kinds are "
            + ", ".join(BC_KINDS))
    if bc.kind == "inflow" and bc.velocity is None and bc.profile is None:
        raise FluidError(f"inflow boundary on face {face} needs a velocity or a profile")
    return bc


@jax.tree_util.register_pytree_node_class
class Grid:
    """A uniform MAC grid: ``shape`` cells of spacing ``h`` from ``origin``, per-face BCs.

    ``bcs`` is a sequence with one ``(low, high)`` pair per axis; each entry a :class:`BC` or a kind
    name.  ``dtype`` is the floating type of the fields built on this grid (float32 by default).
    """

    def __init__(self, shape: Sequence[int], h: float, bcs, origin=None, dtype=jnp.float32):
        shape = tuple(int(n) for n in shape)
        if len(shape) not in (2, 3):
            raise FluidError(f"grid must be 2D or 3D, got shape {shape}")
        if any(n < 4 for n in shape):
            raise FluidError(f"grid needs at least 4 cells per axis, got shape {shape}")
        if not (np.isfinite(h) and h > 0):
            raise FluidError(f"grid spacing h must be positive and finite, got {h}")
        d = len(shape)
        if len(bcs) != d:
            raise FluidError(f"need one (low, high) boundary pair per axis ({d}), got {len(bcs)}")
        pairs = []
        for a, pair in enumerate(bcs):
            if isinstance(pair, (str, BC)):
                pair = (pair, pair)
            if len(pair) != 2:
                raise FluidError(f"axis {AXES[a]}: need a (low, high) pair, got {pair!r}")
            lo, hi = (_as_bc(s, face_name(a, k)) for k, s in enumerate(pair))
            if (lo.kind == "periodic") != (hi.kind == "periodic"):
                raise FluidError(
                    f"axis {AXES[a]}: 'periodic' must be set on both faces {face_name(a, 0)} and "
                    f"{face_name(a, 1)}, got {lo.kind!r} and {hi.kind!r}")
            for k, bc in enumerate((lo, hi)):
                _check_wall(bc, a, face_name(a, k), d)
            pairs.append((lo, hi))
        self.shape = shape
        self.h = float(h)
        self.origin = tuple(float(o) for o in (origin if origin is not None else (0.0,) * d))
        if len(self.origin) != d:
            raise FluidError(f"origin must have {d} entries, got {origin!r}")
        self.bcs = tuple(pairs)
        self.dtype = jnp.dtype(dtype)
        if self.dtype not in (jnp.dtype(jnp.float32), jnp.dtype(jnp.float64)):
            raise FluidError(f"grid dtype must be float32 or float64, got {self.dtype}")

    # -- pytree: BC values are leaves, everything else static -----------------------------
    def tree_flatten(self):
        return (self.bcs,), (self.shape, self.h, self.origin, self.dtype)

    @classmethod
    def tree_unflatten(cls, aux, children):
        obj = object.__new__(cls)
        obj.shape, obj.h, obj.origin, obj.dtype = aux
        (obj.bcs,) = children
        return obj

    # -- static queries ---------------------------------------------------------------------
    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def ncells(self) -> int:
        return int(np.prod(self.shape))

    @property
    def extent(self) -> tuple[float, ...]:
        return tuple(n * self.h for n in self.shape)

    def kind(self, axis: int, side: int) -> str:
        return self.bcs[axis][side].kind

    def is_periodic(self, axis: int) -> bool:
        return self.bcs[axis][0].kind == "periodic"

    def pressure_bc(self, axis: int) -> tuple[str, str]:
        return tuple(PRESSURE_BC[bc.kind] for bc in self.bcs[axis])

    @property
    def pressure_singular(self) -> bool:
        """True when no face carries p = 0 (the Laplacian has the constants as null space)."""
        return all("dirichlet" not in self.pressure_bc(a) for a in range(self.ndim))

    def face_shape(self, axis: int) -> tuple[int, ...]:
        s = list(self.shape)
        if not self.is_periodic(axis):
            s[axis] += 1
        return tuple(s)

    def coords(self, axis: int, staggered: bool = False) -> np.ndarray:
        """1D coordinates along ``axis``: cell centres, or face positions (``staggered``)."""
        n = self.shape[axis]
        if staggered:
            m = n if self.is_periodic(axis) else n + 1
            return self.origin[axis] + self.h * np.arange(m)
        return self.origin[axis] + self.h * (np.arange(n) + 0.5)

    def cell_centers(self) -> tuple[jax.Array, ...]:
        """Coordinates of the cell centres, one broadcast array per axis."""
        return tuple(jnp.asarray(c, self.dtype) for c in
                     np.meshgrid(*[self.coords(a) for a in range(self.ndim)], indexing="ij"))

    def face_centers(self, axis: int) -> tuple[jax.Array, ...]:
        """Coordinates of the centres of the faces normal to ``axis`` (where ``u_axis`` lives)."""
        cs = [self.coords(b, staggered=(b == axis)) for b in range(self.ndim)]
        return tuple(jnp.asarray(c, self.dtype) for c in np.meshgrid(*cs, indexing="ij"))

    def zeros_velocity(self) -> tuple[jax.Array, ...]:
        return tuple(jnp.zeros(self.face_shape(a), self.dtype) for a in range(self.ndim))

    def velocity_from_function(self, f: Callable) -> tuple[jax.Array, ...]:
        """Sample ``f(*x) -> tuple of components`` on the faces (component ``a`` on ``a``-faces)."""
        return tuple(jnp.asarray(f(*self.face_centers(a))[a], self.dtype) for a in range(self.ndim))

    def bc_value(self, axis: int, side: int, t) -> jax.Array:
        return self.bcs[axis][side].value(t, self.ndim, self.dtype)

    def __repr__(self):
        kinds = ", ".join(f"{face_name(a, s)}={self.kind(a, s)}"
                          for a in range(self.ndim) for s in (0, 1))
        return f"Grid(shape={self.shape}, h={self.h}, origin={self.origin}, {kinds}, dtype={self.dtype})"


def _check_wall(bc: BC, axis: int, face: str, d: int) -> None:
    if bc.kind in ("periodic", "slip", "outflow") and (bc.velocity is not None or bc.profile is not None):
        raise FluidError(f"face {face}: a {bc.kind!r} boundary takes no velocity")
    if bc.kind == "noslip" and bc.velocity is not None and not isinstance(bc.velocity, jax.core.Tracer):
        v = np.broadcast_to(np.asarray(bc.velocity, dtype=float), (d,))
        if v[axis] != 0.0:
            raise FluidError(f"face {face}: a no-slip wall cannot move normal to itself "
                             f"(velocity {tuple(v)}); use 'inflow' for a through-flow")


# ----------------------------------------------------------------------------------------------
# ghost cells
# ----------------------------------------------------------------------------------------------

def _take(x, axis, start, stop, step=1):
    idx = [slice(None)] * x.ndim
    idx[axis] = slice(start, stop, step)
    return x[tuple(idx)]


def pad_component(u: jax.Array, comp: int, axis: int, grid: Grid, t, ng: int = 2) -> jax.Array:
    """Pad velocity component ``u = u_comp`` with ``ng`` ghost layers on both ends of ``axis``.

    Ghost values (standard MAC treatment, e.g. Ferziger & Peric ch. 8):

    * periodic: wrap;
    * ``axis == comp`` (normal component, boundary faces stored): odd reflection about the boundary
      face for walls/inflow (``u_{-k} = 2 u_0 - u_k``), zero gradient for outflow;
    * ``axis != comp`` (tangential, cell-centred): Dirichlet mirror ``2 U - u`` for no-slip and
      inflow (``U`` the boundary velocity), even mirror for slip, zero gradient for outflow.
    """
    if grid.is_periodic(axis):
        return jnp.concatenate([_take(u, axis, -ng, None), u, _take(u, axis, 0, ng)], axis=axis)
    parts = []
    n = u.shape[axis]
    for side in (0, 1):
        kind = grid.kind(axis, side)
        edge = _take(u, axis, 0, 1) if side == 0 else _take(u, axis, n - 1, n)
        if kind == "outflow":  # zero gradient, both components
            g = jnp.concatenate([edge] * ng, axis=axis)
        elif comp == axis:  # odd reflection about the boundary face
            inner = _take(u, axis, 1, ng + 1) if side == 0 else _take(u, axis, n - 1 - ng, n - 1)
            g = 2 * edge - jnp.flip(inner, axis=axis)
        else:  # mirror about the face half a cell away
            inner = _take(u, axis, 0, ng) if side == 0 else _take(u, axis, n - ng, n)
            inner = jnp.flip(inner, axis=axis)
            if kind in ("noslip", "inflow"):
                wall = grid.bc_value(axis, side, t)[comp].astype(u.dtype)
                g = 2 * wall - inner
            else:  # slip
                g = inner
        parts.append(g)
    return jnp.concatenate([parts[0], u, parts[1]], axis=axis)


# ----------------------------------------------------------------------------------------------
# operators
# ----------------------------------------------------------------------------------------------

def divergence(u: Sequence[jax.Array], grid: Grid) -> jax.Array:
    """Discrete divergence of face velocities at cell centres, sum_a (u_a[i+1] - u_a[i]) / h."""
    out = 0.0
    for a, ua in enumerate(u):
        if grid.is_periodic(a):
            out = out + (jnp.roll(ua, -1, axis=a) - ua)
        else:
            out = out + (_take(ua, a, 1, None) - _take(ua, a, 0, -1))
    return out / jnp.asarray(grid.h, u[0].dtype)


def gradient(p: jax.Array, grid: Grid) -> tuple[jax.Array, ...]:
    """Gradient of cell-centred ``p`` on the faces, with the pressure BCs of the grid.

    Neumann faces (walls, inflow) get a zero gradient (their velocity is prescribed); Dirichlet
    faces (outflow, p = 0 on the face) get ``(0 - p_cell) / (h/2)`` with the sign of the outward
    normal, i.e. the ghost value ``-p`` of the cell-centred DST-II basis (methods.md 4.1).
    """
    h = jnp.asarray(grid.h, p.dtype)
    out = []
    for a in range(grid.ndim):
        if grid.is_periodic(a):
            out.append((p - jnp.roll(p, 1, axis=a)) / h)
            continue
        inner = _take(p, a, 1, None) - _take(p, a, 0, -1)
        lo_t, hi_t = grid.pressure_bc(a)
        lo = 2 * _take(p, a, 0, 1) if lo_t == "dirichlet" else jnp.zeros_like(_take(p, a, 0, 1))
        n = p.shape[a]
        hi = -2 * _take(p, a, n - 1, n) if hi_t == "dirichlet" else jnp.zeros_like(_take(p, a, 0, 1))
        out.append(jnp.concatenate([lo, inner, hi], axis=a) / h)
    return tuple(out)


def laplacian(p: jax.Array, grid: Grid) -> jax.Array:
    """Compact MAC Laplacian ``div(grad p)`` with the grid's pressure boundary conditions."""
    return divergence(gradient(p, grid), grid)


def face_average(c: jax.Array, axis: int, grid: Grid) -> jax.Array:
    """Average a cell-centred field to the faces normal to ``axis`` (boundary faces: adjacent cell)."""
    if grid.is_periodic(axis):
        return 0.5 * (c + jnp.roll(c, 1, axis=axis))
    n = c.shape[axis]
    ext = jnp.concatenate([_take(c, axis, 0, 1), c, _take(c, axis, n - 1, n)], axis=axis)
    return 0.5 * (_take(ext, axis, 0, -1) + _take(ext, axis, 1, None))


def cell_average(ua: jax.Array, axis: int, grid: Grid) -> jax.Array:
    """Average face component ``u_axis`` to cell centres."""
    if grid.is_periodic(axis):
        return 0.5 * (ua + jnp.roll(ua, -1, axis=axis))
    return 0.5 * (_take(ua, axis, 0, -1) + _take(ua, axis, 1, None))
