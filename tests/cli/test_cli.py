"""The command line: a quick run writes its outputs; bad input gives one clear line."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import runpy
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from finray.cli import main


def _run(*args):
    """``python -m finray.cli args`` in a new process (the entry point itself)."""
    return subprocess.run([sys.executable, "-m", "finray.cli", *args], capture_output=True, text=True)


class _Ran(NamedTuple):
    returncode: int
    stderr: str


def _cli(*args) -> _Ran:
    """``finray args`` in this process, as :func:`_run` gives it: its exit status and what it
    wrote to stderr. An exception that escapes ``main`` (a traceback) fails the test."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(list(args))
        except SystemExit as stop:  # argparse's own errors
            code = stop.code
    return _Ran(code, err.getvalue())


def test_cases_lists_three_link_vacuum(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out
    assert "three-link-vacuum" in out


def test_quick_run_writes_summary_timeseries_and_plots(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "three-link-vacuum", "--quick", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finray_version"]
    assert summary["parameters"]["periods"] == 2.0
    head = summary["headline"]
    # the vacuum swimmer keeps its centre of mass: drift at RK4 round-off
    assert head["com_drift"] < 1e-7
    # the middle body oscillates in a range set by the gait (the paper reports -0.8..0.2 in fluid)
    assert -1.0 < head["alpha_min"] < -0.3 and 0.0 < head["alpha_max"] < 0.4
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    for c in ["t", "x", "y", "angle", "u", "v", "omega", "com_x", "com_y"]:
        assert c in cols
    data = np.array(rows[1:], dtype=float)
    assert data.shape[0] == 201 and np.all(np.isfinite(data))
    assert (out / "angle.png").stat().st_size > 1000
    assert (out / "trajectory.png").stat().st_size > 1000


def test_unknown_case_lists_known_ones():
    r = _run("run", "three-lnk-vacuum")
    assert r.returncode == 2
    assert "unknown case 'three-lnk-vacuum'" in r.stderr and "three-link-vacuum" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("setting,message", [
    ("periods=-1", "'periods' must be positive"),
    ("peroids=3", "has no parameter 'peroids'"),
    ("omega=fast", "'omega' = 'fast' should be float"),
    ("aspect", "--set expects key=value"),
])
def test_bad_parameters_give_one_line_errors(setting, message, tmp_path):
    r = _cli("run", "three-link-vacuum", "--quiet", "--out", str(tmp_path), "--set", setting)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr


def test_a_bad_setting_fails_before_the_run_is_announced_or_its_folder_made(tmp_path):
    out = tmp_path / "never"
    r = _cli("run", "three-link", "--out", str(out), "--set", "tme.periods=2")  # progress on
    assert r.returncode == 2 and "did you mean 'time'" in r.stderr and "Traceback" not in r.stderr
    assert "running" not in r.stderr and not out.exists()


def test_model_errors_reach_the_cli_without_traceback(tmp_path):
    r = _cli("run", "three-link-vacuum", "--quiet", "--out", str(tmp_path), "--set", "a=0")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "'a' must be positive" in r.stderr
    # a non-finite gait amplitude is caught by the model builder, which names the hinge
    r = _cli("run", "three-link-vacuum", "--quiet", "--out", str(tmp_path), "--set", "amplitude=nan")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "hinge of body 'B1'" in r.stderr and "not finite" in r.stderr


def test_fluid_validation_case_runs_quick(tmp_path):
    out = tmp_path / "tg"
    assert main(["run", "taylor-green-2d", "--quick", "--quiet", "--out", str(out)]) == 0
    head = json.loads((out / "summary.json").read_text())["headline"]
    assert head["order_space"] >= 1.9 and head["order_time"] >= 1.9  # issue 3 thresholds


@pytest.mark.optimised
def test_three_link_in_fluid_quick_matches_the_published_angle_range(tmp_path):
    """One period at a coarse resolution: the middle body's rotation already spans most of the
    paper's range (Fig. 5a, about -0.8..0.2 rad) and the swimmer drifts toward +x, -y."""
    out = tmp_path / "tl"
    assert main(["run", "three-link", "--quick", "--quiet", "--out", str(out)]) == 0
    head = json.loads((out / "summary.json").read_text())["headline"]
    assert -0.9 < head["alpha_min"] < -0.5 and 0.05 < head["alpha_max"] < 0.3
    assert head["alpha_range_per_period"] == [[head["alpha_min"], head["alpha_max"]]]  # the one period
    # the swing within the period, against the paper's 1.0 rad (measured here 0.878; 0.93 once the
    # gait has settled, docs/coupling.md); coarse grid and first period: within 0.2 rad
    assert head["alpha_swing_per_period"] == [head["alpha_swing"]]
    assert head["alpha_swing"] == pytest.approx(head["alpha_max"] - head["alpha_min"], abs=1e-12)
    assert head["paper_alpha_swing"] == pytest.approx(1.0) and abs(head["alpha_swing"] - 1.0) < 0.2
    assert head["mean_u"] > 0 and head["mean_v"] < 0
    for p in ("angle.png", "trajectory.png", "kinematics.png", "vorticity.png", "vorticity_instants.png",
              "vorticity.gif", "timeseries.csv"):
        assert (out / p).exists()
    from PIL import Image

    with Image.open(out / "vorticity.gif") as gif:  # one frame per snapshot (five below)
        assert gif.n_frames == 5
    # the shipped case file's [output] applies to the named case too: period_snapshots = 5, the
    # vorticity at five instants of the (only) period (paper Fig. 6), the last at the end
    meta = json.loads((out / "run.json").read_text())
    assert meta["options"]["period_snapshots"] == 5
    assert sorted(p.name for p in (out / "fields").glob("*.vti")) == [f"step_{k:06d}.vti" for k in (100, 200, 300, 400, 500)]
    # the folder keeps the case file as it ran (the quick variant applied): it rebuilds the same set-up
    from finray.casefile import load_setup
    from finray.cases import get_case

    text = (out / "case.toml").read_text()
    assert text.startswith("# finray case file, resolved from the shipped case three-link with --quick")
    again, ran = load_setup(out / "case.toml"), get_case("three-link").build(quick=True)
    assert (again.grid.shape, again.grid.h, again.dt, again.n_steps) == (ran.grid.shape, ran.grid.h, ran.dt, ran.n_steps)
    assert again.model.names == ran.model.names and again.flow.nu == ran.flow.nu


@pytest.mark.parametrize("option, message", [(("--snapshots", "-1"), "snapshots must be 0 or more"),
                                             (("--checkpoint-every", "0"), "checkpoint_every must be at least 1")])
def test_bad_run_options_give_one_line_errors(option, message, tmp_path):
    r = _cli("run", "three-link", "--quick", "--quiet", "--out", str(tmp_path), *option)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("args, says", [
    (["--case", "no-such-case"], "unknown case 'no-such-case'"),
    (["--case", "cylinder-re40"], "not a coupled case"),
    (["--case", "pufferfish", "--set", "domain.h"], "--set expects KEY=VALUE, got 'domain.h'"),
    (["--repeats", "0"], "--repeats must be at least 1, got 0"),
    (["--top", "0"], "--top must be at least 1, got 0"),
])
def test_coupled_step_benchmark_case_option_bad_input(args, says):
    """``benchmarks/coupled_step.py``: a bad case name, a case without bodies, a malformed
    ``--set`` or no timed pair stops with one line naming it, before anything is compiled."""
    _assert_benchmark_refuses("coupled_step.py", args, says)


BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _assert_benchmark_refuses(script, args, says):
    """``python benchmarks/<script> args`` exits with status 2 and the one-line message ``says``.

    The script runs in this process, as ``python`` runs it (``__main__``, its folder first on
    ``sys.path``, ``sys.argv`` set), so that each of these checks costs no new interpreter and
    JAX start (about 4 s each on 2 cores). Any exception other than the exit, the in-process
    form of a traceback, fails the test."""
    path = BENCHMARKS / script
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stderr(io.StringIO()) as err, \
            contextlib.redirect_stdout(io.StringIO()):
        mp.setattr(sys, "argv", [str(path), *args])
        mp.syspath_prepend(str(BENCHMARKS))
        with pytest.raises(SystemExit) as stop:
            runpy.run_path(str(path), run_name="__main__")
    assert stop.value.code == 2, err.getvalue()
    assert says in err.getvalue()


@pytest.mark.parametrize("script, args, says", [
    ("pufferfish_drag.py", ["--h", "-0.001"], "--h must be positive, got -0.001"),
    ("pufferfish_drag.py", ["--bl-per-s", "1.71,fast"], "--bl-per-s expects comma-separated numbers, got '1.71,fast'"),
    ("pufferfish_drag.py", ["--bl-per-s", "0"], "--bl-per-s must be positive, got 0"),
    ("pufferfish_drag.py", ["--fin-cells", "1.5"], "--fin-cells must be at least 2"),
    ("pufferfish_drag.py", ["--steps-per-period", "400"], "--steps-per-period needs --beat"),
    ("pufferfish_drag.py", ["--set", "bodies[1].shape.theta_chord=[0.6,fast]"], "theta_chord"),
    ("pufferfish_drag.py", ["--beat", "--steps-per-period", "0"], "got 0"),
    ("thin_plate.py", ["--cfl", "1.5"], "--cfl must lie in (0, 1], got 1.5"),
    ("thin_plate.py", ["--cells", "2,0.5"], "--cells must be at least 1"),
    ("thin_plate.py", ["--offsets", "half"], "expect comma-separated numbers"),
    ("thin_plate.py", ["--sweep", "0.1,-0.4"], "--sweep speeds must be positive, got 0.1,-0.4"),
    ("thin_plate.py", ["--resolve", "3", "--chord-cells", "8,x"], "--chord-cells expects comma-separated whole numbers"),
    ("thin_plate.py", ["--resolve", "-1"], "--resolve expects a sideways speed V/U >= 0, got -1.0"),
    ("thin_plate.py", ["--resolve", "3", "--chord-cells", "2"], "--chord-cells must be at least 4, got 2"),
    ("thin_plate.py", ["--resolve", "3", "--thickness", "0.1"], "give at least one cell at each resolution, got 0.1"),
    ("fluid_step.py", ["--sphere", "14", "2"], "--sphere needs at least 4 cells per diameter, got 2"),
    ("fluid_step.py", ["--sphere", "7", "--quarter", "--sphere-domain", "10", "5"], "--quarter needs D/h * LYZ / 2 to be a whole number"),
    ("fluid_step.py", ["--sphere", "10", "--sphere-domain", "4", "6"], "need X0 >= 1, LX >= X0 + 2 and LYZ >= 1.5"),
    ("fluid_step.py", ["--sphere", "10", "--sphere-t-end", "0"], "--sphere-t-end must be positive, got 0"),
    ("fluid_step.py", ["--quarter"], "--quarter, --sphere-domain, --sphere-upstream and --sphere-t-end go with --sphere"),
    ("fluid_step.py", ["--perf", "--size3d", "128", "4"], "--size2d and --size3d need at least 8 cells per side, got 4"),
    ("fluid_step.py", ["--perf", "--size2d", "0"], "need at least 8 cells per side, got 0"),
    ("fluid_step.py", ["--perf", "--configs", "fast"], "invalid choice: 'fast'"),
    ("fluid_step.py", ["--cylinder", "3"], "--cylinder needs at least 4 cells per diameter, got 3"),
    ("fluid_step.py", ["--cylinder", "16", "--cylinder-upstream", "27"], "need X0 >= 1, LX >= X0 + 2 and LY >= 2"),
    ("fluid_step.py", ["--cylinder", "16", "--cylinder-t-end", "-1"], "--cylinder-t-end must be positive, got -1"),
    ("fluid_step.py", ["--advection", "quick"], "goes with --cylinder or --sphere"),
    ("fluid_step.py", ["--cylinder", "16", "--sphere", "10"], "give --cylinder or --sphere, not both"),
    ("oscillating_cylinder.py", ["--res", "24", "2", "--half"], "--res: cells per diameter must be at least 4, got [24, 2]"),
    ("elongated_body.py", ["--links", "8,x"], "--links takes whole numbers of links separated by commas, got '8,x'"),
    ("elongated_body.py", ["--links", "16,1"], "--links: a chain needs at least 2 links, got '16,1'"),
    ("elongated_body.py", ["--periods", "0"], "--periods must be at least 1, got 0"),
    ("control_surface.py", ["--res", "10", "3"], "--res: cells per diameter must be at least 4, got [10, 3]"),
    ("control_surface.py", ["--sphere", "10", "2"], "--sphere: cells per diameter must be at least 4, got [10, 2]"),
    ("released.py", ["--box", "48", "6"], "--box: at least 8 diameters, got [48.0, 6.0]"),
    ("eel_segments.py", ["--segments", "8,x"], "--segments: expected comma-separated whole numbers, got '8,x'"),
    ("eel_segments.py", ["--segments", "16,1"], "--segments: expected at least 2 links, got 1"),
    ("self_propelled.py", ["--conversion", "arc_length"], "--conversion applies to --case carling-eel"),
    ("energy_balance.py", ["--mask-shift", "2"], "--mask-shift: mask_shift must be between 0 and 1.5 cells, got 2.0"),
    ("energy_balance.py", ["--lift-origin", "wall"], "--lift-origin: unknown lift origin 'wall'; valid: band, surface"),
    ("energy_balance.py", ["--advection", "weno"], "--advection: unknown advection scheme 'weno'; valid: quick"),
    ("energy_balance.py", ["--periods", "1"], "--periods must exceed 1 (the last period is analysed after a start-up), got 1"),
])
def test_drag_and_plate_benchmarks_bad_input(script, args, says):
    """The benchmark scripts (``benchmarks/pufferfish_drag.py``, ``thin_plate.py``,
    ``fluid_step.py`` and the others listed): a bad number stops with one line naming the
    option and the value, before anything is run."""
    _assert_benchmark_refuses(script, args, says)


def test_sigterm_stops_a_run_without_checkpoints_with_a_message(tmp_path):
    """A case that keeps no checkpoint (three-link-vacuum) stopped by SIGTERM says so and exits
    with 128 + 15, instead of ending silently."""
    import signal
    import time

    p = subprocess.Popen([sys.executable, "-m", "finray.cli", "run", "three-link-vacuum", "--out",
                          str(tmp_path / "long"), "--set", "periods=100000"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen = ""
    deadline = time.monotonic() + 120
    while "steps/s" not in seen and time.monotonic() < deadline:  # the progress line: it is running
        seen += p.stderr.read(1)
    p.send_signal(signal.SIGTERM)
    err = seen + p.stderr.read()
    assert p.wait(timeout=60) == 128 + signal.SIGTERM
    assert "finray: stopped by SIGTERM" in err and "Traceback" not in err
