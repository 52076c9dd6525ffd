"""``finray run elongated-eel``: the reduced-order fluid as a shipped case."""

from __future__ import annotations

import csv
import json

import pytest

from finray.cli import main


def test_quick_run_writes_its_headline_and_plots_and_speeds_up_from_rest(tmp_path):
    out = tmp_path / "eel"
    assert main(["run", "elongated-eel", "--quick", "--quiet", "--out", str(out)]) == 0
    data = json.loads((out / "summary.json").read_text())
    head = data["headline"]
    assert head["wave_speed"] == pytest.approx(0.08 / 1.2)
    per = head["speed_ratio_per_period"]
    assert len(per) == 3 and head["speed_ratio"] == per[-1]
    # from rest with the start-up ramp (eq. 21) it swims forwards (-x), faster each period, below the wave
    assert 0 < per[0] < per[1] < per[2] < 1
    assert head["mean_speed"] == pytest.approx(per[-1] * head["wave_speed"])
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
