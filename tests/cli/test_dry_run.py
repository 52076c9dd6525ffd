"""``finray run ... --dry-run`` / ``--estimate``: the run's own checks, a description, nothing written."""

from __future__ import annotations

import math

import pytest

from finray import FinrayError
from finray.cases import get_case
from finray.cli import main
from finray.preflight import describe, preflight


def test_dry_run_describes_the_set_up_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "three-link", "--quick", "--dry-run"]) == 0
    out = capsys.readouterr().out
    setup = get_case("three-link").build(quick=True)
    nx, ny = setup.grid.shape
    assert f"{nx} x {ny} cells ({nx * ny:,})" in out
    assert f"{setup.n_steps} steps" in out and "3 with a shape (B0, B1, B2)" in out
    # the thinnest link: the ellipse's width over h, as the run's thickness check computes it
    assert f"thinnest {0.1 / setup.grid.h:.1f} cells (B0)" in out
    assert "x: noslip / outflow; y: noslip / noslip" in out
    assert list(tmp_path.iterdir()) == []  # no results folder, no file


@pytest.mark.parametrize("setting,says", [
    ("domain.cells_per_length=8", "'B0' is 0.80 cells thick"),
    ("bodies[1].hinge.child_offset=[-0.2,0.0]", "overlap"),
    ("time.steps_per_period=20", "exceeds the viscous stability limit"),
])
def test_dry_run_stops_where_the_run_would_stop_before_its_first_step(setting, says, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "three-link", "--quick", "--dry-run", "--set", setting]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_dry_run_of_a_sweep_names_the_value_that_fails(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "three-link", "--quick", "--dry-run", "--sweep", "domain.cells_per_length=24,8"]) == 2
    cap = capsys.readouterr()
    assert "domain.cells_per_length = 24: checked" in cap.out  # the good value is described first
    assert "domain.cells_per_length = 8: body 'B0' is 0.80 cells thick" in cap.err


def test_dry_run_of_a_fluid_validation_case_checks_its_parameters(capsys):
    assert main(["run", "cylinder-re100", "--quick", "--dry-run"]) == 0
    assert "parameters checked" in capsys.readouterr().out
    assert main(["run", "cylinder-re100", "--quick", "--dry-run", "--set", "res=-4"]) == 2
    assert "parameter 'res' must be a whole number >= 1, got -4" in capsys.readouterr().err
    assert main(["run", "cylinder-re100", "--quick", "--dry-run", "--set", "resolution=32"]) == 2
    assert "has no parameter 'resolution'" in capsys.readouterr().err


def test_estimate_times_the_coupled_step_and_adds_the_start():
    """The estimate compiles and times a chunk of the run's own step; the run's time is its start
    (checks, initial state, compilation) plus its steps at the measured rate."""
    ov = {"domain.size": [5.0, 4.0], "domain.reference_at": [2.5, 2.0]}
    setup = get_case("three-link").build(quick=True, overrides=ov)
    pf = preflight(setup, estimate=True, steps=2)
    assert pf.timed_steps == 2 and pf.step_s > 0 and pf.compile_s > 0
    assert pf.start_s >= pf.compile_s
    assert math.isclose(pf.run_s, pf.start_s + setup.n_steps * pf.step_s, rel_tol=1e-12)
    assert pf.chunk_bytes is None or pf.chunk_bytes > 8 * pf.cells  # at least the velocity and pressure
    assert "ms per step" in describe(pf)
    plain = preflight(setup)
    assert plain.step_s is None and "ms per step" not in describe(plain)


@pytest.mark.parametrize("steps", [0, -3, 2.5, True])
def test_estimate_refuses_a_number_of_steps_that_is_not_a_whole_positive_number(steps):
    setup = get_case("three-link").build(quick=True)
    with pytest.raises(FinrayError, match=f"whole number >= 1, got {steps!r}"):
        preflight(setup, estimate=True, steps=steps)
