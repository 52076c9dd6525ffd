"""What one coupled run needs, whoever built it: a case file, a shipped case or Python.

The data flows one way (README): case description -> :class:`CoupledSetup` (model,
shapes, grid, fluid parameters, initial state, time stepping) -> the run driver
(:mod:`finray.runner`) -> a run folder -> a case report (headline numbers, plots).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd.model import Model
from finray.mbd.state import State

__all__ = ["CoupledSetup"]


@dataclasses.dataclass(frozen=True)
class CoupledSetup:
    """A coupled fluid-multibody run, ready to go.

    ``shapes[j]`` is body ``j``'s signed-distance shape in its own frame (``None``:
    the fluid does not see the body). ``period`` is the gait period (None for a
    run without one), ``body_length`` the length used for speeds in body lengths.
    ``follow[a]``: the fluid frame follows the swimmer along axis ``a``; ``symmetry``: slip faces
    that are mirror planes cutting the bodies (``("z-",)``: the grid holds the half of a problem
    symmetric about that face; :func:`finray.coupling.check_mirror_symmetry`).
    ``units``: "SI" or "case" (the case's own non-dimensional units).
    ``params`` are the flat parameters the setup was built from (kept with the run
    so that it can be rebuilt, e.g. to resume). ``spec``: the validated case file it was
    built from (:class:`finray.casefile.CaseSpec`; None for a set-up made in Python), which
    the run folder keeps as ``case.toml``.
    """

    name: str
    model: Model
    shapes: tuple
    grid: Grid
    flow: flow.FlowParams
    state: State
    dt: float
    n_steps: int
    config: flow.StepConfig = flow.StepConfig()
    chunk: int = 50
    period: float | None = None
    body_length: float = 1.0
    follow: tuple[bool, ...] | None = None
    symmetry: tuple = ()
    units: str = "SI"  # "SI" or "case" (non-dimensional): the units written with the time series
    params: dict[str, Any] = dataclasses.field(default_factory=dict)
    spec: Any = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def t_end(self) -> float:
        return float(self.state.t) + self.n_steps * self.dt
