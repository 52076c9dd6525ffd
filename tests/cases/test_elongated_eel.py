"""``finray run elongated-eel``: the reduced-order fluid as a shipped case."""

from __future__ import annotations

import csv
import json

import pytest

from finray.cli import main


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("elongated") / "eel"
    assert main(["run", "elongated-eel", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


def test_quick_run_writes_its_headline_and_plots_and_speeds_up_from_rest(quick_run):
    out = quick_run
    data = json.loads((out / "summary.json").read_text())
    head = data["headline"]
    assert head["wave_speed"] == pytest.approx(0.08 / 1.2)
    per = head["speed_ratio_per_period"]
    assert len(per) == 3 and head["speed_ratio"] == per[-1]
    # from rest with the start-up ramp (eq. 21) it swims forwards (-x), faster each period, below the wave
    assert 0 < per[0] < per[1] < per[2] < 1
    assert head["mean_speed"] == pytest.approx(per[-1] * head["wave_speed"])
    # the eel of round sections: rho pi/4 int w^2 ds, about 1.18 g
    assert head["mass"] == pytest.approx(1.181e-3, rel=1e-3)
    assert head["power_in"] > 0
    assert head["cost_of_transport"] == pytest.approx(head["power_in"] / (head["mass"] * head["mean_speed"]))
    for name in ("velocity.png", "trajectory.png", "timeseries.csv", "parameters.toml"):
        assert (out / name).stat().st_size > 0
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    assert {"t", "com_x", "com_y"} <= set(rows[0]) and len(rows) == 1 + 3 * 120 // 2 + 1


@pytest.mark.parametrize("setting,message", [
    ("c_t=-1", "'c_t' must be >= 0, got -1.0"),
    ("n_segments=1", "'n_segments' must be an integer >= 2, got 1"),
    ("density_ratio=0", "'density_ratio' must be positive"),
])
def test_bad_parameters_are_refused_before_the_run(setting, message, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", "elongated-eel", "--quick", "--quiet", "--out", str(out), "--set", setting]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_plot_redraws_the_folder_and_resume_says_there_is_nothing_to_resume(quick_run, capsys):
    before = json.loads((quick_run / "summary.json").read_text())
    (quick_run / "velocity.png").unlink()
    assert main(["plot", str(quick_run)]) == 0
    after = json.loads((quick_run / "summary.json").read_text())
    assert after["headline"] == before["headline"] and after["wall_time_s"] == before["wall_time_s"]
    assert (quick_run / "velocity.png").stat().st_size > 0
    capsys.readouterr()
    assert main(["resume", str(quick_run)]) == 2
    assert "nothing to resume; finray plot" in capsys.readouterr().err
