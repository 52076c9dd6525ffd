"""The case-file schema: what a TOML case file may say, as pydantic models.

A case file is data only: shapes, motion laws and torque laws are chosen by name
(the ``type`` key) with their parameters, never written as code. Every table
forbids unknown keys; values are checked strictly (a string is never read as a
number). Cross-field rules (one mass source per body, a law for every prescribed
hinge, parents named before their children) are model validators whose messages
name the field, the value and what was expected.

Outline (units are the case's own; the shipped cases use SI or a/theta_dot_max)::

    name, description, report, dim, length, gravity
    [[bodies]]   name, parent, shape{type=...}, mass_shape{type=...},
                 density | density_ratio | mass (+ com, inertia, volume),
                 [bodies.hinge] at/child_offset/angle | mdh{alpha,d,q,r},
                                mode, law{type=...}, torque{type=...},
                                stiffness, damping, rest_angle
    [base]       x, y, angle (3D: x, y, z, rx, ry, rz) = "free" | "fixed" | {mode, law}
    [fluid]      density, kinematic_viscosity | reynolds{value, velocity, length}
    [domain]     size, origin | reference_at, cells_per_length | h,
                 boundaries{x, y, z}, precision, follow, symmetry
    [time]       period, periods | duration, steps_per_period | dt, chunk
    [solver]     advection, time_scheme
    [output]     snapshots, period_snapshots, checkpoint_every (chunks), checkpoint_seconds
    [quick]      "dotted.key" = value (or dotted.key, or [quick.table]), applied by --quick
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt, model_validator

__all__ = [
    "CaseSpec", "BodySpec", "HingeSpec", "BaseSpec", "DofSpec", "FluidSpec", "ReynoldsSpec",
    "DomainSpec", "TimeSpec", "SolverSpec", "OutputSpec", "SHAPE_TYPES", "LAW_TYPES", "TORQUE_TYPES",
    "SHAPE_DIM",
]

NonNegFloat = Annotated[float, Field(ge=0)]
Vector = list[float]


class Section(BaseModel):
    """A table of the case file: unknown keys are errors, types are checked strictly."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


def _exactly_one(obj, names, where="", required=True):
    given = [n for n in names if getattr(obj, n) is not None]
    listed = " or ".join(repr(n) for n in names)
    prefix = f"{where}: " if where else ""
    if len(given) > 1:
        raise ValueError(f"{prefix}give one of {listed}, not {' and '.join(repr(g) for g in given)}")
    if required and not given:
        raise ValueError(f"{prefix}missing: expected one of {listed}")
    return given[0] if given else None


# ------------------------------------------------------------------ motion laws (mbd.motion)


class _Law(Section):
    ramp: PositiveFloat | None = Field(None, description="start-up ramp of eq. 21 over this duration")


class _Constant(Section):
    """The fields of a constant law (motion or torque)."""

    type: Literal["constant"]
    value: float = 0.0


class _Sinusoid(Section):
    """``offset + amplitude sin(omega t + phase)``: the fields of a sinusoid law (motion or torque)."""

    type: Literal["sinusoid"]
    amplitude: float
    omega: float
    phase: float = 0.0
    offset: float = 0.0


class ConstantLaw(_Law, _Constant):
    pass


class LinearLaw(_Law):
    """``offset + rate t``: a constant rate."""

    type: Literal["linear"]
    rate: float
    offset: float = 0.0


class SinusoidLaw(_Law, _Sinusoid):
    """``offset + amplitude sin(omega t + phase)``."""


class FourierLaw(_Law):
    """``a0 + sum_k a_k cos(k omega t) + b_k sin(k omega t)``."""

    type: Literal["fourier"]
    a0: float = 0.0
    a: Vector
    b: Vector
    omega: float

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.a) != len(self.b):
            raise ValueError(f"a has {len(self.a)} coefficients and b {len(self.b)}: expected the same number")
        return self


class SplineLaw(_Law):
    """Periodic cubic spline through ``(times, values)``."""

    type: Literal["spline"]
    times: Vector
    values: Vector
    period: PositiveFloat | None = None


class MidlineLaw(_Law):
    """Hinge angle from a travelling-wave midline (eqs. 19-20)."""

    type: Literal["midline"]
    s: float
    ds: PositiveFloat
    length: PositiveFloat
    period: PositiveFloat
    amplitude: float = 0.125
    offset: float = 0.03125
    wavelength: PositiveFloat = 1.0
    conversion: Literal["eq20", "arc_length"] = Field(
        "eq20", description="hinge angles from the midline: eq20 (atan, the paper's eq. 20) or "
        "arc_length (asin: the chain's joints on the midline, s read as arc length)")

    @model_validator(mode="after")
    def _rise_below_segment(self):
        if self.conversion == "arc_length":
            from finray.mbd.motion import MidlineHingeAngle

            law = MidlineHingeAngle(s=self.s, ds=self.ds, length=self.length, period=self.period,
                                    amplitude=self.amplitude, offset=self.offset,
                                    wavelength=self.wavelength, conversion=self.conversion)
            ratio = law.max_rise_ratio()
            if ratio >= 1.0:
                raise ValueError(f"conversion arc_length needs the midline's rise over a segment below "
                                 f"its length ds; it reaches {ratio:.3g} ds at this hinge "
                                 f"(lower amplitude, or use conversion = \"eq20\")")
        return self


MotionLawSpec = Annotated[Union[ConstantLaw, SinusoidLaw, LinearLaw, FourierLaw, SplineLaw, MidlineLaw],
                          Field(discriminator="type")]
LAW_TYPES = ("constant", "sinusoid", "linear", "fourier", "spline", "midline")


class ConstantTorqueLaw(_Constant):
    pass


class SinusoidTorqueLaw(_Sinusoid):
    pass


class PDTorqueLaw(Section):
    """Servo: ``kp (theta_ref - theta) + kd (theta_ref_dot - theta_dot)``."""

    type: Literal["pd"]
    target: MotionLawSpec
    kp: NonNegFloat
    kd: NonNegFloat = 0.0


TorqueLawSpec = Annotated[Union[ConstantTorqueLaw, SinusoidTorqueLaw, PDTorqueLaw], Field(discriminator="type")]
TORQUE_TYPES = ("constant", "sinusoid", "pd")


# ------------------------------------------------------------------ shapes (bodies.geometry)


class _Shape(Section):
    offset: Vector | None = Field(None, description="position of the shape in the body frame")
    angle: float = Field(0.0, description="rotation of the shape about the body z axis (rad)")


class CircleShape(_Shape):
    type: Literal["circle"]
    radius: PositiveFloat


class EllipseShape(_Shape):
    """Full ``length`` along x, ``width`` along y, centred."""

    type: Literal["ellipse"]
    length: PositiveFloat
    width: PositiveFloat


class EllipsoidShape(_Shape):
    """Semi-axes ``a, b, c`` along x, y, z."""

    type: Literal["ellipsoid"]
    a: PositiveFloat
    b: PositiveFloat
    c: PositiveFloat


class BoxShape(_Shape):
    """Full edge lengths (2 or 3 of them), centred."""

    type: Literal["box"]
    size: list[PositiveFloat] = Field(min_length=2, max_length=3)


class TaperedCapsuleShape(_Shape):
    """From x = 0 (radius ``r0``) to x = ``length`` (radius ``r1``), round ends."""

    type: Literal["tapered_capsule"]
    length: PositiveFloat
    r0: PositiveFloat
    r1: PositiveFloat


class PolygonShape(_Shape):
    type: Literal["polygon"]
    vertices: list[Annotated[Vector, Field(min_length=2, max_length=2)]] = Field(min_length=3)


class NacaShape(_Shape):
    """Symmetric NACA 00xx section, leading edge at the origin, chord along +x."""

    type: Literal["naca"]
    chord: PositiveFloat
    thickness: PositiveFloat = Field(description="as a fraction of the chord")
    points: int = Field(80, ge=8)


class WedgeShape(_Shape):
    """Trapezoid from x = 0 (height ``height_start``) to x = ``length``."""

    type: Literal["wedge"]
    length: PositiveFloat
    height_start: NonNegFloat
    height_end: NonNegFloat


class ExtrudedShape(_Shape):
    """A 2D profile in the x-y plane extruded to ``thickness`` along z."""

    type: Literal["extruded"]
    profile: "Shape2DSpec"
    thickness: PositiveFloat


class UnionShape(_Shape):
    type: Literal["union"]
    parts: list["ShapeSpec"] = Field(min_length=1)


class MeshShape(_Shape):
    """A closed triangle mesh read from ``file`` (STL, OBJ, PLY, ...; a relative path is taken
    from the case file's folder when the file is there, else from the current directory),
    scaled by ``scale``; its signed distance is sampled with
    ``resolution`` spacings along the longest side of its bounds (3D only)."""

    type: Literal["mesh"]
    file: str = Field(min_length=1, description="mesh file; a relative path from the case file's folder, else the current directory")
    scale: PositiveFloat = 1.0
    resolution: int = Field(64, ge=8, le=256, description="distance samples along the longest side")


class RayPolynomialSpec(Section):
    """``sum_i coeffs[i] theta^i`` (eqs. 25, 28); ``degrees``: theta and the value in degrees;
    ``even``: evaluated at ``|theta|`` (a fin symmetric about its theta = 0 ray)."""

    type: Literal["polynomial"]
    coeffs: Vector = Field(min_length=1)
    degrees: bool = False
    even: bool = False


class RayCosineSpec(Section):
    """``a1 + a2 cos(theta w)`` (eq. 29)."""

    type: Literal["cosine"]
    a1: float
    a2: float
    w: float


RayLawSpec = Annotated[Union[RayPolynomialSpec, RayCosineSpec], Field(discriminator="type")]


class FinRaysShape(Section):
    """A deformable fin of rays (eqs. 24-29); not placed by ``offset``/``angle``."""

    type: Literal["fin_rays"]
    theta_chord: Vector = Field(min_length=2)
    chord: list[PositiveFloat] = Field(min_length=2)
    amplitude: RayLawSpec
    phase: RayLawSpec
    omega: float
    thickness: PositiveFloat
    axis: Literal["x", "z"] = "z"


Shape2DSpec = Annotated[Union[CircleShape, EllipseShape, BoxShape, TaperedCapsuleShape, PolygonShape,
                              NacaShape, WedgeShape, UnionShape], Field(discriminator="type")]
ShapeSpec = Annotated[Union[CircleShape, EllipseShape, EllipsoidShape, BoxShape, TaperedCapsuleShape,
                            PolygonShape, NacaShape, WedgeShape, ExtrudedShape, UnionShape, FinRaysShape,
                            MeshShape],
                      Field(discriminator="type")]
SHAPE_TYPES = ("circle", "ellipse", "ellipsoid", "box", "tapered_capsule", "polygon", "naca", "wedge",
               "extruded", "union", "fin_rays", "mesh")
#: dimension of each shape type (box: from its size; union: from its parts)
SHAPE_DIM = {"circle": 2, "ellipse": 2, "tapered_capsule": 2, "polygon": 2, "naca": 2, "wedge": 2,
             "ellipsoid": 3, "extruded": 3, "fin_rays": 3, "mesh": 3}
ExtrudedShape.model_rebuild()
UnionShape.model_rebuild()


def shape_dim(s) -> int:
    if isinstance(s, BoxShape):
        return len(s.size)
    if isinstance(s, UnionShape):
        return shape_dim(s.parts[0])
    return SHAPE_DIM[s.type]


# ------------------------------------------------------------------ bodies and hinges


class MDHSpec(Section):
    """Modified Denavit-Hartenberg placement (eq. 1)."""

    alpha: float = 0.0
    d: float = 0.0
    q: float = 0.0
    r: float = 0.0


class HingeSpec(Section):
    """The hinge joining a body to its parent (revolute about the hinge frame's z axis)."""

    at: Vector | None = Field(None, description="hinge position in the parent frame")
    child_offset: Vector | None = Field(None, description="body frame origin in the rotated hinge frame")
    angle: float = Field(0.0, description="rotation of the hinge frame about the parent z axis (rad)")
    mdh: MDHSpec | None = None
    mode: Literal["prescribed", "passive", "torque", "fixed"] = "fixed"
    law: MotionLawSpec | None = None
    torque: TorqueLawSpec | None = None
    stiffness: NonNegFloat = 0.0
    damping: NonNegFloat = 0.0
    rest_angle: float = 0.0

    @model_validator(mode="after")
    def _consistent(self):
        if self.mdh is not None and (self.at is not None or self.child_offset is not None or self.angle):
            raise ValueError("give the placement either as 'mdh' or as 'at'/'child_offset'/'angle', not both")
        if self.mdh is None and self.at is None:
            raise ValueError("missing placement: expected 'at' (hinge position in the parent frame) or 'mdh'")
        if self.mode == "prescribed" and self.law is None:
            raise ValueError("mode = 'prescribed': expected a motion 'law'")
        if self.mode in ("passive", "torque") and self.law is not None:
            raise ValueError(f"mode = {self.mode!r} takes no motion 'law' (use mode = 'prescribed')")
        if self.mode == "torque" and self.torque is None:
            raise ValueError("mode = 'torque': expected a 'torque' law")
        if self.mode in ("prescribed", "fixed") and self.torque is not None:
            raise ValueError(f"mode = {self.mode!r} takes no 'torque' law (use mode = 'torque')")
        if self.mode in ("prescribed", "fixed") and (self.stiffness or self.damping):
            raise ValueError(f"mode = {self.mode!r} takes no 'stiffness' or 'damping' (use mode = 'passive')")
        return self


class BodySpec(Section):
    """A body: its shape in the fluid, its mass, and the hinge to its parent."""

    name: str = Field(min_length=1)
    parent: str | None = Field(None, description="absent for the reference body B0 (the first body)")
    shape: ShapeSpec | None = Field(None, description="what the fluid sees; absent: a body the fluid does not see")
    mass_shape: ShapeSpec | None = Field(None, description="shape the mass properties come from, if not 'shape'")
    density: PositiveFloat | None = Field(None, description="absolute density (mass per volume, 2D: per area)")
    density_ratio: PositiveFloat | None = Field(None, description="density relative to fluid.density")
    mass: NonNegFloat | None = None
    com: Vector | None = None
    inertia: float | list[Vector] | None = Field(None, description="about the com: I_zz (2D) or 3x3 (3D)")
    volume: NonNegFloat | None = Field(None, description="volume (2D: area) for the density ratio; default from the shape")
    hinge: HingeSpec | None = None

    @model_validator(mode="after")
    def _mass_source(self):
        src = _exactly_one(self, ("density", "density_ratio", "mass"))
        if src == "mass":
            if self.inertia is None:
                raise ValueError("mass given directly: expected 'inertia' too (and 'com', default the origin)")
            if self.mass_shape is not None:
                raise ValueError("'mass_shape' is used with 'density' or 'density_ratio', not with 'mass'")
        else:
            for k in ("com", "inertia", "volume"):
                if getattr(self, k) is not None:
                    raise ValueError(f"'{k}' is given, but the mass comes from '{src}' and the shape; "
                                     f"expected '{k}' only with 'mass'")
            if self.shape is None and self.mass_shape is None:
                raise ValueError(f"'{src}' needs a 'shape' or 'mass_shape' to compute the mass from")
        return self


# ------------------------------------------------------------------ base


class DofSpec(Section):
    mode: Literal["free", "prescribed", "fixed"] = "free"
    law: MotionLawSpec | None = None

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data):
        return {"mode": data} if isinstance(data, str) else data

    @model_validator(mode="after")
    def _law(self):
        if self.mode == "prescribed" and self.law is None:
            raise ValueError("mode = 'prescribed': expected a motion 'law'")
        if self.mode != "prescribed" and self.law is not None:
            raise ValueError(f"mode = {self.mode!r} takes no 'law' (use mode = 'prescribed')")
        return self


class BaseSpec(Section):
    """Modes of the reference body's degrees of freedom (world axes); left out: free."""

    x: DofSpec | None = None
    y: DofSpec | None = None
    z: DofSpec | None = None
    angle: DofSpec | None = None
    rx: DofSpec | None = None
    ry: DofSpec | None = None
    rz: DofSpec | None = None


# ------------------------------------------------------------------ fluid, domain, time


class ReynoldsSpec(Section):
    """``Re = velocity * length / nu``: the viscosity follows from the three."""

    value: PositiveFloat
    velocity: PositiveFloat
    length: PositiveFloat


class FluidSpec(Section):
    density: PositiveFloat = 1.0
    kinematic_viscosity: PositiveFloat | None = None
    reynolds: ReynoldsSpec | None = None

    @model_validator(mode="after")
    def _viscosity(self):
        _exactly_one(self, ("kinematic_viscosity", "reynolds"))
        return self

    @property
    def nu(self) -> float:
        if self.kinematic_viscosity is not None:
            return self.kinematic_viscosity
        r = self.reynolds
        return r.velocity * r.length / r.value


BCKind = Literal["periodic", "noslip", "slip", "inflow", "outflow"]


class FaceSpec(Section):
    kind: BCKind
    velocity: Vector | None = Field(None, description="lab-frame velocity (moving wall, inflow)")


Face = Union[BCKind, FaceSpec]
AxisBC = Union[BCKind, Annotated[list[Face], Field(min_length=2, max_length=2)]]


class BoundariesSpec(Section):
    """Per axis: one kind for both faces, or ``[low, high]``."""

    x: AxisBC
    y: AxisBC
    z: AxisBC | None = None


class DomainSpec(Section):
    size: list[PositiveFloat] = Field(min_length=2, max_length=3)
    origin: Vector | None = Field(None, description="world position of the domain's low corner")
    reference_at: Vector | None = Field(None, description="position of the reference body from the low corner")
    cells_per_length: PositiveInt | None = Field(None, description="cells per reference length 'length'")
    h: PositiveFloat | None = None
    boundaries: BoundariesSpec
    precision: Literal["float32", "float64"] = "float32"
    follow: list[bool] | None = Field(None, description="per axis: the frame follows the swimmer")
    symmetry: list[Literal["x-", "x+", "y-", "y+", "z-", "z+"]] | None = Field(
        None, description="slip faces that are mirror planes cutting the bodies (the half of a symmetric problem)")

    @model_validator(mode="after")
    def _choices(self):
        _exactly_one(self, ("origin", "reference_at"))
        _exactly_one(self, ("cells_per_length", "h"))
        return self


class TimeSpec(Section):
    period: PositiveFloat | None = Field(None, description="gait period")
    periods: PositiveFloat | None = Field(None, description="run length in periods")
    duration: PositiveFloat | None = Field(None, description="run length in time units")
    steps_per_period: PositiveInt | None = None
    dt: PositiveFloat | None = None
    chunk: PositiveInt = Field(50, description="steps per compiled chunk (outputs between chunks)")

    @model_validator(mode="after")
    def _choices(self):
        length = _exactly_one(self, ("periods", "duration"))
        step = _exactly_one(self, ("steps_per_period", "dt"))
        for k in (length, step):
            if k in ("periods", "steps_per_period") and self.period is None:
                raise ValueError(f"'{k}' needs the gait 'period'")
        return self


class SolverSpec(Section):
    advection: Literal["quick", "central", "upwind"] = "quick"
    time_scheme: Literal["rk2", "rk3"] = "rk2"
    mask_shift: float = Field(0.0, ge=0.0, le=1.5, description=(
        "cells by which the bodies' mask transition moves inward (0: the mask's 1/2 level on the "
        "surface; about 1 offsets the extra thickness the penalised band adds, docs/coupling.md)"))
    lift_origin: Literal["band", "surface"] = Field("band", description=(
        "where the surface-stress outputs sample the fluid: 'band', 2, 3 and 4 cells out from each "
        "cell of the mask's band; 'surface', as far out from the surface point nearest it (docs/power.md)"))


class OutputSpec(Section):
    """What the run driver (:func:`finray.runner.run_setup`) writes besides the time series."""

    snapshots: int = Field(0, ge=0, description="evenly spaced flow-field snapshots (0 or 1: the end only)")
    period_snapshots: int = Field(0, ge=0, le=100, description=(
        "flow-field snapshots evenly spaced over the last gait period, the last at the end "
        "(the paper's Fig. 6: five instants)"))
    checkpoint_every: PositiveInt = Field(10, description="chunks between checkpoints (and always at the end)")
    checkpoint_seconds: PositiveFloat = Field(600.0, description="wall-clock seconds between checkpoints")


# ------------------------------------------------------------------ the case


class CaseSpec(Section):
    """A whole case file."""

    name: str = Field(min_length=1)
    description: str = ""
    report: str | None = Field(None, description="name of a case report (headline numbers, plots)")
    dim: Literal[2, 3] = 2
    length: PositiveFloat = Field(1.0, description="reference length: body lengths, cells_per_length")
    units: Literal["SI", "case"] = Field("SI", description="SI (m, s, kg) or the case's own non-dimensional units")
    gravity: Vector | None = None
    bodies: list[BodySpec] = Field(min_length=1)
    base: BaseSpec = BaseSpec()
    fluid: FluidSpec
    domain: DomainSpec
    time: TimeSpec
    solver: SolverSpec = SolverSpec()
    output: OutputSpec = OutputSpec()
    quick: dict[str, Any] = Field(default_factory=dict, description="dotted-key overrides for --quick")

    @model_validator(mode="after")
    def _tree(self):
        d = self.dim
        seen: list[str] = []
        for i, b in enumerate(self.bodies):
            w = f"bodies[{i}]"
            if b.name in seen:
                raise ValueError(f"{w}.name = {b.name!r}: expected a unique name (repeated)")
            if i == 0:
                if b.parent is not None:
                    raise ValueError(f"{w}.parent = {b.parent!r}: the first body is the reference body B0 "
                                     "and has no parent")
                if b.hinge is not None:
                    raise ValueError(f"{w}.hinge: the reference body has no hinge (use [base] for its modes)")
            else:
                if b.parent is None:
                    raise ValueError(f"{w}.parent: missing; expected the name of an earlier body "
                                     f"({', '.join(seen)}); only the first body has no parent")
                if b.parent not in seen:
                    raise ValueError(f"{w}.parent = {b.parent!r}: expected the name of an earlier body "
                                     f"({', '.join(seen)})" + _suggest(b.parent, seen))
                if b.hinge is None:
                    raise ValueError(f"{w}.hinge: missing; expected a table with 'at' (or 'mdh') and 'mode'")
                h = b.hinge
                for k in ("at", "child_offset"):
                    v = getattr(h, k)
                    if v is not None and len(v) != d:
                        raise ValueError(f"{w}.hinge.{k} = {v}: expected {d} numbers (dim = {d})")
                if h.mdh is not None and d == 2:
                    raise ValueError(f"{w}.hinge.mdh: MDH placement is for 3D cases; use 'at' in 2D")
            seen.append(b.name)
            for k in ("shape", "mass_shape"):
                s = getattr(b, k)
                if s is not None:
                    _check_shape(s, d, f"{w}.{k}")
            if b.com is not None and len(b.com) != d:
                raise ValueError(f"{w}.com = {b.com}: expected {d} numbers (dim = {d})")
            if b.inertia is not None:
                ok = isinstance(b.inertia, float) if d == 2 else (
                    isinstance(b.inertia, list) and len(b.inertia) == 3 and all(len(r) == 3 for r in b.inertia))
                if not ok:
                    raise ValueError(f"{w}.inertia = {b.inertia}: expected "
                                     + ("a number I_zz (dim = 2)" if d == 2 else "a 3x3 table (dim = 3)"))
        dofs = ("x", "y", "angle") if d == 2 else ("x", "y", "z", "rx", "ry", "rz")
        for k in BaseSpec.model_fields:
            if getattr(self.base, k) is not None and k not in dofs:
                raise ValueError(f"base.{k}: not a degree of freedom in {d}D; expected some of {', '.join(dofs)}")
        if self.gravity is not None and len(self.gravity) != d:
            raise ValueError(f"gravity = {self.gravity}: expected {d} numbers (dim = {d})")
        dm = self.domain
        for k in ("size", "origin", "reference_at", "follow"):
            v = getattr(dm, k)
            if v is not None and len(v) != d:
                raise ValueError(f"domain.{k} = {v}: expected {d} entries (dim = {d})")
        if (dm.boundaries.z is None) != (d == 2):
            raise ValueError("domain.boundaries.z: " + ("expected for dim = 3" if d == 3 else "not used in 2D"))
        for f in dm.symmetry or ():
            if f[0] not in "xyz"[:d]:
                raise ValueError(f"domain.symmetry: {f!r} is not a face in {d}D")
        return self


def _check_shape(s, d, where):
    if isinstance(s, UnionShape):
        for i, p in enumerate(s.parts):
            if isinstance(p, FinRaysShape):
                raise ValueError(f"{where}.parts[{i}].type = 'fin_rays': expected a rigid shape "
                                 "(a fin is a body's shape of its own)")
            _check_shape(p, d, f"{where}.parts[{i}]")
    sd = shape_dim(s)
    if sd != d:
        raise ValueError(f"{where}.type = {s.type!r}: a {sd}D shape in a {d}D case")
    if isinstance(s, _Shape) and s.offset is not None and len(s.offset) != d:
        raise ValueError(f"{where}.offset = {s.offset}: expected {d} numbers (dim = {d})")
    if isinstance(s, FinRaysShape) and len(s.theta_chord) != len(s.chord):
        raise ValueError(f"{where}.chord: {len(s.chord)} values for {len(s.theta_chord)} ray angles "
                         "in 'theta_chord': expected as many")


def _suggest(word, choices) -> str:
    from finray.casefile.messages import closest

    hit = closest(word, choices)
    return f"; did you mean {hit!r}?" if hit else ""
