"""The fluid validation flows as cases: parameters, comparison with the published values, the
time series and profiles they write, their plots, and ``finray plot`` on their folders."""

import csv
import json
import math

import numpy as np
import pytest

from finray.cases.fluid_benchmarks import RANGES, compare
from finray.cli import main


def test_comparison_with_a_range_a_bound_and_a_single_published_value():
    ranges = {"cd": (1.33, 1.40), "order": (1.9, math.inf), "div": (0.0, 1e-5), "single": (1.087, 1.087),
              "missing": (0.1, 0.2)}
    rows = {r["key"]: r for r in compare({"cd": 1.30, "order": 2.3, "div": 2e-5, "single": 1.1, "missing": None},
                                         ranges)}
    assert rows["cd"]["verdict"] == "below" and rows["cd"]["off_percent"] == pytest.approx(100 * (1.30 - 1.33) / 1.33)
    assert rows["order"]["verdict"] == "within" and "off_percent" not in rows["order"]
    assert rows["order"]["range"] == [1.9, None]  # no upper end (JSON has no infinity)
    assert rows["div"]["verdict"] == "above" and rows["div"]["off_percent"] == pytest.approx(100.0)
    assert rows["single"]["verdict"] == "above" and rows["single"]["off_percent"] == pytest.approx(100 * 0.013 / 1.087)
    assert rows["missing"]["verdict"] == "not computed"
    assert compare({"cd": 1.40}, {"cd": (1.33, 1.40)})[0]["verdict"] == "within"  # the ends belong to the range


def _table(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(x) for x in r] for r in rows[1:]]


def test_cylinder_re100_case_takes_its_grid_from_the_command_line_and_plots_its_forces(tmp_path, capsys):
    """A tiny grid (D/4, 8 D x 6 D, t = 3): the run folder holds the force history of every step,
    its plot, the final flow (flow.vti, vorticity.png) and a comparison whose verdicts follow
    from the values and the published ranges."""
    import h5py

    from finray.io.hdf5 import read_timeseries_h5
    from finray.io.vtk import read_vti

    out = tmp_path / "cyl"
    args = ["run", "cylinder-re100", "--out", str(out), "--set", "res=4", "--set", "t_end=3", "--set", "lx=8",
            "--set", "ly=6", "--set", "upstream=3"]
    assert main(args) == 0
    err = capsys.readouterr().err
    data = json.loads((out / "summary.json").read_text())
    assert data["parameters"]["res"] == 4 and data["headline"]["domain"] == [8.0, 6.0]
    names, rows = _table(out / "timeseries.csv")
    assert names == ["t", "cd", "cd_viscous", "cl", "cd_momentum_exchange", "cl_momentum_exchange"]
    assert len(rows) == data["headline"]["steps"] and rows[-1][0] == pytest.approx(3.0, rel=1e-6)
    h5 = read_timeseries_h5(out / "timeseries.h5")  # the same values, with units
    assert list(h5) == names and all(np.array_equal(h5[k], [r[i] for r in rows]) for i, k in enumerate(names))
    with h5py.File(out / "timeseries.h5", "r") as f:
        assert f.attrs["case"] == "cylinder-re100" and "diameters" in f.attrs["units"]
        assert f["cd"].attrs["units"] == "1" and "drag coefficient" in f["cd"].attrs["long_name"]
    assert (out / "forces.png").stat().st_size > 0 and data["plots"] == ["forces.png", "vorticity.png"]
    img = read_vti(out / "flow.vti")
    assert img.shape == (32, 24) and img.spacing == 0.25 and img.time == pytest.approx(3.0, rel=1e-6)
    assert img.arrays["velocity"].shape == (32, 24, 3) and img.arrays["vorticity"].shape == (32, 24)
    assert img.arrays["solid"][11, 11] > 0.99 and img.arrays["solid"][0, 0] == 0.0  # the cylinder at (3, 3)
    assert img.arrays["velocity"][0, 3, 0] == pytest.approx(1.0, abs=0.05)  # the inflow
    verdicts = {r["key"]: r["verdict"] for r in data["comparison"]}
    assert set(verdicts) == set(RANGES["cylinder-re100"])
    v, (lo, hi) = data["headline"]["cd_mean"], RANGES["cylinder-re100"]["cd_mean"]
    assert verdicts["cd_mean"] == ("within" if lo <= v <= hi else ("below" if v < lo else "above"))
    assert "finray: cylinder-re100: cd_mean = " in err and "ETA" in err  # the comparison and the progress line
    # finray plot redraws from the folder alone
    (out / "forces.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "forces.png").exists()


def test_sphere_case_computed_on_a_quarter_shows_the_whole_wake(tmp_path):
    """The sphere's quarter domain (D/4, 4 D x 3 D x 3 D, t = 0.5): flow.vti holds the whole
    domain (the quarter and its mirror images), vorticity.png its mid-plane; the drag series has
    no lift."""
    from finray.io.vtk import read_vti

    out = tmp_path / "sph"
    assert main(["run", "sphere-re100", "--quiet", "--out", str(out), "--set", "res=4", "--set", "t_end=0.5",
                 "--set", "lx=4", "--set", "lyz=3", "--set", "upstream=1.5"]) == 0
    data = json.loads((out / "summary.json").read_text())
    assert data["headline"]["quarter"] is True and data["plots"] == ["forces.png", "vorticity.png", "vortex_topology.png"]
    names, _ = _table(out / "timeseries.csv")
    assert names == ["t", "cd", "cd_viscous", "cd_momentum_exchange"]
    img = read_vti(out / "flow.vti")
    assert img.shape == (16, 12, 12) and img.arrays["vorticity"].shape == (16, 12, 12, 3)
    solid, u = img.arrays["solid"], img.arrays["velocity"]
    assert solid[5, 5, 5] > 0.99 and solid[5, 0, 0] == 0.0  # the centre (1.5, 0, 0): the middle of y and z
    assert np.array_equal(solid, solid[:, ::-1, :]) and np.array_equal(u[..., 1], -u[:, ::-1, :, 1])  # mirrored
    assert (out / "vorticity.png").stat().st_size > 0 and (out / "vortex_topology.png").stat().st_size > 0
    assert img.arrays["q_criterion"].shape == (16, 12, 12)


def test_snapshots_of_a_validation_run_survive_an_interruption_and_make_an_animation(tmp_path, monkeypatch,
                                                                                     capsys):
    """``--snapshots 4`` of the cylinder (D/4, t = 3): four snapshots in fields.pvd, each at the
    first chunk end at or after its time (t_end i / 4), the last at t_end; a run stopped by
    SIGTERM in its third chunk and resumed lists the same snapshots with the same fields, bit for
    bit, as an uninterrupted one; finray animate makes the GIF; the cavity refuses snapshots."""
    import os
    import signal

    from finray.cases import fluid_benchmarks
    from finray.io.vtk import read_pvd, read_vti

    monkeypatch.setattr(fluid_benchmarks, "CHECKPOINT_SECONDS", 0.0)
    args = ["--quiet", "--snapshots", "4", "--set", "res=4", "--set", "t_end=3", "--set", "lx=8", "--set", "ly=6",
            "--set", "upstream=3"]
    a = tmp_path / "a"
    assert main(["run", "cylinder-re100", "--out", str(a), *args]) == 0
    whole = read_pvd(a / "fields.pvd")
    times = [t for t, _ in whole]
    t = np.loadtxt(a / "timeseries.csv", delimiter=",", skiprows=1, usecols=0, ndmin=1)
    chunk = fluid_benchmarks.snapshot_chunk({"res": 4, "t_end": 3.0, "cfl": 0.3}, 4)
    assert len(times) == 4 and times[-1] == pytest.approx(3.0, rel=1e-9)
    for i, ts in enumerate(times[:-1], start=1):  # late by less than one chunk of steps
        k = int(np.searchsorted(t, 0.75 * i * (1 - 1e-9)))
        assert t[k] <= ts + 1e-9 and ts <= t[min(k + chunk, len(t) - 1)] + 1e-9
    calls = [0]
    line = fluid_benchmarks._Outputs.__call__

    def stop_in_third_chunk(self, restart, outputs=None):
        calls[0] += 1
        if calls[0] == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        return line(self, restart, outputs)

    monkeypatch.setattr(fluid_benchmarks._Outputs, "__call__", stop_in_third_chunk)
    b = tmp_path / "b"
    assert main(["run", "cylinder-re100", "--out", str(b), *args]) == 128 + signal.SIGTERM
    (b / "fields" / "t_0004.vti").write_text("written after the checkpoint")  # must not survive the resume
    monkeypatch.setattr(fluid_benchmarks._Outputs, "__call__", line)
    assert main(["resume", str(b)]) == 0
    resumed = read_pvd(b / "fields.pvd")
    assert [t for t, _ in resumed] == times
    for (_, pa), (_, pb) in zip(whole, resumed):
        ia, ib = read_vti(pa), read_vti(pb)
        assert all(np.array_equal(ia.arrays[k], ib.arrays[k]) for k in ia.arrays)
    seen = {}
    monkeypatch.setattr("finray.io.plots.animate_vorticity",
                        lambda path, frames, **kw: seen.update(kw, n=len(frames)) or path)
    assert main(["animate", str(b)]) == 0 and seen["n"] == 4 and seen["length_unit"] == "D"  # not run.json's a
    monkeypatch.undo()
    assert main(["animate", str(b)]) == 0 and (b / "vorticity.gif").stat().st_size > 0
    capsys.readouterr()
    assert main(["run", "cavity-re100", "--quiet", "--out", str(tmp_path / "c"), "--snapshots", "3"]) == 2
    assert "--snapshots does not apply (this flow writes no fields)" in capsys.readouterr().err
    assert main(["run", "cylinder-re100", "--quiet", "--out", str(tmp_path / "z"), "--snapshots", "0"]) == 2
    assert "--snapshots must be at least 1, got 0" in capsys.readouterr().err and not (tmp_path / "z").exists()


def test_cavity_case_writes_its_centreline_profiles_with_ghias_points(tmp_path):
    out = tmp_path / "cav"
    assert main(["run", "cavity-re100", "--quiet", "--out", str(out), "--set", "n=16", "--set", "t_end=2"]) == 0
    names, rows = _table(out / "profiles.csv")
    assert names[:4] == ["y", "u", "x", "v"] and "ghia_u" in names
    u = {round(r[0], 9): r[1] for r in rows if not math.isnan(r[0])}
    assert u[0.0] == 0.0 and u[1.0] == 1.0  # the no-slip floor and the lid
    assert (out / "profiles.png").exists()


@pytest.mark.parametrize("setting, message", [
    ("res=0", "parameter 'res' must be a whole number >= 1, got 0"),
    ("res=3", "parameter 'res' must be at least 4 (cells per diameter: a coarser grid cannot represent the body), "
              "got 3"),
    ("t_end=-1", "parameter 't_end' must be positive, got -1"),
    ("advection=quik", "parameter 'advection' = 'quik'; valid: quick, central, upwind"),
    ("precision=double", "parameter 'precision' = 'double'; valid: float32, float64"),
    ("cfl=5", "parameter 'cfl' must be at most 1, got 5"),
    ("penalisation=timd", "parameter 'penalisation' = 'timd'; valid: stage, timed"),
    ("band_time=-0.2", "parameter 'band_time' must be positive, got -0.2"),
])
def test_bad_parameters_of_a_fluid_case_name_the_parameter(tmp_path, capsys, setting, message):
    assert main(["run", "cylinder-re100", "--quiet", "--out", str(tmp_path / "x"), "--set", setting]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_set_up_the_solver_refuses_leaves_no_empty_output_folder(tmp_path, capsys):
    # lx = 1: the cylinder (D = 1, centred at 0.3 lx) crosses the inflow face; the parameter
    # check passes, the solver's body check refuses it after the folder is made
    assert main(["run", "cylinder-re40", "--quiet", "--out", str(tmp_path / "x"), "--set", "lx=1"]) == 2
    assert "reaches the domain boundary x-" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    (tmp_path / "y").mkdir()  # a folder that was there before is left as it was
    assert main(["run", "cylinder-re40", "--quiet", "--out", str(tmp_path / "y"), "--set", "lx=1"]) == 2
    assert (tmp_path / "y").is_dir()


def test_a_grid_study_from_the_command_line_is_plotted_against_the_published_range_and_resumed(tmp_path, capsys):
    """``--sweep res=4,5`` of a fluid case: ``finray plot`` on the sweep folder redraws each run's
    plots and the judged numbers against the swept value (sweep.png); ``finray resume`` runs
    again a run that never finished (here: its folder removed) and leaves the finished one."""
    out = tmp_path / "study"
    args = ["run", "cylinder-re100", "--quiet", "--out", str(out), "--set", "t_end=2", "--set", "lx=8",
            "--set", "ly=6", "--set", "upstream=3", "--sweep", "res=4,5"]
    assert main(args) == 0
    rec = json.loads((out / "sweep.json").read_text())
    assert rec["folders"] == ["res=4", "res=5"] and rec["quick"] is False
    assert main(["plot", str(out)]) == 0
    err = capsys.readouterr().err
    assert "sweep.png, res=4/forces.png, res=4/vorticity.png, res=5/forces.png" in err
    assert (out / "sweep.png").stat().st_size > 0
    first = (out / "res=4" / "timeseries.csv").stat().st_mtime_ns
    for p in (out / "res=5").iterdir():
        p.unlink()
    (out / "res=5").rmdir()
    rec["runs"] = rec["runs"][:1]
    (out / "sweep.json").write_text(json.dumps(rec))
    assert main(["resume", str(out), "--quiet"]) == 0
    again = json.loads((out / "res=5" / "summary.json").read_text())
    assert again["parameters"]["res"] == 5 and again["parameters"]["t_end"] == 2
    assert [r["folder"] for r in json.loads((out / "sweep.json").read_text())["runs"]] == ["res=4", "res=5"]
    assert (out / "res=4" / "timeseries.csv").stat().st_mtime_ns == first  # the finished run is not run again
    # a sweep record without its key and values is named as such
    (out / "sweep.json").write_text(json.dumps({"case": "cylinder-re100", "folders": ["res=4"]}))
    assert main(["plot", str(out)]) == 2
    assert "names no swept key and values: it is not a sweep record" in capsys.readouterr().err


def test_an_interrupted_validation_run_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch, capsys):
    """SIGTERM during the third chunk: the run stops at the chunk's end with a checkpoint
    (exit status 128 + 15), the folder is refused to a new run with the way to continue, its
    time series so far equals the uninterrupted run's first rows and finray plot draws it, and
    finray resume finishes it with the force history of an uninterrupted run,
    to the bit."""
    import functools
    import os
    import signal

    import numpy as np

    from finray.cases import fluid_benchmarks
    from finray.fluid import validation

    monkeypatch.setattr(validation, "cylinder_re100", functools.partial(validation.cylinder_re100, chunk=12))
    monkeypatch.setattr(fluid_benchmarks, "CHECKPOINT_SECONDS", 0.0)  # a checkpoint after every chunk
    args = ["--set", "res=4", "--set", "t_end=3", "--set", "lx=8", "--set", "ly=6", "--set", "upstream=3"]
    assert main(["run", "cylinder-re100", "--out", str(tmp_path / "a"), *args]) == 0
    calls = [0]
    line = fluid_benchmarks.ProgressLine.__call__

    def progress(self, t, t_end, steps):
        calls[0] += 1
        if calls[0] == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        line(self, t, t_end, steps)

    monkeypatch.setattr(fluid_benchmarks.ProgressLine, "__call__", progress)
    out = tmp_path / "b"
    assert main(["run", "cylinder-re100", "--out", str(out), *args]) == 128 + signal.SIGTERM
    err = capsys.readouterr().err
    assert "interrupted at t = " in err and f"finray resume {out}" in err
    assert (out / "checkpoint.npz").exists() and not (out / "summary.json").exists()
    assert main(["run", "cylinder-re100", "--out", str(out), *args]) == 2
    assert "holds an unfinished run of cylinder-re100" in capsys.readouterr().err
    # the folder is readable up to the last checkpoint: the forces so far, drawn by finray plot
    part = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    whole = np.loadtxt(tmp_path / "a" / "timeseries.csv", delimiter=",", skiprows=1)
    chunks = fluid_benchmarks.restart_meta(out)["chunks"]
    steps = sum(chunks)
    assert len(chunks) == 3 and part.shape == (steps, whole.shape[1]) and np.array_equal(part, whole[:steps])
    assert main(["plot", str(out)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["finished"] is False and "forces.png" in captured.err
    assert (out / "forces.png").stat().st_size > 0 and not (out / "summary.json").exists()
    monkeypatch.setattr(fluid_benchmarks.ProgressLine, "__call__", line)
    assert main(["resume", str(out), "--periods", "2"]) == 2
    assert "is a fluid validation run: --periods does not apply" in capsys.readouterr().err
    assert main(["resume", str(out)]) == 0
    assert "resuming cylinder-re100 at t = " in capsys.readouterr().err
    a, b = (np.loadtxt(d / "timeseries.csv", delimiter=",", skiprows=1) for d in (tmp_path / "a", out))
    assert a.shape == b.shape and np.array_equal(a, b)
    assert not (out / "checkpoint.npz").exists()
    assert main(["resume", str(out)]) == 2
    assert "holds a finished run (summary.json, no checkpoint): there is nothing to resume" in capsys.readouterr().err
    head_a, head_b = (json.loads((d / "summary.json").read_text())["headline"] for d in (tmp_path / "a", out))
    assert head_a["cd_mean"] == head_b["cd_mean"] and head_a["steps"] == head_b["steps"]


def test_estimate_of_a_validation_run_times_a_few_chunks_and_writes_nothing(tmp_path, capsys):
    """``--estimate`` of the cylinder (D/4, 8 D x 6 D): its grid, the step after the start and
    the steps to t_end at it, a timed rate; no output folder. ``--dry-run`` runs nothing."""
    out = tmp_path / "est"
    args = ["run", "cylinder-re100", "--out", str(out), "--set", "res=4", "--set", "t_end=30", "--set", "lx=8",
            "--set", "ly=6", "--set", "upstream=3"]
    assert main([*args, "--estimate"]) == 0
    text = capsys.readouterr().out
    assert "grid        32 x 24 cells (768), float32, 2D" in text and "steps to t = 30" in text
    dt = float(text.split("dt = ")[1].split()[0])
    steps = int(text.split("about ")[1].split()[0].replace(",", ""))
    assert 0.3 * 0.25 / 3.0 < dt <= 0.3 * 0.25 and abs(steps - 30 / dt) <= 22  # CFL 0.3, h = 1/4; 21 steps run
    assert "ms per step" in text and not out.exists()
    assert main([*args, "--dry-run"]) == 0
    assert "a fluid validation flow (--estimate runs a few chunks" in capsys.readouterr().out and not out.exists()
