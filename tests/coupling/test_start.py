"""The start of a coupled run runs as a few compiled programs, not op by op.

The host-side checks (:func:`finray.coupling.validate_swimmer`: poses, masks, window edges,
mirror symmetry), the initial field (:func:`finray.coupling.initial_fluid`) and the snapshot
fields (:func:`finray.runner.snapshot_fields`) evaluate the tree and the masks once per run.
Run op by op, JAX compiles each of their small operations on its own: the validation of the
three-link swimmer compiled 193 programs that way, that of the caudal-cupping set-up 398 (its
mirror-symmetry check among them), the initial fields 74 and 146 (measured before they were
made compiled programs; now 8 and 21, 4 and 5). The counts are deterministic; the bounds
leave room for small changes but not for a return to op-by-op evaluation.
"""

from __future__ import annotations

import logging

import jax
import numpy as np
import pytest

from finray import coupling, runner
from finray.bodies import window as win
from finray.cases import get_case


class _CompileCounter(logging.Handler):
    def __init__(self):
        super().__init__()
        self.n = 0

    def emit(self, record):
        if "Finished XLA compilation" in record.getMessage():
            self.n += 1

    def take(self) -> int:
        n, self.n = self.n, 0
        return n


@pytest.fixture
def compiles():
    counter, log = _CompileCounter(), logging.getLogger("jax")
    log.addHandler(counter)
    try:
        with jax.log_compiles(True):
            yield counter
    finally:
        log.removeHandler(counter)


@pytest.mark.parametrize("name, overrides", [("three-link", {}), ("caudal-cupping", {"st": 0.3})])
def test_start_of_a_run_compiles_a_few_programs(compiles, name, overrides):
    s = get_case(name).build(quick=True, overrides=overrides)
    plan = win.plan_windows(s.grid, s.shapes, lift=s.config.lift, names=s.model.names, symmetry=s.symmetry)
    assert bool(plan.mirror) == (name == "caudal-cupping")  # the mirror-symmetry check runs there
    jax.clear_caches()
    compiles.take()
    frame = np.zeros(s.grid.ndim)
    coupling.validate_swimmer(s.model, s.shapes, s.grid, s.state, frame=frame, windows=plan, symmetry=s.symmetry)
    n_validate = compiles.take()
    fluid = coupling.initial_fluid(s.model, s.shapes, s.grid, s.state)
    n_initial = compiles.take()
    fields = runner.snapshot_fields(s, coupling.CoupledState(s.state, fluid, jax.numpy.zeros(s.grid.ndim)))
    n_snapshot = compiles.take()
    # the caches were cleared, so the compiled programs are compiled again: the counter sees them
    assert n_validate >= 1 and n_initial >= 1
    assert n_validate <= 40, n_validate
    assert n_initial <= 10, n_initial
    assert n_snapshot <= 6, n_snapshot
    # and they still compute: the solid mask holds the bodies, the initial field is finite
    assert fields["solid"].max() > 0.99 and np.all(np.isfinite(fields["velocity"]))
