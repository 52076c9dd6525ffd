"""Tree-like multibody dynamics (reference paper section 2.1).

Data flow: :mod:`model` (bodies, hinges, base modes) -> :mod:`state` ->
:mod:`kinematics` (forward recursion, eqs. 9-12) -> :mod:`dynamics` (backward
recursion and base acceleration, eqs. 4-7) -> :mod:`integrate` (RK4, eq. 15).
The engine knows nothing about grids: fluid models enter as per-body wrenches.
"""

from finray.mbd import inertia, motion, spatial
from finray.mbd.dynamics import Dynamics, hybrid_dynamics, inverse_dynamics
from finray.mbd.integrate import Record, record, rk4_step, simulate, state_derivative
from finray.mbd.kinematics import (
    centre_of_mass,
    forward_kinematics,
    kinetic_energy,
    momentum,
    world_twists,
    zero_momentum_velocity,
)
from finray.mbd.model import Base, Body, Hinge, Model, ModelBuilder, build_model
from finray.mbd.projection import Projection, momentum_projection
from finray.mbd.reroot import reroot, rerooted_state
from finray.mbd.state import State, impose_prescribed, initial_state

__all__ = [
    "inertia", "motion", "spatial",
    "Base", "Body", "Hinge", "Model", "ModelBuilder", "build_model",
    "State", "initial_state", "impose_prescribed",
    "forward_kinematics", "world_twists", "momentum", "centre_of_mass", "kinetic_energy",
    "zero_momentum_velocity",
    "Dynamics", "hybrid_dynamics", "inverse_dynamics",
    "rk4_step", "simulate", "state_derivative", "Record", "record",
    "reroot", "rerooted_state",
    "Projection", "momentum_projection",
]
