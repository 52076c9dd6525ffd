"""The run driver: an interrupted and resumed run equals an uninterrupted one (to round-off),
in process and through the command line (SIGTERM, kill -9); a blow-up keeps its outputs;
reports, field snapshots and animations come from the run folder alone."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import jax
import numpy as np
import pytest

from finray import coupling, runner
from finray.cases import get_case
from finray.cli import main
from finray.errors import FinrayError, ModelError, RunInterrupted
from finray.io.checkpoint import CheckpointError, load_checkpoint
from finray.io.vtk import read_vti
from finray.report import read_timeseries

# a tiny three-link run: 80 x 60 cells, 400 steps in 8 chunks of 50 (the case's chunk); the same
# set-up in process and through the command line, so that one uninterrupted run serves both
TINY = dict(cells_per_a=20, domain_x=4.0, domain_y=3.0, inlet_distance=2.0, top_distance=1.5, periods=0.8)
N = 400


def _setup():
    return get_case("three-link").build(True, TINY)


def _meta(setup):
    return {"case": "three-link", "quick": True, "params": setup.params}


def _table(folder):
    with open(folder / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _snapshots(folder):
    root = ET.parse(folder / "fields.pvd").getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def _final_state(folder, setup):
    cs, meta = load_checkpoint(folder / "checkpoint.npz", runner.initial_coupled_state(setup))
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(cs)], meta


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted tiny run (2 field snapshots) and its report."""
    out = tmp_path_factory.mktemp("ref")
    res = runner.run_setup(_setup(), out, progress=False, checkpoint_every=2, snapshots=2, metadata=_meta(_setup()))
    assert res.status == "complete" and res.step == N
    get_case("three-link").report(out)
    return out


def _assert_same_run(a, b, setup):
    cols_a, ta = _table(a)
    cols_b, tb = _table(b)
    assert cols_a == cols_b and ta.shape == tb.shape == (N, len(cols_a))
    diff = float(np.max(np.abs(ta - tb)))
    sa, ma = _final_state(a, setup)
    sb, mb = _final_state(b, setup)
    assert ma["step"] == mb["step"] == N
    state_diff = max(float(np.max(np.abs(x - y))) for x, y in zip(sa, sb))
    print(f"resumed vs uninterrupted: time series max |diff| = {diff:.3g}, final state max |diff| = {state_diff:.3g}")
    assert diff <= 1e-9 and state_diff <= 1e-6  # round-off (float32 fluid, 12-digit CSV)
    assert [f for _, f in _snapshots(a)] == [f for _, f in _snapshots(b)]
    return diff, state_diff


def test_interrupted_then_resumed_run_equals_the_uninterrupted_one(reference, tmp_path, capsys):
    setup = _setup()
    out = tmp_path / "run"
    with pytest.raises(RunInterrupted, match=f"step 150/400 .*finray resume {out}"):
        runner.run_setup(setup, out, progress=True, checkpoint_every=2, snapshots=2, metadata=_meta(setup),
                         on_chunk=lambda p: p.step >= 150)
    err = capsys.readouterr().err
    assert "three-link t =" in err and "steps/s" in err and "ETA" in err and "L/s" in err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["step"] == meta["checkpoint_step"] == 150
    assert meta["case"] == "three-link"
    assert _table(out)[1].shape[0] == 150  # readable up to the checkpoint
    res = runner.resume_setup(setup, out, progress=False)
    assert res.status == "complete" and json.loads((out / "run.json").read_text())["status"] == "complete"
    _assert_same_run(reference, out, setup)


def test_a_hard_stop_after_the_checkpoint_resumes_from_it(reference, tmp_path):
    """Like kill -9: rows and a snapshot written after the last checkpoint, a torn last row."""
    setup = _setup()
    out = tmp_path / "run"

    def die(p):
        if p.step >= 300:
            raise SystemError("killed")

    with pytest.raises(SystemError):
        runner.run_setup(setup, out, progress=False, checkpoint_every=2, snapshots=4, metadata=_meta(setup),
                         on_chunk=die)
    assert _final_state(out, setup)[1]["step"] == 200 and _table(out)[1].shape[0] == 300
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "running" and meta["step"] == 300 and meta["checkpoint_step"] == 200
    with open(out / "timeseries.csv", "a") as f:
        f.write("0.37,1.2")  # a row cut by the kill
    data = get_case("three-link").report(out)  # a running folder can be reported: complete rows only
    assert data["status"] == "running" and data["steps_done"] == data["headline"]["steps"] == 300
    assert [f for _, f in _snapshots(out)][-1] == "fields/step_000300.vti"  # written after the checkpoint
    runner.resume_setup(setup, out, progress=False)
    # the snapshot list was rebuilt from the checkpoint's: step 30 once, not twice
    assert [f for _, f in _snapshots(out)] == [f"fields/step_{k:06d}.vti" for k in (100, 200, 300, 400)]
    cols, tab = _table(out)
    _, ref = _table(reference)
    assert tab.shape == ref.shape
    assert float(np.max(np.abs(tab - ref))) <= 1e-9


def test_resume_refuses_a_different_set_up(reference, tmp_path):
    setup = dataclasses.replace(_setup(), dt=_setup().dt / 2)
    with pytest.raises(CheckpointError, match="does not match the run .*dt"):
        runner.resume_setup(setup, reference, progress=False)


def test_resume_into_a_folder_with_other_columns_names_what_differs(tmp_path):
    """A folder whose time series has other columns (another finray version): the message says
    which, briefly, and nothing in the folder is appended to."""
    setup = _setup()
    out = tmp_path / "run"
    with pytest.raises(RunInterrupted):
        runner.run_setup(setup, out, progress=False, checkpoint_every=1, metadata=_meta(setup),
                         on_chunk=lambda p: p.step >= 100)
    path = out / "timeseries.csv"
    lines = path.read_text().splitlines(keepends=True)
    cols = lines[0].rstrip("\n").split(",")
    gone = cols[3]
    lines[0] = ",".join(cols[:3] + ["an_old_column"] + cols[4:]) + "\n"
    path.write_text("".join(lines))
    with pytest.raises(CheckpointError) as err:
        runner.resume_setup(setup, out, progress=False)
    msg = str(err.value)
    assert "does not match this run" in msg and gone in msg and "an_old_column" in msg
    assert len(msg) < 600  # not the whole header twice
    assert path.read_text() == "".join(lines)


def test_a_finished_run_extended_to_more_periods_equals_the_longer_run(reference, tmp_path):
    """A shipped case run by name for 0.4 periods, then ``resume_run(..., periods=0.8)``: the
    same time series and final state as the uninterrupted 0.8-period run, to round-off."""
    from finray.cases import resume_run

    setup = get_case("three-link").build(True, dict(TINY, periods=0.4))
    out = tmp_path / "run"
    res = runner.run_setup(setup, out, progress=False, checkpoint_every=2, snapshots=2, metadata=_meta(setup))
    assert res.status == "complete" and res.step == N // 2
    resume_run(out, progress=False, periods=0.8)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete" and meta["n_steps"] == N and meta["params"]["periods"] == 0.8
    cols, tab = _table(out)
    ref_cols, ref = _table(reference)
    assert cols == ref_cols and tab.shape == ref.shape
    assert float(np.max(np.abs(tab - ref))) <= 1e-9
    state, _ = _final_state(out, _setup())
    ref_state, _ = _final_state(reference, _setup())
    assert max(float(np.max(np.abs(x - y))) for x, y in zip(state, ref_state)) <= 1e-6
    with pytest.raises(FinrayError, match="positive number of periods"):
        resume_run(out, progress=False, periods=-1.0)


def test_a_folder_being_written_is_not_resumed_twice(reference):
    from finray.errors import FinrayError

    lock = reference / ".run.lock"
    lock.write_text(str(os.getppid()))  # a live process holds the folder
    with pytest.raises(FinrayError, match=f"being written by process {os.getppid()}"):
        runner.resume_setup(_setup(), reference, progress=False)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    lock.write_text(dead.stdout.strip())  # left by a killed run: taken over
    res = runner.resume_setup(_setup(), reference, progress=False)
    assert res.status == "complete" and res.step == N and not lock.exists()


def test_a_blow_up_stops_with_when_and_where_and_keeps_the_outputs(tmp_path, monkeypatch):
    setup = _setup()
    real = coupling.run_coupled
    calls = []

    def third_chunk_blows_up(*args, **kw):
        new, info = real(*args, **kw)
        calls.append(1)
        if len(calls) == 3:
            info = info._replace(umax=info.umax * np.inf)
        return new, info

    monkeypatch.setattr(coupling, "run_coupled", third_chunk_blows_up)
    out = tmp_path / "run"
    with pytest.raises(ModelError) as err:
        runner.run_setup(setup, out, progress=False, checkpoint_every=5, metadata=_meta(setup))
    msg = str(err.value)
    assert "became non-finite at step 101" in msg and "largest velocity" in msg
    assert f"{out} holds the outputs up to step 100" in msg
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["step"] == meta["checkpoint_step"] == 100
    assert _table(out)[1].shape[0] == 100
    assert _final_state(out, setup)[1]["step"] == 100  # the last good chunk was checkpointed
    assert [f for _, f in _snapshots(out)] == ["fields/step_000100.vti"]
    monkeypatch.undo()
    assert main(["plot", str(out)]) == 0  # a failed run can still be reported
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


def test_plot_remakes_the_report_from_the_folder(reference, capsys):
    for p in ("summary.json", "angle.png", "trajectory.png", "vorticity.png"):
        (reference / p).unlink(missing_ok=True)
    assert main(["plot", str(reference)]) == 0
    head = json.loads(capsys.readouterr().out)
    summary = json.loads((reference / "summary.json").read_text())
    assert summary["headline"] == head and summary["status"] == "complete" and summary["steps_done"] == N
    tab = read_timeseries(reference / "timeseries.csv")
    assert head["alpha_min"] == pytest.approx(tab["angle"].min()) and head["steps"] == N
    assert head["mean_u"] == pytest.approx(tab["u"].mean())  # shorter than a period: all rows
    for p in ("angle.png", "trajectory.png", "vorticity.png"):
        assert (reference / p).stat().st_size > 1000


def test_snapshots_are_vtk_image_data_of_the_grid(reference):
    snaps = _snapshots(reference)
    assert [f for _, f in snaps] == ["fields/step_000200.vti", "fields/step_000400.vti"]
    assert snaps[-1][0] == pytest.approx(N * _setup().dt)
    img = read_vti(reference / snaps[-1][1])
    assert img.shape == (80, 60) and img.origin == (-2.0, -1.5) and img.time == pytest.approx(snaps[-1][0])
    arrays = img.arrays
    assert list(arrays) == ["velocity", "pressure", "vorticity", "q_criterion", "solid"]
    for name, ncomp in (("velocity", 3), ("pressure", 1), ("vorticity", 1), ("q_criterion", 1), ("solid", 1)):
        assert arrays[name].shape == (80, 60) + ((ncomp,) if ncomp > 1 else ()) and arrays[name].dtype == np.float32
    solid = arrays["solid"]
    ellipses = 3 * np.pi * 0.5 * 0.05 / (4.0 * 3.0)  # three 1 x 0.1 ellipses in the 4 x 3 domain
    assert solid.max() == pytest.approx(1.0) and (solid > 0.5).mean() == pytest.approx(ellipses, rel=0.25)


def test_animate_writes_one_frame_per_snapshot(reference):
    from PIL import Image

    assert main(["animate", str(reference), "--fps", "4"]) == 0
    with Image.open(reference / "vorticity.gif") as gif:
        assert gif.n_frames == 2
    # the run is shorter than its period: its last period holds both snapshots
    assert main(["animate", str(reference), "--last-period", "--out", str(reference / "last.gif")]) == 0
    with Image.open(reference / "last.gif") as gif:
        assert gif.n_frames == 2


def test_animate_last_period_needs_a_period(tmp_path, capsys):
    """A folder of snapshots without a run.json (a fluid validation flow) has no period."""
    from finray.io.vtk import write_pvd, write_vti

    write_vti(tmp_path / "fields" / "a.vti", (0.0, 0.0), 0.1, (4, 3), {"vorticity": np.zeros((4, 3))}, time=1.0)
    write_pvd(tmp_path / "fields.pvd", [(1.0, "fields/a.vti")])
    assert main(["animate", str(tmp_path), "--last-period"]) == 2
    assert "has no period" in capsys.readouterr().err


@pytest.mark.parametrize("args,message", [
    (["--fps", "0"], "--fps must be"),
    (["--vmax", "-1"], "--vmax must be positive"),
    (["--out", "movie.mp4"], "give a file name ending in .gif"),
    (["--topology"], "has 2D ones"),
    (["--fraction", "0.2"], "add --topology"),
    (["--topology", "--fraction", "1.5"], "--fraction is the Q level's share"),
    (["--topology", "--level", "-2"], "--level must be a positive Q"),
])
def test_animate_refuses_bad_options(reference, capsys, args, message):
    assert main(["animate", str(reference), *args]) == 2
    assert message in capsys.readouterr().err


# --------------------------------------------------------------------------- the command line

CLI_TINY = [f"--set={k}={v}" for k, v in TINY.items()]


def _cli(*args, env):
    return subprocess.Popen([sys.executable, "-m", "finray.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(cond, proc, what, timeout=240.0):
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (rc {proc.returncode}) before {what}: {proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"no {what} after {timeout} s")
        time.sleep(0.005)


@pytest.mark.slow  # three processes, one cold compile: about 25 s on an idle 2-core machine
def test_sigterm_kill_9_and_finray_resume_give_the_uninterrupted_run(reference, tmp_path):
    """``finray run`` stopped by SIGTERM after its first checkpoint, ``finray resume`` killed
    with SIGKILL after writing rows beyond its last checkpoint, ``finray resume`` again:
    the time series and the headline equal the uninterrupted run's."""
    # the three processes share a persistent compilation cache: only the first compiles
    env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=str(tmp_path / "jax-cache"),
               JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1")
    out = tmp_path / "run"
    proc = _cli("run", "three-link", "--quick", "--quiet", "--out", str(out), *CLI_TINY, "--checkpoint-every", "2",
                env=env)
    _wait_for(lambda: (out / "checkpoint.npz").exists(), proc, "a checkpoint")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted by SIGTERM" in err and f"finray resume {out}" in err and "Traceback" not in err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and 0 < meta["step"] == meta["checkpoint_step"] < N
    stopped = meta["step"]

    def rows_beyond_checkpoint():
        try:
            step = json.loads((out / "run.json").read_text())["checkpoint_step"]
            with open(out / "timeseries.csv") as f:
                return step > stopped and sum(1 for _ in f) - 1 > step
        except (OSError, ValueError, KeyError):
            return False

    proc = _cli("resume", str(out), "--quiet", env=env)
    _wait_for(rows_beyond_checkpoint, proc, "rows beyond a checkpoint of the resumed run")
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "running" and stopped < meta["checkpoint_step"] <= meta["step"] < N

    proc = _cli("resume", str(out), "--quiet", env=env)
    stdout, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    assert json.loads(stdout) == get_case("three-link").report(reference)["headline"]
    cols, tab = _table(out)
    _, ref_tab = _table(reference)
    assert tab.shape == ref_tab.shape == (N, len(cols))
    diff = float(np.max(np.abs(tab - ref_tab)))
    print(f"CLI SIGTERM + kill -9 + resume vs uninterrupted: time series max |diff| = {diff:.3g}")
    assert diff <= 1e-9


def test_a_run_following_the_swimmer_resumes_exactly(tmp_path):
    """The follow filter (centre-of-mass history, frame velocity) is saved with the checkpoint:
    a resumed run whose frame follows the swimmer equals the uninterrupted one."""
    setup = dataclasses.replace(_setup(), follow=(True, False))
    ref, out = tmp_path / "ref", tmp_path / "run"
    runner.run_setup(setup, ref, progress=False, checkpoint_every=2, metadata=_meta(setup))
    with pytest.raises(RunInterrupted):
        runner.run_setup(setup, out, progress=False, checkpoint_every=2, metadata=_meta(setup),
                         on_chunk=lambda p: p.step >= 150)
    _, cmeta = _final_state(out, setup)
    assert cmeta["follow"]["t"] and len(cmeta["follow"]["frame_velocity"]) == 2
    runner.resume_setup(setup, out, progress=False)
    (_, a), (_, b) = _table(ref), _table(out)
    assert a.shape == b.shape == (N, a.shape[1])
    assert float(np.max(np.abs(a - b))) <= 1e-9
    header = _table(ref)[0]
    assert np.ptp(a[:, header.index("x")]) > 0  # the swimmer moved (and the frame with it)


@pytest.mark.parametrize("seconds", [0.0, -5.0, float("nan")])
def test_a_non_positive_checkpoint_interval_is_refused(seconds, tmp_path):
    from finray.errors import FinrayError

    with pytest.raises(FinrayError, match="checkpoint_seconds must be a positive"):
        runner.run_setup(_setup(), tmp_path / "run", progress=False, checkpoint_seconds=seconds)
    assert not (tmp_path / "run").exists()  # refused before anything is written


def test_progress_rate_leaves_out_the_first_chunk_which_includes_the_compilation(monkeypatch):
    # 1000 steps in chunks of 100: the first chunk takes 30 s (compiling), each later one 1 s.
    # The rate counted from the start would be 200 / 31 = 6.5 steps/s after two chunks and give
    # an ETA of 2 min; the chunks after the first run at 100 steps/s, 8 s left.
    import io
    from types import SimpleNamespace

    setup = SimpleNamespace(name="tiny", t_end=10.0, n_steps=1000, period=1.0, body_length=1.0,
                            model=SimpleNamespace(free_base_dofs=(0, 1, 2)))
    stream = io.StringIO()
    clock = iter([1000.0, 1030.0, 1031.0, 1032.0])
    monkeypatch.setattr(runner.time, "perf_counter", lambda: next(clock))
    p = runner._Progress(setup, 0, True, stream=stream)

    def info(step):
        t = np.linspace(step - 99, step, 100) * 0.01
        return SimpleNamespace(state=SimpleNamespace(t=t, position=np.stack([0.5 * t, 0 * t], -1)))

    p.start(0, 0.0)  # before the first chunk: planning and compiling
    first = stream.getvalue().split("\r")[-1]
    assert "tiny t = 0.000 / 10.000" in first and "preparing" in first
    p.update(100, info(100))
    assert "ETA --:--" in stream.getvalue().split("\r")[-1]  # only the compiling chunk so far
    assert len(stream.getvalue().split("\r")[-1]) >= len(first)  # the shorter line covers the first
    p.update(200, info(200))
    line = stream.getvalue().split("\r")[-1]
    assert "100.0 steps/s" in line and "ETA 00:08" in line and "U = (+0.500, +0.000) L/s" in line
    p.update(300, info(300))
    assert "ETA 00:07" in stream.getvalue().split("\r")[-1]


def test_progress_shows_the_signed_velocity_so_that_a_backward_drift_or_sinking_is_seen():
    # the reference body moves at (-0.2, +0.05, -0.1) m/s, a body length of 0.5 m: the line
    # gives the mean velocity over the last period by its signed components in L/s
    import io
    from types import SimpleNamespace

    setup = SimpleNamespace(name="fish", t_end=2.0, n_steps=20, period=1.0, body_length=0.5,
                            model=SimpleNamespace(free_base_dofs=(0, 1, 2, 3, 4, 5)))
    stream = io.StringIO()
    p = runner._Progress(setup, 0, True, stream=stream)
    t = np.linspace(0.1, 2.0, 20)
    pos = np.stack([-0.2 * t, 0.05 * t, -0.1 * t], -1)
    p.update(20, SimpleNamespace(state=SimpleNamespace(t=t, position=pos)))
    line = stream.getvalue().split("\r")[-1]
    assert "U = (-0.400, +0.100, -0.200) L/s" in line


def test_progress_of_a_towed_tree_shows_no_swimming_speed():
    # a base without a free degree of freedom (towed, tethered) does not swim: its speed over a
    # period is that of its prescribed motion, so the line leaves it out
    import io
    from types import SimpleNamespace

    setup = SimpleNamespace(name="towed", t_end=1.0, n_steps=10, period=1.0, body_length=1.0,
                            model=SimpleNamespace(free_base_dofs=()))
    stream = io.StringIO()
    p = runner._Progress(setup, 0, True, stream=stream)
    t = np.linspace(0.1, 1.0, 10)
    p.update(10, SimpleNamespace(state=SimpleNamespace(t=t, position=np.stack([t, 0 * t], -1))))
    line = stream.getvalue().split("\r")[-1]
    assert "towed t = 1.000 / 1.000" in line and "steps/s" in line and "U =" not in line


def test_negative_period_snapshots_are_refused_before_the_run(tmp_path):
    with pytest.raises(FinrayError, match="period_snapshots must be 0 or more, got -2"):
        runner.run_setup(_setup(), tmp_path / "run", progress=False, period_snapshots=-2)
    assert not (tmp_path / "run").exists()


def test_period_snapshots_fall_evenly_in_the_last_period():
    # 10 periods of 500 steps, 2 evenly spaced snapshots and 5 more over the last period
    assert runner.snapshot_steps(5000, 2, 5, 500.0) == [2500, 4600, 4700, 4800, 4900, 5000]
    assert runner.snapshot_steps(5000, 2, 5, None) == [2500, 5000]  # not periodic: none
    assert runner.snapshot_steps(300, 0, 3, 500.0) == [100, 200, 300]  # shorter than a period: the run


def test_the_three_link_report_picks_up_to_five_snapshots_of_the_last_period(tmp_path):
    from finray.report import last_period_snapshots

    T = 2.0
    snaps = []
    for k in range(1, 13):  # every T/4 up to 3 T, one file missing
        f = tmp_path / f"s{k}.vti"
        if k != 11:
            f.write_text("x")
        snaps.append((k * T / 4, f))
    got = [t for t, _ in last_period_snapshots(snaps, T)]
    assert got == [4.5, 5.0, 6.0]  # (2 T, 3 T]: 4.5, 5.0, (5.5 missing), 6.0
    got = [t for t, _ in last_period_snapshots(snaps, 4 * T, most=5)]
    assert got == [0.5, 1.0, 3.0, 4.5, 6.0]  # nearest to 6 - 8 (4 - k) / 5: -0.4, 1.2, 2.8, 4.4, 6.0
    assert last_period_snapshots([], T) == []
    # 20 over the last period (output.period_snapshots = 20), four picked: the quarter periods
    every = [(4.0 + k / 20, tmp_path / "s1.vti") for k in range(1, 21)]
    assert [t for t, _ in last_period_snapshots(every, 1.0, most=4)] == [4.25, 4.5, 4.75, 5.0]


@pytest.mark.parametrize("meta,message", [
    ({"case_file": "case.toml", "name": "x", "period": 1.0, "n_steps": 5}, "case.toml is missing"),
    ({"case": "three-link", "quick": True, "params": {}, "n_steps": 5}, "has no period"),
    ({"case": "sphere-re100", "quick": True, "params": {}, "n_steps": 5, "period": 1.0}, "cannot be resumed"),
])
def test_resume_periods_refuses_runs_it_cannot_extend(tmp_path, meta, message):
    """Folders ``finray resume --periods`` cannot rebuild longer: one-line errors, nothing run."""
    from finray.cases import resume_run

    (tmp_path / "run.json").write_text(json.dumps(meta))
    with pytest.raises(FinrayError, match=message):
        resume_run(tmp_path, progress=False, periods=2.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_a_note_says_when_period_snapshots_miss_their_phases():
    """Snapshots are taken at chunk ends: four per 500-step period with chunks of 50 land at
    t/T = 4.3, 4.5, 4.8, 5 and the note names the chunk that fits (25); none when they fit."""
    note = runner.period_snapshot_note(2500, 50, 4, 500.0)
    assert "t/T = 4.3, 4.5, 4.8, 5 instead of every 125 steps" in note and "chunks of 25 steps" in note
    assert runner.period_snapshot_note(2500, 25, 4, 500.0) is None
    assert "chunks of 25 steps" in runner.period_snapshot_note(500, 30, 5, 499.99999999)  # period / dt of a run
    assert runner.period_snapshot_note(5000, 50, 5, 500.0) is None  # the shipped three-link's
    assert "would make them exact" not in runner.period_snapshot_note(2500, 50, 12, 500.0)  # 41.7 steps apart
    assert runner.period_snapshot_note(100, 50, 0, 100.0) is None
