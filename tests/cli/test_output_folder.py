"""``finray run`` does not replace a run that its output folder holds unless told to (``--force``):
a fresh run clears the folder, checkpoint included, and an interrupted run is meant to be resumed."""

from __future__ import annotations

import json

from finray.cli import main


def test_a_finished_run_is_replaced_only_with_force(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "three-link-vacuum", "--quick", "--quiet", "--out", str(out)]
    assert main(args) == 0
    first = (out / "timeseries.csv").read_text()
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"{out} holds a finished run" in err and "--force" in err
    assert (out / "timeseries.csv").read_text() == first  # left as it was
    assert main(args + ["--force"]) == 0
    assert (out / "timeseries.csv").read_text() == first  # the same run again


def test_an_unfinished_run_points_to_resume(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"status": "interrupted", "step": 400, "n_steps": 5000,
                                              "checkpoint_step": 400}))
    assert main(["run", "three-link", "--quick", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unfinished run (status 'interrupted' at step 400/5000, last checkpoint at step 400)" in err
    assert f"finray resume {out}" in err
    assert sorted(p.name for p in out.iterdir()) == ["run.json"]
    # a dry run says so too, and still checks and describes the run
    assert main(["run", "three-link", "--quick", "--dry-run", "--out", str(out)]) == 0
    assert "output: " in capsys.readouterr().out


def test_a_sweep_folder_is_not_run_into(tmp_path, capsys):
    out = tmp_path / "sweep"
    (out / "st=0.3").mkdir(parents=True)
    (out / "st=0.3" / "run.json").write_text(json.dumps({"status": "complete", "step": 10, "n_steps": 10}))
    assert main(["run", "three-link", "--quick", "--quiet", "--out", str(out)]) == 2
    assert "holds a sweep" in capsys.readouterr().err


def test_a_folder_being_written_is_named_as_such(tmp_path, capsys):
    import os

    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"status": "running", "step": 50, "n_steps": 500}))
    (out / ".run.lock").write_text(str(os.getppid()))  # a live process holds the folder
    for force in ([], ["--force"]):  # --force does not take it: nothing of the run there is touched
        assert main(["run", "three-link", "--quick", "--quiet", "--out", str(out), *force]) == 2
        assert f"is being written by a run in progress (process {os.getppid()})" in capsys.readouterr().err
        assert sorted(p.name for p in out.iterdir()) == [".run.lock", "run.json"]
    # the dry run says the same, not that --force would replace it
    assert main(["run", "three-link", "--quick", "--out", str(out), "--force", "--dry-run"]) == 0
    said = capsys.readouterr().out
    assert f"output: {out} is being written by a run in progress" in said and "--force would replace" not in said
