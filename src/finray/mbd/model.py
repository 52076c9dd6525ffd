"""The multibody model: a tree of bodies joined by one-DoF virtual hinges.

Topology is the paper's index vector ``a`` (section 2.1.1): ``parent[j]`` is the
antecedent of body ``j`` and exactly one body, the reference body B0, has parent
``-1``. Every other body hangs from its parent by a revolute hinge about the local
z axis; its pose in the parent frame is (eq. 2)::

    ^{a(j)}T_j(theta_j) = P_j  Rz(theta_j)  Q_j

with constant placements ``P_j`` (parent frame -> hinge frame) and ``Q_j`` (rotated
hinge frame -> body frame). Modified Denavit-Hartenberg parameters (eq. 1) give
``P = rot(x, alpha) trans(x, d) rot(z, q)`` and ``Q = trans(z, r)``
(:func:`finray.mbd.spatial.mdh_pose`); any rigid placement can be given instead.

Hinge modes: ``prescribed`` (a motion law; ``fixed`` is the law theta = 0),
``passive`` (torsional spring ``stiffness``, ``damping``, ``rest_angle``) and
``torque`` (a torque law; it may be combined with a spring and damper).
Base (reference body) modes, per degree of freedom in world axes: ``free``,
``prescribed`` (a law of time) or ``fixed`` (kept at its initial value).
DoF names: 2D ``x, y, angle``; 3D ``x, y, z, rx, ry, rz`` (rotations about the
world axes; in 3D prescribed rotations are given all three together, as
``R = Rz(rz) Ry(ry) Rx(rx)``).

:class:`Model` is an immutable pytree (the MuJoCo/Pinocchio split of model and
state): topology and modes are static metadata, numbers are leaves, so a stack of
models with the same topology can be ``vmap``-ed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from finray.errors import ModelError
from finray.mbd import spatial
from finray.mbd.inertia import MassProperties
from finray.mbd.motion import (
    Constant,
    ConstantTorque,
    MotionLaw,
    TorqueLaw,
    check_finite_law,
)

__all__ = [
    "Body",
    "Hinge",
    "Base",
    "Model",
    "build_model",
    "ModelBuilder",
    "BASE_DOFS",
    "HINGE_MODES",
    "BASE_MODES",
]

HINGE_MODES = ("prescribed", "fixed", "passive", "torque")
BASE_MODES = ("free", "prescribed", "fixed")
# DoF name -> index in the base generalized velocity [omega; v] (angular first)
BASE_DOFS = {
    2: {"angle": 0, "x": 1, "y": 2},
    3: {"rx": 0, "ry": 1, "rz": 2, "x": 3, "y": 4, "z": 5},
}


@dataclass
class Body:
    """A rigid body (or the rigid frame of a deformable one) and its mass properties."""

    name: str
    mass: MassProperties


@dataclass
class Hinge:
    """The one-DoF revolute hinge joining a body to its parent.

    ``parent_pose`` places the hinge frame in the parent frame, ``child_pose``
    places the body frame in the rotated hinge frame (homogeneous matrices of size
    dim + 1; use :meth:`at` or :meth:`mdh` to build them).
    """

    parent_pose: Any = None
    child_pose: Any = None
    mode: str = "fixed"
    law: MotionLaw | None = None
    stiffness: float = 0.0
    damping: float = 0.0
    rest_angle: float = 0.0
    torque: TorqueLaw | None = None

    @staticmethod
    def at(position, child_offset=None, angle=0.0, **kw) -> "Hinge":
        """Planar or spatial hinge at ``position`` in the parent frame.

        The hinge axis is the parent's z axis rotated by ``angle`` about it (2D), the
        body frame sits at ``child_offset`` from the hinge in the rotated hinge frame.
        """
        position = np.asarray(position, dtype=float)
        dim = position.shape[0]
        R = np.asarray(spatial.rot_2d(angle) if dim == 2 else spatial.rot_z(angle))
        P = np.asarray(spatial.pose(R, position))
        off = np.zeros(dim) if child_offset is None else np.asarray(child_offset, dtype=float)
        Q = np.asarray(spatial.pose(np.eye(dim), off))
        return Hinge(parent_pose=P, child_pose=Q, **kw)

    @staticmethod
    def mdh(alpha=0.0, d=0.0, q=0.0, r=0.0, **kw) -> "Hinge":
        """Spatial hinge placed by modified Denavit-Hartenberg parameters (eq. 1)."""
        P, Q = spatial.mdh_pose(alpha, d, q, r)
        return Hinge(parent_pose=np.asarray(P), child_pose=np.asarray(Q), **kw)


@dataclass
class Base:
    """Modes of the reference body's degrees of freedom (world axes).

    ``modes`` maps DoF names to ``free``/``prescribed``/``fixed``; names left out
    are ``free``. ``laws`` gives the law of each prescribed DoF.
    """

    modes: dict = field(default_factory=dict)
    laws: dict = field(default_factory=dict)

    @staticmethod
    def free() -> "Base":
        return Base()

    @staticmethod
    def fixed(dim: int) -> "Base":
        return Base(modes={k: "fixed" for k in BASE_DOFS[dim]})


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Model:
    """Immutable tree model. Index 0..N-1 follow the user's body list."""

    # --- leaves
    inertia: Any  # (N, n, n) spatial inertia about each body origin, body axes
    parent_pose: Any  # (N, d+1, d+1)
    child_pose: Any  # (N, d+1, d+1)
    stiffness: Any  # (N,)
    damping: Any  # (N,)
    rest_angle: Any  # (N,)
    mass: Any  # (N,)
    com: Any  # (N, d)
    volume: Any  # (N,)
    cob: Any  # (N, d)
    gravity: Any  # (d,)
    fluid_density: Any  # ()
    laws: tuple  # per body; Constant(0) where not prescribed
    torque_laws: tuple  # per body; ConstantTorque(0) where none
    base_laws: tuple  # per base DoF (generalized-velocity order)
    # --- static metadata
    dim: int = field(metadata=dict(static=True), default=2)
    names: tuple = field(metadata=dict(static=True), default=())
    parent: tuple = field(metadata=dict(static=True), default=())
    order: tuple = field(metadata=dict(static=True), default=())
    hinge_mode: tuple = field(metadata=dict(static=True), default=())
    base_mode: tuple = field(metadata=dict(static=True), default=())

    # ------------------------------------------------------------------ queries
    @property
    def n_bodies(self) -> int:
        return len(self.names)

    @property
    def root(self) -> int:
        return self.order[0]

    @property
    def nv(self) -> int:
        return spatial.motion_size(self.dim)

    def is_free_hinge(self, j: int) -> bool:
        return self.hinge_mode[j] in ("passive", "torque")

    @property
    def free_hinges(self) -> tuple:
        return tuple(j for j in self.order[1:] if self.is_free_hinge(j))

    @property
    def prescribed_hinges(self) -> tuple:
        return tuple(j for j in self.order[1:] if not self.is_free_hinge(j))

    @property
    def free_base_dofs(self) -> tuple:
        return tuple(i for i, m in enumerate(self.base_mode) if m == "free")

    @property
    def constrained_base_dofs(self) -> tuple:
        return tuple(i for i, m in enumerate(self.base_mode) if m != "free")

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ModelError(f"no body named {name!r}; bodies are {list(self.names)}") from None

    def children(self, j: int) -> tuple:
        return tuple(i for i, p in enumerate(self.parent) if p == j)

    def total_mass(self) -> float:
        return float(np.sum(np.asarray(self.mass)))

    def replace(self, **kw) -> "Model":
        return dataclasses.replace(self, **kw)

    def rerooted(self, new_root: int | str) -> "Model":
        """The same mechanism with another reference body (all base DoFs free).

        Hinges on the path between the old and the new reference body are reversed:
        ``^{a}T_j = P Rz(theta) Q`` becomes ``^{j}T_a = Q^-1 Rz(-theta) P^-1`` with the
        law, rest angle and torque negated.
        """
        from finray.mbd.reroot import reroot

        return reroot(self, new_root)


# ---------------------------------------------------------------------- building


def _topological_order(parent: Sequence[int], names: Sequence[str]) -> tuple:
    n = len(parent)
    roots = [j for j, p in enumerate(parent) if p == -1]
    if len(roots) != 1:
        raise ModelError(
            f"the parent vector must have exactly one reference body (parent -1), found {len(roots)}: "
            f"{[names[r] for r in roots]}"
        )
    for j, p in enumerate(parent):
        if p != -1 and not (0 <= p < n):
            raise ModelError(f"body {names[j]!r}: parent index {p} is out of range 0..{n - 1}")
        if p == j:
            raise ModelError(f"body {names[j]!r} is its own parent")
    for j in range(n):  # walk up from every body: a cycle never reaches the root
        seen, k = set(), j
        while k != -1:
            if k in seen:
                cyc = [names[i] for i in sorted(seen)]
                raise ModelError(f"the parent vector has a cycle through bodies {cyc}")
            seen.add(k)
            k = parent[k]
    order, frontier = [], [roots[0]]
    while frontier:
        j = frontier.pop(0)
        order.append(j)
        frontier.extend(i for i, p in enumerate(parent) if p == j)
    return tuple(order)


def _check_mass(mp: MassProperties, dim: int, name: str):
    if not isinstance(mp, MassProperties):
        raise ModelError(f"body {name!r}: mass properties must be a MassProperties, got {type(mp).__name__}")
    if mp.dim != dim:
        raise ModelError(f"body {name!r}: centre of mass has {mp.dim} components, the model is {dim}D")
    if not np.isfinite(mp.mass) or mp.mass < 0:
        raise ModelError(f"body {name!r}: mass must be >= 0, got {mp.mass}")
    inertia = np.asarray(mp.inertia, dtype=float)
    if not np.all(np.isfinite(inertia)) or not np.all(np.isfinite(mp.com)):
        raise ModelError(f"body {name!r}: inertia and centre of mass must be finite")
    if dim == 2:
        izz = float(inertia.reshape(()))
        if izz < 0 or (mp.mass > 0 and izz <= 0):
            raise ModelError(f"body {name!r}: inertia I_zz must be positive, got {izz}")
    else:
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, atol=1e-12 * (1 + abs(inertia).max())):
            raise ModelError(f"body {name!r}: inertia must be a symmetric 3x3 tensor")
        ev = np.linalg.eigvalsh(inertia)
        if mp.mass > 0 and ev.min() <= 0:
            raise ModelError(
                f"body {name!r}: inertia tensor is not positive definite (eigenvalues {ev.tolist()})"
            )
        if mp.mass == 0 and ev.min() < 0:
            raise ModelError(f"body {name!r}: inertia tensor has negative eigenvalues {ev.tolist()}")
        s = ev.sum()
        if mp.mass > 0 and 2 * ev.max() > s * (1 + 1e-9):
            raise ModelError(
                f"body {name!r}: principal moments {ev.tolist()} violate the triangle inequality"
            )
    if mp.volume < 0 or not np.isfinite(mp.volume):
        raise ModelError(f"body {name!r}: volume must be >= 0, got {mp.volume}")


def _check_pose(T, dim, where):
    T = np.asarray(T, dtype=float)
    if T.shape != (dim + 1, dim + 1):
        raise ModelError(f"{where}: placement must be a {dim + 1}x{dim + 1} homogeneous matrix, got shape {T.shape}")
    R = T[:dim, :dim]
    if not np.all(np.isfinite(T)) or not np.allclose(R @ R.T, np.eye(dim), atol=1e-9) or np.linalg.det(R) < 0:
        raise ModelError(f"{where}: placement rotation is not a proper rotation matrix")
    return T


def build_model(
    bodies: Sequence[Body],
    parent: Sequence[int],
    hinges: Sequence[Hinge | None],
    base: Base | None = None,
    dim: int = 2,
    gravity=None,
    fluid_density: float = 0.0,
    law_horizon: float = 10.0,
) -> Model:
    """Validate the description and build a :class:`Model`.

    ``hinges[j]`` joins body ``j`` to ``parent[j]`` (``None`` for the reference body).
    Raises :class:`ModelError` naming the body or hinge at fault.
    """
    if dim not in (2, 3):
        raise ModelError(f"dim must be 2 or 3, got {dim}")
    n = len(bodies)
    if n == 0:
        raise ModelError("a model needs at least one body")
    names = tuple(b.name for b in bodies)
    if len(set(names)) != n:
        dup = sorted({x for x in names if names.count(x) > 1})
        raise ModelError(f"body names must be unique; repeated: {dup}")
    parent = tuple(int(p) for p in parent)
    if len(parent) != n or len(hinges) != n:
        raise ModelError(f"got {n} bodies, {len(parent)} parent entries and {len(hinges)} hinges")
    order = _topological_order(parent, names)
    for b in bodies:
        _check_mass(b.mass, dim, b.name)
    total = sum(b.mass.mass for b in bodies)
    if total <= 0:
        raise ModelError(f"the total mass must be positive, got {total}")

    eye = np.eye(dim + 1)
    modes, laws, tlaws = [], [], []
    P, Q = [], []
    k = np.zeros(n)
    c = np.zeros(n)
    rest = np.zeros(n)
    for j in range(n):
        h = hinges[j]
        bname = names[j]
        if parent[j] == -1:
            modes.append("root")
            laws.append(Constant(0.0))
            tlaws.append(ConstantTorque(0.0))
            P.append(eye)
            Q.append(eye)
            continue
        where = f"hinge of body {bname!r}"
        if h is None:
            h = Hinge(mode="fixed")
        if h.mode not in HINGE_MODES:
            raise ModelError(f"{where}: unknown hinge mode {h.mode!r}; expected one of {list(HINGE_MODES)}")
        P.append(eye if h.parent_pose is None else _check_pose(h.parent_pose, dim, where))
        Q.append(eye if h.child_pose is None else _check_pose(h.child_pose, dim, where))
        for val, nm in ((h.stiffness, "stiffness"), (h.damping, "damping")):
            if not np.isfinite(val) or val < 0:
                raise ModelError(f"{where}: {nm} must be >= 0, got {val}")
        if not np.isfinite(h.rest_angle):
            raise ModelError(f"{where}: rest_angle must be finite")
        if h.mode == "prescribed":
            if h.law is None:
                raise ModelError(f"{where}: a prescribed hinge needs a motion law")
            check_finite_law(h.law, where, horizon=law_horizon)
            laws.append(h.law)
        else:
            if h.mode != "fixed" and h.law is not None:
                raise ModelError(f"{where}: a {h.mode} hinge takes no motion law (use mode 'prescribed')")
            laws.append(Constant(0.0) if h.law is None else h.law)
        if h.mode == "torque" and h.torque is None:
            raise ModelError(f"{where}: a torque-driven hinge needs a torque law")
        if h.mode in ("prescribed", "fixed") and h.torque is not None:
            raise ModelError(f"{where}: a {h.mode} hinge takes no torque law")
        tlaws.append(ConstantTorque(0.0) if h.torque is None else h.torque)
        modes.append("prescribed" if h.mode == "fixed" else h.mode)
        k[j], c[j], rest[j] = h.stiffness, h.damping, h.rest_angle

    base = base or Base()
    dofs = BASE_DOFS[dim]
    bmodes = ["free"] * len(dofs)
    blaws = [Constant(0.0) for _ in dofs]
    for name, mode in base.modes.items():
        if name not in dofs:
            raise ModelError(f"base: unknown degree of freedom {name!r}; expected one of {list(dofs)}")
        if mode not in BASE_MODES:
            raise ModelError(f"base DoF {name!r}: unknown mode {mode!r}; expected one of {list(BASE_MODES)}")
        bmodes[dofs[name]] = mode
    for name, law in base.laws.items():
        if name not in dofs:
            raise ModelError(f"base: unknown degree of freedom {name!r}; expected one of {list(dofs)}")
        if bmodes[dofs[name]] != "prescribed":
            raise ModelError(f"base DoF {name!r} has a law but its mode is {bmodes[dofs[name]]!r}")
        check_finite_law(law, f"base DoF {name!r}", horizon=law_horizon)
        blaws[dofs[name]] = law
    for name, i in dofs.items():
        if bmodes[i] == "prescribed" and name not in base.laws:
            raise ModelError(f"base DoF {name!r} is prescribed but has no law")
    if dim == 3:
        rot = [bmodes[i] for i in range(3)]
        if "prescribed" in rot and any(m != "prescribed" for m in rot):
            raise ModelError(
                "base: in 3D the rotations rx, ry, rz are prescribed all together or not at all "
                f"(got {dict(zip(('rx', 'ry', 'rz'), rot))}); use 'fixed' for a locked rotation"
            )

    if gravity is None:
        gravity = np.zeros(dim)
    gravity = np.asarray(gravity, dtype=float)
    if gravity.shape != (dim,) or not np.all(np.isfinite(gravity)):
        raise ModelError(f"gravity must be a finite vector of {dim} components")
    if not np.isfinite(fluid_density) or fluid_density < 0:
        raise ModelError(f"fluid_density must be >= 0, got {fluid_density}")

    inertia = np.stack(
        [np.asarray(spatial.spatial_inertia(b.mass.mass, b.mass.com, b.mass.inertia)) for b in bodies]
    )
    model = Model(
        inertia=jnp.asarray(inertia),
        parent_pose=jnp.asarray(np.stack(P)),
        child_pose=jnp.asarray(np.stack(Q)),
        stiffness=jnp.asarray(k),
        damping=jnp.asarray(c),
        rest_angle=jnp.asarray(rest),
        mass=jnp.asarray([b.mass.mass for b in bodies]),
        com=jnp.asarray(np.stack([np.asarray(b.mass.com, dtype=float) for b in bodies])),
        volume=jnp.asarray([b.mass.volume for b in bodies]),
        cob=jnp.asarray(np.stack([b.mass.cob() for b in bodies])),
        gravity=jnp.asarray(gravity),
        fluid_density=jnp.asarray(float(fluid_density)),
        laws=tuple(laws),
        torque_laws=tuple(tlaws),
        base_laws=tuple(blaws),
        dim=dim,
        names=names,
        parent=parent,
        order=order,
        hinge_mode=tuple(modes),
        base_mode=tuple(bmodes),
    )
    _check_free_hinges_have_inertia(model)
    return model


def _check_free_hinges_have_inertia(model: Model):
    """A passive or torque hinge must carry some inertia about its axis."""
    for j in model.free_hinges:
        sub = [j]
        i = 0
        while i < len(sub):
            sub.extend(model.children(sub[i]))
            i += 1
        m = sum(float(model.mass[s]) for s in sub)
        rot = sum(float(jnp.trace(model.inertia[s][: (1 if model.dim == 2 else 3), : (1 if model.dim == 2 else 3)])) for s in sub)
        if m <= 0 and rot <= 0:
            raise ModelError(
                f"hinge of body {model.names[j]!r} is {model.hinge_mode[j]} but carries no mass: "
                "its acceleration is undefined"
            )


class ModelBuilder:
    """Build a tree body by body; the first body added is the reference body B0.

    >>> b = ModelBuilder(dim=2)
    >>> b.add_body("mid", inertia.ellipse(1.0, 0.1, 1.0))
    >>> b.add_body("tail", inertia.ellipse(1.0, 0.1, 1.0), parent="mid",
    ...            hinge=Hinge.at([0.6, 0.0], [0.6, 0.0], mode="prescribed", law=Sinusoid()))
    >>> model = b.build()
    """

    def __init__(self, dim: int = 2, gravity=None, fluid_density: float = 0.0):
        self.dim = dim
        self.gravity = gravity
        self.fluid_density = fluid_density
        self._bodies: list[Body] = []
        self._parent: list[int] = []
        self._hinges: list[Hinge | None] = []
        self.base = Base()

    def add_body(self, name: str, mass: MassProperties, parent: str | None = None, hinge: Hinge | None = None):
        if parent is None:
            if self._bodies:
                raise ModelError(f"body {name!r}: only the first body may have no parent")
            p = -1
        else:
            names = [b.name for b in self._bodies]
            if parent not in names:
                raise ModelError(f"body {name!r}: unknown parent {parent!r}; known bodies {names}")
            p = names.index(parent)
        self._bodies.append(Body(name, mass))
        self._parent.append(p)
        self._hinges.append(hinge)
        return self

    def set_base(self, base: Base):
        self.base = base
        return self

    def build(self, **kw) -> Model:
        return build_model(
            self._bodies, self._parent, self._hinges, self.base, dim=self.dim,
            gravity=self.gravity, fluid_density=self.fluid_density, **kw,
        )

