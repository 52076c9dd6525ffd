"""A validated case (:class:`~finray.casefile.schema.CaseSpec`) -> a :class:`~finray.setup.CoupledSetup`.

The numbers go through the same constructors as a Python-built case: shapes from
:mod:`finray.bodies.geometry` and :mod:`finray.bodies.deform`, mass properties
from :mod:`finray.mbd.inertia`, laws from :func:`finray.mbd.motion.law_from_spec`,
the tree from :class:`~finray.mbd.model.ModelBuilder`, the grid from
:class:`~finray.fluid.grid.Grid`. Problems only visible once the numbers meet
(a shape whose mass has no formula, a domain that is not a whole number of cells)
are :class:`~finray.errors.CaseError` naming the field.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from finray.bodies import geometry as geo
from finray.bodies.deform import FinRays, RayCosine, RayPolynomial
from finray.casefile import schema as S
from finray.errors import CaseError, ModelError
from finray.fluid import flow
from finray.fluid.grid import BC, Grid
from finray.mbd import inertia, initial_state, spatial
from finray.mbd.model import Base, Hinge, Model, ModelBuilder
from finray.mbd.motion import law_from_spec, torque_law_from_spec
from finray.setup import CoupledSetup

__all__ = ["build_setup", "build_model", "build_shape", "build_grid", "mass_properties", "n_steps_and_dt"]


# ------------------------------------------------------------------ shapes


def _rotation(angle: float, dim: int) -> np.ndarray:
    return np.asarray(spatial.rot_2d(angle) if dim == 2 else spatial.rot_z(angle), dtype=float)


def _ray_law(spec):
    if isinstance(spec, S.RayPolynomialSpec):
        return RayPolynomial(tuple(spec.coeffs), spec.degrees, spec.even)
    return RayCosine(spec.a1, spec.a2, spec.w)


def _mesh(s, where: str):
    """The checked trimesh of a mesh spec (``file`` as resolved by ``load_case``: relative to the
    case file's folder when found there, else to the current directory)."""
    from finray.bodies import mesh

    try:
        return mesh.load_mesh(s.file, s.scale)
    except ModelError as exc:
        raise CaseError(f"{where}: {exc}") from None


def _bare_shape(s, where="shape"):
    if isinstance(s, S.MeshShape):
        from finray.bodies.mesh import mesh_shape_of

        return mesh_shape_of(_mesh(s, where), s.resolution)
    if isinstance(s, S.CircleShape):
        return geo.Circle(s.radius)
    if isinstance(s, S.EllipseShape):
        return geo.Ellipse(s.length, s.width)
    if isinstance(s, S.EllipsoidShape):
        return geo.Ellipsoid(s.a, s.b, s.c)
    if isinstance(s, S.BoxShape):
        return geo.Box(np.asarray(s.size, dtype=float))
    if isinstance(s, S.TaperedCapsuleShape):
        return geo.TaperedCapsule(s.length, s.r0, s.r1)
    if isinstance(s, S.PolygonShape):
        return geo.Polygon(np.asarray(s.vertices, dtype=float))
    if isinstance(s, S.NacaShape):
        return geo.Polygon(geo.naca_outline(s.chord, s.thickness, s.points))
    if isinstance(s, S.WedgeShape):
        return geo.wedge(s.length, s.height_start, s.height_end)
    if isinstance(s, S.ExtrudedShape):
        return geo.Extruded(build_shape(s.profile), s.thickness)
    if isinstance(s, S.UnionShape):
        return geo.Union(tuple(build_shape(p) for p in s.parts))
    if isinstance(s, S.FinRaysShape):
        return FinRays(np.asarray(s.theta_chord, dtype=float), np.asarray(s.chord, dtype=float),
                       _ray_law(s.amplitude), _ray_law(s.phase), s.omega, s.thickness, s.axis)
    raise TypeError(f"not a shape spec: {type(s).__name__}")  # pragma: no cover - the schema is closed


def _placed(s) -> bool:
    return isinstance(s, S._Shape) and (s.offset is not None or s.angle != 0.0)


def build_shape(s, where: str = "shape"):
    """The signed-distance shape of a shape spec (placed by its ``offset``/``angle``)."""
    shape = _bare_shape(s, where)
    if _placed(s):
        d = S.shape_dim(s)
        off = np.zeros(d) if s.offset is None else np.asarray(s.offset, dtype=float)
        shape = geo.Placed(shape, _rotation(s.angle, d), off)
    return shape


# ------------------------------------------------------------------ mass


def _bare_mass(s, rho: float, where: str) -> inertia.MassProperties:
    if isinstance(s, S.CircleShape):
        return inertia.ellipse(2 * s.radius, 2 * s.radius, rho, where)
    if isinstance(s, S.EllipseShape):
        return inertia.ellipse(s.length, s.width, rho, where)
    if isinstance(s, S.EllipsoidShape):
        return inertia.ellipsoid(s.a, s.b, s.c, rho, where)
    if isinstance(s, S.BoxShape):
        return (inertia.rectangle(*s.size, rho, where) if len(s.size) == 2 else inertia.box(*s.size, rho, where))
    if isinstance(s, S.TaperedCapsuleShape):
        return inertia.tapered_capsule(s.length, s.r0, s.r1, rho, where)
    if isinstance(s, S.PolygonShape):
        return inertia.polygon(s.vertices, rho, where)
    if isinstance(s, S.NacaShape):
        return inertia.polygon(geo.naca_outline(s.chord, s.thickness, s.points), rho, where)
    if isinstance(s, S.WedgeShape):
        return inertia.trapezoid_segment(s.length, s.height_start, s.height_end, rho, where)
    if isinstance(s, S.MeshShape):
        from finray.bodies.mesh import mass_properties as mesh_mass

        return mesh_mass(_mesh(s, where), rho, where)
    raise CaseError(f"{where}.type = {s.type!r}: no mass formula for this shape; expected 'mass', 'com' and "
                    "'inertia' given directly, or a 'mass_shape' with a formula (circle, ellipse, ellipsoid, box, "
                    "tapered_capsule, polygon, naca, wedge, mesh)")


def _placed_mass(mp: inertia.MassProperties, s) -> inertia.MassProperties:
    if not _placed(s):
        return mp
    d = mp.dim
    R = _rotation(s.angle, d)
    off = np.zeros(d) if s.offset is None else np.asarray(s.offset, dtype=float)
    I = np.asarray(mp.inertia) if d == 2 else R @ np.asarray(mp.inertia) @ R.T
    return inertia.direct(mp.mass, R @ mp.com + off, I, mp.volume)


def mass_properties(body: S.BodySpec, fluid_density: float, where: str) -> inertia.MassProperties:
    """Mass, centre of mass and inertia of a body from its density and shape, or as given."""
    if body.mass is not None:
        vol = body.volume
        if vol is None:  # the density ratio needs a volume: take the shape's when it has a formula
            try:
                vol = _placed_mass(_bare_mass(body.shape, 1.0, where), body.shape).volume if body.shape else 0.0
            except CaseError:
                vol = 0.0
        com = np.zeros(2 if isinstance(body.inertia, float) else 3) if body.com is None else body.com
        return inertia.direct(body.mass, com, body.inertia, vol)
    rho = body.density if body.density is not None else body.density_ratio * fluid_density
    key = "mass_shape" if body.mass_shape is not None else "shape"
    s = getattr(body, key)
    return _placed_mass(_bare_mass(s, rho, f"{where}.{key}"), s)


# ------------------------------------------------------------------ the tree


def _law(spec, where):
    params = spec.model_dump(exclude_none=True)
    return law_from_spec({"law": params.pop("type"), **params}, where)


def _torque(spec, where):
    params = spec.model_dump(exclude_none=True)
    name = params.pop("type")
    if name == "pd":
        params["target"] = _law(spec.target, where + ".target")
    return torque_law_from_spec({"law": name, **params}, where)


def _hinge(h: S.HingeSpec, where: str) -> Hinge:
    kw = dict(mode=h.mode, stiffness=h.stiffness, damping=h.damping, rest_angle=h.rest_angle)
    if h.law is not None:
        kw["law"] = _law(h.law, f"{where}.law")
    if h.torque is not None:
        kw["torque"] = _torque(h.torque, f"{where}.torque")
    if h.mdh is not None:
        return Hinge.mdh(h.mdh.alpha, h.mdh.d, h.mdh.q, h.mdh.r, **kw)
    return Hinge.at(h.at, h.child_offset, h.angle, **kw)


def _base(spec: S.CaseSpec) -> Base:
    modes, laws = {}, {}
    for name in S.BaseSpec.model_fields:
        dof = getattr(spec.base, name)
        if dof is None:
            continue
        modes[name] = dof.mode
        if dof.law is not None:
            laws[name] = _law(dof.law, f"base.{name}.law")
    return Base(modes=modes, laws=laws)


def build_model(spec: S.CaseSpec) -> Model:
    """The multibody tree of a case (``model.fluid_density`` is the fluid's density)."""
    b = ModelBuilder(dim=spec.dim, gravity=spec.gravity, fluid_density=spec.fluid.density)
    for i, body in enumerate(spec.bodies):
        where = f"bodies[{i}]"
        mp = mass_properties(body, spec.fluid.density, where)
        hinge = None if body.hinge is None else _hinge(body.hinge, f"{where}.hinge")
        b.add_body(body.name, mp, parent=body.parent, hinge=hinge)
    b.set_base(_base(spec))
    dt, n = n_steps_and_dt(spec.time)
    return b.build(law_horizon=max(n * dt, spec.time.period or 0.0))


# ------------------------------------------------------------------ grid and time


def _face(f):
    return BC(f) if isinstance(f, str) else BC(f.kind, None if f.velocity is None else np.asarray(f.velocity, float))


def build_grid(spec: S.CaseSpec) -> Grid:
    """The MAC grid: ``size / h`` cells per axis (a whole number), low corner at ``origin``."""
    dm = spec.domain
    h = dm.h if dm.h is not None else spec.length / dm.cells_per_length
    shape = []
    for a, size in enumerate(dm.size):
        n = size / h if dm.h is not None else size * dm.cells_per_length / spec.length
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise CaseError(f"domain.size[{a}] = {size!r}: expected a whole number of cells of h = {h:.6g} "
                            f"(got {n:.6g} cells)")
        shape.append(int(round(n)))
    origin = dm.origin if dm.origin is not None else [-x for x in dm.reference_at]
    bcs = []
    for axis in "xyz"[: spec.dim]:
        v = getattr(dm.boundaries, axis)
        bcs.append(_face(v) if isinstance(v, str) else (_face(v[0]), _face(v[1])))
    dtype = jnp.float64 if dm.precision == "float64" else jnp.float32
    return Grid(tuple(shape), h, bcs, origin=tuple(origin), dtype=dtype)


def n_steps_and_dt(t: S.TimeSpec) -> tuple[float, int]:
    """``(dt, n_steps)``: ``dt = period / steps_per_period`` or given; the run spans
    ``periods * period`` or ``duration`` (rounded to whole steps)."""
    dt = t.dt if t.dt is not None else t.period / t.steps_per_period
    if t.periods is not None and t.steps_per_period is not None:
        n = t.periods * t.steps_per_period
    else:
        n = (t.periods * t.period if t.periods is not None else t.duration) / dt
    return dt, int(round(n))


def build_setup(spec: S.CaseSpec) -> CoupledSetup:
    """Everything a coupled run needs, from a validated case."""
    model = build_model(spec)
    shapes = tuple(None if b.shape is None else build_shape(b.shape, f"bodies[{i}].shape")
                   for i, b in enumerate(spec.bodies))
    grid = build_grid(spec)
    prm = flow.params(grid, nu=spec.fluid.nu, rho=spec.fluid.density)
    dt, n_steps = n_steps_and_dt(spec.time)
    if n_steps < 1:
        raise CaseError(f"time: the run is {n_steps} steps long; expected at least one step of dt = {dt:.6g}")
    config = flow.StepConfig(advection=spec.solver.advection, time_scheme=spec.solver.time_scheme,
                             mask_shift=spec.solver.mask_shift, lift_origin=spec.solver.lift_origin)
    follow = None if spec.domain.follow is None else tuple(spec.domain.follow)
    symmetry = tuple(spec.domain.symmetry or ())
    if symmetry:  # the names and faces checked here, with the field named; the bodies at the start of the run
        from finray.bodies.window import mirror_planes

        try:
            mirror_planes(grid, symmetry)
        except ModelError as exc:
            raise CaseError(f"domain.symmetry = {list(symmetry)}: {exc}") from None
    params = spec.model_dump(mode="json", exclude_none=True)
    params.pop("quick", None)
    return CoupledSetup(spec.name, model, shapes, grid, prm, initial_state(model), dt=dt, n_steps=n_steps,
                        config=config, chunk=spec.time.chunk, period=spec.time.period, body_length=spec.length,
                        follow=follow, symmetry=symmetry, units=spec.units, params=params, spec=spec)
