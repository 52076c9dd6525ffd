"""``finray new``, ``finray run FILE.toml`` with ``--set`` and ``--sweep``, ``finray resume`` of such a run."""

from __future__ import annotations

import json

import pytest

from finray.casefile import load_case, load_setup, shipped_case_text
from finray.cli import main

# three-link on a 4a x 3a domain at 20 cells per a (ellipse width 2 cells), 5 steps in one chunk
TINY = ["--set", "domain.size=[4.0, 3.0]", "--set", "domain.reference_at=[2.0, 1.5]",
        "--set", "domain.cells_per_length=20", "--set", "time.periods=0.01", "--set", "time.chunk=5",
        "--set", "output.snapshots=1"]


def test_cases_lists_case_files(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.splitlines()}
    assert "[toml]" in lines["three-link"] and "[toml]" in lines["carling-eel"]
    assert "[toml]" not in lines["three-link-vacuum"]


def test_new_writes_the_shipped_file_and_refuses_to_overwrite(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    assert main(["new", "carling-eel", str(path)]) == 0
    assert path.read_text() == shipped_case_text("carling-eel")
    assert main(["new", "carling-eel", str(path)]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    path.write_text("edited")
    assert main(["new", "carling-eel", str(path), "--force"]) == 0
    assert path.read_text() == shipped_case_text("carling-eel")
    assert main(["new", "three-link", str(tmp_path)]) == 0  # a folder: NAME.toml inside it
    assert (tmp_path / "three-link.toml").exists()
    assert main(["new", "three-link-vacum", str(tmp_path / "v.toml")]) == 2
    err = capsys.readouterr().err
    assert "no shipped case 'three-link-vacum' (did you mean 'three-link-vacuum'?)" in err
    assert "parameter files: cavity-re100" in err and not (tmp_path / "v.toml").exists()


def test_set_errors_name_the_field(tmp_path, capsys):
    path = tmp_path / "three.toml"
    assert main(["new", "three-link", str(path)]) == 0
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "o"),
                 "--set", "bodies[1].hinge.law.amplitude=x"]) == 2
    err = capsys.readouterr().err
    assert f"case file {path} (with --set): bodies[1].hinge.law.amplitude = 'x': expected a number" in err
    assert not (tmp_path / "o").exists()
    # a shipped case takes case-file fields too
    assert main(["run", "three-link", "--quiet", "--out", str(tmp_path / "o"), "--set", "domain.cellz=4"]) == 2
    assert "domain.cellz: unknown key; did you mean 'cells_per_length'?" in capsys.readouterr().err


def test_run_a_copied_case_file_then_sweep_then_resume(tmp_path, capsys):
    path = tmp_path / "three.toml"
    assert main(["new", "three-link", str(path)]) == 0
    out = tmp_path / "run"
    assert main(["run", str(path), "--quiet", "--out", str(out), *TINY]) == 0
    head = json.loads(capsys.readouterr().out)
    assert head["steps"] == 5 and head["cells"] == 80 * 60
    meta = json.loads((out / "run.json").read_text())
    assert meta["case_file"] == "case.toml" and meta["status"] == "complete" and meta["n_steps"] == 5
    # the resolved case file rebuilds the set-up that ran
    resolved = load_case(out / "case.toml")
    assert resolved.domain.cells_per_length == 20 and resolved.quick == {}
    overrides = {a.split("=", 1)[0]: None for a in TINY[1::2]}
    assert set(meta["overrides"]) == set(overrides)
    setup = load_setup(out / "case.toml")
    assert setup.grid.shape == (80, 60) and setup.n_steps == 5
    assert {"summary.json", "timeseries.csv", "angle.png", "checkpoint.npz"} <= {p.name for p in out.iterdir()}
    # resume of a finished run rebuilds from case.toml and re-reports
    assert main(["resume", str(out), "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 5
    # --periods extends it from its final checkpoint: case.toml and run.json say so, and the time
    # series is the one a run of that length from the start writes
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert main(["resume", str(out), "--quiet", "--periods", "0.02"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 10
    longer = (out / "case.toml").read_text()
    assert load_case(out / "case.toml").time.periods == 0.02 and "finray resume DIR --periods 0.02" in longer
    assert "resolved from three.toml" in longer  # the header kept
    meta = json.loads((out / "run.json").read_text())
    assert meta["n_steps"] == 10 and meta["extended"] == [{"from_steps": 5, "to_steps": 10}]
    extended = (out / "timeseries.csv").read_text().splitlines()
    assert extended[:6] == rows and len(extended) == 11
    direct = tmp_path / "direct"
    tiny10 = [a.replace("time.periods=0.01", "time.periods=0.02") for a in TINY]
    assert main(["run", str(path), "--quiet", "--out", str(direct), *tiny10]) == 0
    capsys.readouterr()
    assert (direct / "timeseries.csv").read_text().splitlines() == extended
    # a run is not shortened
    assert main(["resume", str(out), "--quiet", "--periods", "0.01"]) == 2
    assert "extended, not shortened" in capsys.readouterr().err
    assert load_case(out / "case.toml").time.periods == 0.02  # left as it was

    sweep = tmp_path / "sweep"
    assert main(["run", str(path), "--quiet", "--out", str(sweep), *TINY,
                 "--sweep", "bodies[1].hinge.law.amplitude=0.5,1.0"]) == 0
    record = json.loads((sweep / "sweep.json").read_text())
    folders = ["bodies[1].hinge.law.amplitude=0.5", "bodies[1].hinge.law.amplitude=1.0"]
    assert [r["folder"] for r in record["runs"]] == folders and record["values"] == [0.5, 1.0]
    for f, amp in zip(folders, (0.5, 1.0)):
        assert (sweep / f / "summary.json").exists()
        assert load_case(sweep / f / "case.toml").bodies[1].hinge.law.amplitude == amp
    # the full-amplitude run is the same as the single run above
    assert record["runs"][1]["headline"] == head
    # a smaller gait moves the middle body less
    a, b = (r["headline"] for r in record["runs"])
    assert abs(a["alpha_min"]) < abs(b["alpha_min"])


@pytest.mark.parametrize("args,message", [
    (["--sweep", "time.periods"], "--sweep expects key=v1,v2,..."),
    (["--sweep", "time.chunk=5", "--set", "time.chunk=5"], "the same key is also given with --set"),
])
def test_bad_sweeps(tmp_path, capsys, args, message):
    path = tmp_path / "three.toml"
    main(["new", "three-link", str(path)])
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "o"), *args]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("case_file", [True, False])
def test_a_bad_sweep_value_stops_the_sweep_before_any_run(tmp_path, capsys, case_file):
    # the last value is bad: no run starts (none would have been written before it)
    path = tmp_path / "three.toml"
    main(["new", "three-link", str(path)])
    out = tmp_path / "o"
    case = str(path) if case_file else "three-link"
    assert main(["run", case, "--quick", "--quiet", "--out", str(out), "--sweep", "fluid.density=1,2,abc"]) == 2
    err = capsys.readouterr().err
    assert "--sweep fluid.density=abc" in err and "expected a number" in err
    assert not out.exists()


def test_an_output_folder_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys):
    path = tmp_path / "three.toml"
    main(["new", "three-link", str(path)])
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["run", str(path), "--quick", "--quiet", "--out", str(blocker / "out")]) == 2
    err = capsys.readouterr().err
    assert "cannot write into the output folder" in err and "Traceback" not in err
