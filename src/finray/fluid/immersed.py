"""Immersed bodies: smoothed masks, Brinkman penalisation, divergence source, body forces.

A body is data: a smoothed mask ``chi`` at cell centres (1 inside, 0 outside), a solid velocity
field ``u_s`` on the faces (rigid motion plus any deformation velocity, which need not be
divergence-free) and a reference point for moments.  Several bodies are stacked along a leading
axis (:class:`Bodies`); the solver uses the *union* mask (pointwise maximum) and gives each cell or
face to the body with the largest mask there (CUP2D ownership rule, methods.md 2.2).

References: Angot, Bruneau & Fabrie 1999 (penalisation); Gazzola et al. 2011, J. Comput. Phys. 230,
7093 (implicit penalisation, ``-chi div u_s`` in the Poisson source); methods.md 3.1 (surface-stress
force on the smoothed interface), 3.2 (momentum exchange) and 4.2 (compatibility correction).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.ndimage import map_coordinates

from finray.fluid.grid import FluidError, Grid, _take, cell_average, divergence, face_average

__all__ = [
    "Bodies", "Forces", "mask_from_sdf", "rigid_velocity", "make_bodies", "validate_bodies", "symmetry_faces",
    "continue_across_slip_faces", "odd_factor",
    "union", "penalize", "divergence_source", "surface_forces", "lift_points", "extrapolation_weights", "extrapolate_to_surface",
    "LIFT_ORIGINS", "surface_distance", "lift_offset",
    "penalty_forces",
]


class Bodies(NamedTuple):
    """Stacked bodies: ``chi`` (nb, *cells), ``velocity`` tuple of (nb, *face_shape(a)), ``center`` (nb, d)."""

    chi: jax.Array
    velocity: tuple
    center: jax.Array

    @property
    def count(self) -> int:
        return self.chi.shape[0]


class Forces(NamedTuple):
    """Per-body hydrodynamic force (nb, d) and moment ((nb,) in 2D, (nb, 3) in 3D) on each body.

    ``pressure``/``viscous``: surface-stress integral on the smoothed interface (methods.md 3.1);
    ``penalty``: penalisation momentum exchange (3.2), the total force, as a cross-check.
    """

    pressure: jax.Array
    viscous: jax.Array
    penalty: jax.Array
    moment_pressure: jax.Array
    moment_viscous: jax.Array
    moment_penalty: jax.Array

    @property
    def total(self):
        return self.pressure + self.viscous


def _mollified_heaviside(s):
    """``(1 + s + sin(pi s)/pi)/2`` on ``s`` in ``[-1, 1]``: the mollified Heaviside of
    :func:`mask_from_sdf` in units of its half-width."""
    return 0.5 * (1.0 + s + jnp.sin(np.pi * s) / np.pi)


def mask_from_sdf(sdf, h: float, width: float = 1.0, dtype=None, shift: float = 0.0):
    """Smoothed Heaviside of a signed distance (negative inside): ``chi = 1 - H_eps(sdf + shift h)``.

    ``H_eps(s) = 0`` for ``s < -eps``, ``1`` for ``s > eps`` and
    ``(1 + s/eps + sin(pi s / eps)/pi)/2`` between, with ``eps = width * h``: the mollified
    Heaviside of Peskin (2002, Acta Numerica) / Towers (2009), a transition over ``2 width`` cells.
    ``shift > 0`` moves the transition inward by ``shift`` cells.
    """
    sdf = jnp.asarray(sdf, dtype) + shift * h
    eps = width * h
    s = jnp.clip(sdf / eps, -1.0, 1.0)
    return 1.0 - _mollified_heaviside(s)


def rigid_velocity(grid: Grid, center, velocity, omega=None):
    """Rigid-body velocity ``U + Omega x (x - c)`` sampled on the faces (a face-velocity tuple).

    ``omega`` is a scalar in 2D, a 3-vector in 3D.
    """
    dt = grid.dtype
    c = jnp.asarray(center, dt)
    U = jnp.broadcast_to(jnp.asarray(velocity, dt), (grid.ndim,))
    out = []
    for a in range(grid.ndim):
        x = grid.face_centers(a)
        r = [x[b] - c[b] for b in range(grid.ndim)]
        ua = jnp.full(grid.face_shape(a), U[a], dt)
        if omega is not None:
            w = jnp.asarray(omega, dt)
            if grid.ndim == 2:
                ua = ua + (-w * r[1] if a == 0 else w * r[0])
            else:
                b, e = (a + 1) % 3, (a + 2) % 3
                ua = ua + w[b] * r[e] - w[e] * r[b]
        out.append(ua)
    return tuple(out)


def make_bodies(grid: Grid, chis, velocities, centers) -> Bodies:
    """Stack per-body masks (cells), face velocity tuples and moment reference points."""
    dt = grid.dtype
    chi = jnp.stack([jnp.asarray(c, dt) for c in chis])
    vel = tuple(jnp.stack([jnp.asarray(v[a], dt) for v in velocities]) for a in range(grid.ndim))
    return Bodies(chi, vel, jnp.asarray(np.asarray(centers, dtype=float), dt).reshape(len(chis), grid.ndim))


def symmetry_faces(grid: Grid, symmetry) -> frozenset:
    """The faces named in ``symmetry`` as ``(axis, side)`` pairs, each checked to be a slip face.

    A face is named ``"y-"`` (axis letter, then ``-`` for the low end or ``+`` for the high end) or
    given as ``(axis, side)``.  A slip face is a mirror plane of the discrete flow: its ghost
    values are the even (tangential) and odd (normal) reflections of the interior
    (:func:`finray.fluid.grid.pad_component`), its pressure is Neumann.  A body cut by such a plane
    is half of a body symmetric about it, and the flow computed is the symmetric flow about the
    whole body.
    """
    out = set()
    for f in symmetry:
        if isinstance(f, str):
            if len(f) != 2 or f[0] not in "xyz"[:grid.ndim] or f[1] not in "-+":
                raise FluidError(f"symmetry face {f!r} is not one of "
                                 f"{', '.join(a + s for a in 'xyz'[:grid.ndim] for s in '-+')}")
            f = ("xyz".index(f[0]), 0 if f[1] == "-" else 1)
        a, side = int(f[0]), int(f[1])
        if not (0 <= a < grid.ndim and side in (0, 1)):
            raise FluidError(f"symmetry face {f!r}: axis must be in 0..{grid.ndim - 1} and side 0 or 1")
        if grid.kind(a, side) != "slip":
            raise FluidError(f"symmetry face {'xyz'[a]}{'-+'[side]} must be a slip wall (a mirror plane), "
                             f"got {grid.kind(a, side)!r}")
        out.add((a, side))
    return frozenset(out)


def validate_bodies(grid: Grid, bodies: Bodies, min_cells: float = 1.0, names=None, symmetry=()) -> None:
    """Host-side checks: right shapes, mask in [0, 1], body inside the domain and resolved.

    ``names`` (one per body) name the bodies in the messages; by default their indices.

    A body must not touch a non-periodic boundary (its mask must vanish in the outermost cell
    layer) other than the slip faces named in ``symmetry`` (:func:`symmetry_faces`), must have
    cells with ``chi >= 1/2`` and a thickness ``2 V / S`` (the thickness of a plate, the radius of
    a disk) of at least ``min_cells`` cells, ``S`` estimated from the band.
    """
    mirrors = symmetry_faces(grid, symmetry)
    chi = np.asarray(bodies.chi)
    if chi.ndim != grid.ndim + 1 or chi.shape[1:] != grid.shape:
        raise FluidError(f"body masks must have shape (nbodies, *{grid.shape}), got {chi.shape}")
    for a in range(grid.ndim):
        want = (chi.shape[0],) + grid.face_shape(a)
        if tuple(bodies.velocity[a].shape) != want:
            raise FluidError(f"solid velocity component {a} must have shape {want}, "
                             f"got {tuple(bodies.velocity[a].shape)}")
    if not np.all(np.isfinite(chi)) or chi.min() < 0 or chi.max() > 1:
        raise FluidError("body masks must be finite and within [0, 1]")
    for k in range(chi.shape[0]):
        c = chi[k]
        label = k if names is None else repr(names[k])
        if c.max() < 0.5:
            raise FluidError(f"body {label} is outside the domain or thinner than the grid can represent "
                             f"(its mask never reaches 1/2 on this grid)")
        for a in range(grid.ndim):
            if grid.is_periodic(a):
                continue
            for side, name in ((0, "-"), (1, "+")):
                if (a, side) in mirrors:
                    continue
                layer = np.take(c, 0 if side == 0 else c.shape[a] - 1, axis=a)
                if layer.max() > 0:
                    hint = (" (if the problem is symmetric about this slip face, name it a symmetry plane: "
                            f"symmetry=('{'xyz'[a]}{name}',), domain.symmetry in a case file)"
                            if grid.kind(a, side) == "slip" else "")
                    raise FluidError(f"body {label} reaches the domain boundary {'xyz'[a]}{name}: "
                                     f"it is (partly) outside the domain{hint}")
        inside = np.count_nonzero(c >= 0.5) * grid.h ** grid.ndim
        band = np.count_nonzero((c > 0.02) & (c < 0.98)) * grid.h ** grid.ndim
        surface = band / (1.8 * grid.h)  # the band is ~1.8 cells wide for width = 1
        thickness = 2.0 * inside / max(surface, 1e-300) / grid.h
        if thickness < min_cells:
            raise FluidError(f"body {label} is about {thickness:.1f} cells thick (2 V/S); the grid is too "
                             f"coarse for it (need at least {min_cells})")


class Union(NamedTuple):
    chi: jax.Array          # union mask, cells
    owner: jax.Array        # owning body per cell (int)
    chi_face: tuple         # union mask per face component
    us_face: tuple          # owner's solid velocity per face component
    owner_face: tuple       # owning body per face


def union(bodies: Bodies, grid: Grid) -> Union:
    """Union mask (max over bodies) with ownership of cells and faces, and the union solid velocity."""
    chi = jnp.max(bodies.chi, axis=0)
    owner = jnp.argmax(bodies.chi, axis=0)
    cf, us, of = [], [], []
    for a in range(grid.ndim):
        fa = jax.vmap(lambda c: face_average(c, a, grid))(bodies.chi)
        o = jnp.argmax(fa, axis=0)
        cf.append(jnp.max(fa, axis=0))
        us.append(jnp.take_along_axis(bodies.velocity[a], o[None], axis=0)[0])
        of.append(o)
    return Union(chi, owner, tuple(cf), tuple(us), tuple(of))


def penalty_fraction(chi, dt, lam: float, band_time: float | None = None):
    """``alpha = lam dt chi / (1 + lam dt chi)`` of :func:`penalize`; ``chi`` for ``lam = inf``.

    ``band_time`` (``lam = inf`` only): ``alpha = 1 - (1 - chi)^(dt / band_time)``, the fraction
    of a face's slip removed over ``dt`` by a relaxation at the rate ``-ln(1 - chi) / band_time``
    (infinite on the solid faces, ``chi = 1``). Each stage with ``alpha = chi`` removes the
    fraction ``chi`` whatever ``dt``, so its rate is ``1/dt``: the steady slip on the band's faces
    is then O(dt) and a steady flow depends on ``dt`` (the Re 40 cylinder's drag by 0.8% per
    halving of dt at D/16, docs/fluid.md). With a fixed ``band_time`` the rate does not depend on
    ``dt``; at ``dt = band_time`` the two are the same."""
    if np.isinf(lam):
        if band_time is None:
            return chi
        fluid = jnp.where(chi < 1, 1 - chi, 1.0)  # a safe base: (1 - chi)^x has no derivative at 0
        return jnp.where(chi < 1, 1 - fluid ** (dt / band_time), 1.0).astype(chi.dtype)
    if band_time is not None:
        raise FluidError("band_time applies to lam = inf (the mask as a volume fraction) only")
    k = lam * dt * chi
    return k / (1 + k)


def penalize(u, un: Union, dt, lam: float, band_time: float | None = None, shift=None):
    """Implicit Brinkman penalisation ``u <- (u + lam dt chi u_s) / (1 + lam dt chi)``.

    Written as ``u + alpha (u_s - u)``, ``alpha = lam dt chi / (1 + lam dt chi)``.  For
    ``lam = inf`` the limit is taken on the solid *fraction* of each face, ``alpha = chi``: the solid
    part of a face moves with ``u_s``, the fluid part keeps ``u`` (the mollified mask acts as the
    volume fraction); ``band_time``: :func:`penalty_fraction`.  ``shift`` (faces; None: zero) is
    added to the target velocity, ``u + alpha (u_s + shift - u)``: the pressure-gradient guess of
    ``finray.fluid.flow.step``.  Returns ``(u_new, increment)``; ``increment`` is the momentum
    added per unit volume (used for the momentum-exchange force).
    """
    out, inc = [], []
    shift = (None,) * len(u) if shift is None else shift
    for ua, ca, sa, ga in zip(u, un.chi_face, un.us_face, shift):
        target = sa if ga is None else sa + ga
        d = penalty_fraction(ca, dt, lam, band_time) * (target - ua)
        out.append(ua + d)
        inc.append(d)
    return tuple(out), tuple(inc)


def divergence_source(bodies: Bodies, un: Union, grid: Grid):
    """Poisson source ``chi div u_s`` per owned cell, with the compatibility correction.

    Each body's source is shifted by a constant times its mask so that it integrates to zero over
    the body (CUP3D ``KernelFinalizePerimeters``; methods.md 2.2 pitfall 3, 4.2): a deformation
    velocity that is not divergence-free then moves fluid without changing the body volume.
    """
    nb = bodies.count
    divs = jnp.stack([divergence(tuple(v[k] for v in bodies.velocity), grid) for k in range(nb)])
    ids = jnp.arange(nb).reshape((nb,) + (1,) * grid.ndim)
    own = (un.owner[None] == ids) & (un.chi[None] > 0)
    w = jnp.where(own, bodies.chi, 0.0)
    axes = tuple(range(1, grid.ndim + 1))
    s = w * divs
    corr = jnp.sum(s, axis=axes) / jnp.maximum(jnp.sum(w, axis=axes), 1e-30)
    return jnp.sum(s - corr.reshape((nb,) + (1,) * grid.ndim) * w, axis=0)


def _cross(r, f, d):
    if d == 2:
        return r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]
    return jnp.cross(r, f)


def _central(c, axis, grid):
    h = grid.h
    if grid.is_periodic(axis):
        return (jnp.roll(c, -1, axis) - jnp.roll(c, 1, axis)) / (2 * h)
    n = c.shape[axis]
    ext = jnp.concatenate([_take(c, axis, 0, 1), c, _take(c, axis, n - 1, n)], axis=axis)
    return (_take(ext, axis, 2, None) - _take(ext, axis, 0, -2)) / (2 * h)


def strain_rate(u, grid: Grid):
    """Rate of strain ``D = (grad u + grad u^T)/2`` at cell centres, array (d, d, *cells)."""
    d = grid.ndim
    D = strain_rate_pairs(u, grid)
    return jnp.stack([jnp.stack([D[min(a, b), max(a, b)] for b in range(d)]) for a in range(d)])


def strain_rate_pairs(u, grid: Grid):
    """The distinct components ``D_ab``, ``a <= b``, of :func:`strain_rate`: a dict keyed by
    ``(a, b)`` of cell arrays (no symmetric copies, for samplers that need each only once)."""
    d, h = grid.ndim, grid.h
    G = [[None] * d for _ in range(d)]
    for a in range(d):
        ua = u[a]
        G[a][a] = (jnp.roll(ua, -1, a) - ua) / h if grid.is_periodic(a) else \
            (_take(ua, a, 1, None) - _take(ua, a, 0, -1)) / h
        uc = cell_average(ua, a, grid)
        for b in range(d):
            if b != a:
                G[a][b] = _central(uc, b, grid)
    return {(a, b): G[a][a] if a == b else 0.5 * (G[a][b] + G[b][a]) for a in range(d) for b in range(a, d)}


def _owned(un: Union, nb: int, d: int):
    ids = jnp.arange(nb).reshape((nb,) + (1,) * d)
    return ((un.owner[None] == ids) & (un.chi[None] > 0)).astype(un.chi.dtype)


def lift_points(lift) -> tuple:
    """Distances (cells, along the outward normal) at which the lifted surface is sampled.

    A pair ``(l1, l2)`` is continued evenly to ``(l1, l2, 2 l2 - l1)``; three or more distinct
    positive distances are used as given.  :func:`surface_forces` extrapolates the pressure
    linearly through the first two and the rate of strain quadratically through the first three.
    """
    ls = tuple(float(x) for x in lift)
    if len(ls) == 2:
        ls = ls + (2 * ls[1] - ls[0],)
    if len(ls) < 3 or min(ls) <= 0 or len(set(ls)) != len(ls):
        raise FluidError(f"lift must be two or more distinct positive distances (cells), got {lift!r}")
    return ls[:3]


def extrapolation_weights(lift) -> tuple:
    """Lagrange weights ``w_i`` with ``sum_i w_i s_i`` the value at distance 0 of the polynomial
    through samples ``s_i`` taken at the distances ``lift`` (degree ``len(lift) - 1``)."""
    return tuple(float(np.prod([lj / (lj - li) for j, lj in enumerate(lift) if j != i]))
                 for i, li in enumerate(lift))


def extrapolate_to_surface(samples, lift):
    """Value at distance 0 of the polynomial through ``samples`` taken at the distances ``lift``
    (Lagrange extrapolation, :func:`extrapolation_weights`)."""
    return sum(w * s for w, s in zip(extrapolation_weights(lift), samples))


def continue_across_slip_faces(coords, grid: Grid, start=None):
    """Sample coordinates continued across the slip faces as the fluid's ghost cells continue
    the fields there (:func:`finray.fluid.grid.pad_component`: a slip face is a mirror plane).

    ``coords``: one array per axis of cell-index coordinates (cell ``j``'s centre at ``j``) on
    ``grid``, or on windows of it whose first cells are ``start`` (d arrays broadcastable
    against ``coords``). A point beyond a slip face is moved to its image, and ``odd[a]`` is the
    factor by which a field odd under the mirror normal to axis ``a`` (the rates of strain
    ``D_bc`` with exactly one of ``b, c`` equal to ``a``) must be multiplied after a sample
    with clamped indices: ``-1`` at an image, and between the face and the first cell centre
    (cell coordinate ``c`` in ``[-1/2, 0)``) the interpolation towards the opposite value in the
    ghost cell, ``2 c + 1``. Even fields (the pressure, the other ``D_bc``) need no factor.
    Samples reach there from a body cut by a symmetry plane (:func:`symmetry_faces`) and from
    one within a few cells of a slip wall; in both the ghost cells' continuation is the
    discretisation's own (clamped indices would repeat the last cell's value)."""
    coords, odd = list(coords), {}
    for a in range(grid.ndim):
        for side in (0, 1):
            if grid.kind(a, side) != "slip":
                continue
            N = grid.shape[a]
            off = 0 if start is None else start[a]
            c = coords[a] + off
            if side == 1:
                c = (N - 1) - c  # the high face at N - 1/2: the same rule in the reflected coordinate
            cr = jnp.abs(c + 0.5) - 0.5  # the point's image on the grid's side of the face
            ramp = jnp.where(cr < 0, 2 * cr + 1, 1.0)
            odd[a] = odd.get(a, 1.0) * jnp.where(c < -0.5, -ramp, ramp)
            coords[a] = (cr if side == 0 else (N - 1) - cr) - off
    return coords, odd


def odd_factor(odd: dict, b: int, c: int):
    """The factor of :func:`continue_across_slip_faces` for the rate of strain ``D_bc``."""
    f = 1.0
    for a, x in odd.items():
        if (b == a) != (c == a):
            f = f * x
    return f


LIFT_ORIGINS = ("band", "surface")


def surface_distance(chi, shift=0.0, width: float = 1.0):
    """Signed distance (cells, positive outside) from a cell centre to the body surface, recovered
    from the mask ``chi`` of :func:`mask_from_sdf` itself.

    On the band (``0 < chi < 1``) the mollified Heaviside is inverted,
    ``H(s) = (1 + s + sin(pi s)/pi)/2 = 1 - chi`` for ``s`` in ``[-1, 1]`` (bisection to 2^-20,
    then one Newton step, which carries the derivative ``ds/dchi = -1/H'(s)``); the distance is
    ``width s - shift``, the mask's transition having been moved ``shift`` cells inward. Off the
    band it is clipped to ``±width - shift``.
    """
    target = 1.0 - jnp.clip(chi, 0.0, 1.0)
    H = _mollified_heaviside
    lo, hi = -jnp.ones_like(target), jnp.ones_like(target)
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        below = H(mid) < target
        lo, hi = jnp.where(below, mid, lo), jnp.where(below, hi, mid)
    s0 = jax.lax.stop_gradient(0.5 * (lo + hi))
    slope = 0.5 * (1.0 + jnp.cos(np.pi * s0))
    s = s0 + jnp.where(slope > 1e-3, (target - H(s0)) / jnp.where(slope > 1e-3, slope, 1.0), 0.0)
    return width * jnp.clip(s, -1.0, 1.0) - shift


def lift_offset(chi, origin: str = "band", shift=0.0):
    """Distance (cells, along the outward normal) added to each lift distance of a band cell whose
    mask is ``chi``: ``"band"``, 0 (the samples are taken from each band cell, the lifted surface of
    Verma et al. 2017); ``"surface"``, minus the cell's :func:`surface_distance`, so that the samples
    lie at the lift distances from the surface point nearest the cell, and the extrapolation gives
    the stress on the surface itself, the same for every cell across the band."""
    if origin == "band":
        return jnp.zeros_like(chi)
    if origin == "surface":
        return -surface_distance(chi, shift)
    raise FluidError(f"unknown lift origin {origin!r}; valid: {', '.join(LIFT_ORIGINS)}")


def surface_forces(u, p, bodies: Bodies, un: Union, grid: Grid, nu, rho=1.0, lift=(2.0, 3.0),
                   lift_origin: str = "band", shift=0.0):
    """Pressure and viscous force and moment per body from the surface-stress integral.

    ``F_p = sum_c omega_k p^fluid grad(chi) h^d`` and
    ``F_v = -sum_c omega_k 2 nu D^fluid grad(chi) h^d`` (times ``rho``; methods.md 3.1), ``chi`` the
    union mask, ``omega_k`` ownership.  Both the pressure and the rate of strain are taken on the
    fluid side rather than in the penalised band, where the blended velocity and the pressure of
    the penalised interior enter: sampled (bilinear) at the distances :func:`lift_points` along
    the outward normal ``-grad chi/|grad chi|`` (2, 3 and 4 cells by default) and extrapolated back
    to the cell -- the "lifted surface" of Verma, Abbati, Novati & Koumoutsakos (2017, Int. J.
    Numer. Meth. Fluids 85, 484).  The rate of strain, which varies on the boundary-layer scale,
    is extrapolated quadratically (the second-order extrapolation of CUP2D's ``ComputeForces``);
    the pressure, which varies little across a boundary layer, linearly through the first two
    samples (wall pressure from fluid probes along the normal, as sharp-interface immersed-boundary
    methods take it, e.g. Mittal et al. 2008, J. Comput. Phys. 227, 4825).  Measured effect (drag
    and added mass closer to their references; potential added mass and lift amplitude higher):
    docs/fluid.md. ``lift_origin``, ``shift``: where the distances are measured from
    (:func:`lift_offset`; ``"band"``, each band cell, the default; ``"surface"``, the surface point
    nearest each cell, from the mask transition moved ``shift`` cells inward).
    """
    d, h = grid.ndim, grid.h
    ls = lift_points(lift)
    off = lift_offset(un.chi, lift_origin, shift)
    gchi = jnp.stack([_central(un.chi, a, grid) for a in range(d)], axis=-1)  # (*cells, d)
    norm = jnp.sqrt(jnp.sum(gchi ** 2, axis=-1, keepdims=True))
    n = -gchi / jnp.where(norm > 0, norm, 1.0)
    D = strain_rate(u, grid)
    idx = jnp.meshgrid(*[jnp.arange(s, dtype=u[0].dtype) for s in grid.shape], indexing="ij")

    def sample(delta):
        """Pressure and strain rate at ``delta`` cells along the normal from every cell (continued
        across the slip faces, which a body cut by a symmetry plane samples beyond)."""
        coords, odd = continue_across_slip_faces([idx[a] + (delta + off) * n[..., a] for a in range(d)], grid)
        at = lambda f: map_coordinates(f, coords, order=1, mode="nearest")  # noqa: E731
        Ds = {(a, b): at(D[a, b]) * odd_factor(odd, a, b) for a in range(d) for b in range(a, d)}  # D is symmetric
        return at(p), jnp.stack([jnp.stack([Ds[min(a, b), max(a, b)] for b in range(d)]) for a in range(d)])

    samples = [sample(delta) for delta in ls]
    pw = extrapolate_to_surface([s[0] for s in samples[:2]], ls[:2])
    Dw = extrapolate_to_surface([s[1] for s in samples], ls)
    dV = h ** d
    fp = rho * pw[..., None] * gchi * dV
    fv = -rho * 2 * nu * jnp.einsum("ab...,...b->...a", Dw, gchi) * dV
    own = _owned(un, bodies.count, d)
    x = jnp.stack(grid.cell_centers(), axis=-1).astype(u[0].dtype)
    axes = tuple(range(1, d + 1))
    Fp = jnp.einsum("k...,...a->ka", own, fp)
    Fv = jnp.einsum("k...,...a->ka", own, fv)
    r = x[None] - bodies.center.reshape((bodies.count,) + (1,) * d + (d,))

    def moment(f):
        m = _cross(r, jnp.broadcast_to(f[None], r.shape), d)
        if d == 2:
            return jnp.sum(own * m, axis=axes)
        return jnp.sum(own[..., None] * m, axis=axes)

    Mp, Mv = moment(fp), moment(fv)
    return Fp, Fv, Mp, Mv


def penalty_forces(increment, dt, bodies: Bodies, un: Union, grid: Grid, rho=1.0):
    """Force and moment on each body from the penalisation momentum exchange (methods.md 3.2).

    ``increment`` is the momentum per unit volume the penalisation added to the fluid during the
    step (a face tuple); the force on body ``k`` is ``-rho sum_faces omega_k increment h^d / dt``.
    The unsteady internal term ``rho d/dt sum chi u_s h^d`` is added by the caller for moving bodies.
    """
    d, nb = grid.ndim, bodies.count
    dV = grid.h ** d
    ids = jnp.arange(nb).reshape((nb,) + (1,) * d)
    F = []
    M = 0.0
    for a in range(d):
        own = ((un.owner_face[a][None] == ids) & (un.chi_face[a][None] > 0)).astype(increment[a].dtype)
        fa = -rho * increment[a] * dV / dt                      # force density on the bodies
        F.append(jnp.sum(own * fa[None], axis=tuple(range(1, d + 1))))
        x = grid.face_centers(a)
        r = [x[b][None] - bodies.center[:, b].reshape((nb,) + (1,) * d) for b in range(d)]
        # moment contribution of a force along axis a: r x (f e_a)
        if d == 2:
            M = M + jnp.sum(own * fa[None] * (r[0] if a == 1 else -r[1]), axis=(1, 2))
        else:
            e = np.eye(3)[a]
            comp = [r[1] * e[2] - r[2] * e[1], r[2] * e[0] - r[0] * e[2], r[0] * e[1] - r[1] * e[0]]
            M = M + jnp.stack([jnp.sum(own * fa[None] * c, axis=(1, 2, 3)) for c in comp], axis=-1)
    return jnp.stack(F, axis=-1), M
