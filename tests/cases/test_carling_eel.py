"""The carling-eel report on a short run of the shipped case: headline numbers from the time
series, the wave speed of the midline law, the plots of paper Figs. 10 and 11."""

from __future__ import annotations

import json

import numpy as np
import pytest

from finray.cases import get_case
from finray.report import range_per_period, read_timeseries, speed_per_period


def test_a_short_quick_run_reports_speed_against_the_wave_speed(tmp_path):
    # a tenth of a period of the quick grid (the start-up ramp): the report's arithmetic, not a speed
    data = get_case("carling-eel").run(tmp_path, quick=True, overrides={"time.periods": 0.1}, progress=False)
    h = data["headline"]
    assert h["wave_speed"] == pytest.approx(0.08 / 1.2)  # l / T (eq. 19, wavelength l)
    tab = read_timeseries(tmp_path / "timeseries.csv")
    t, cx = tab["t"], tab["com_x"]
    # shorter than a period: the "last period" is the whole run; forward is -x
    assert h["mean_speed"] == pytest.approx(-(cx[-1] - cx[0]) / (t[-1] - t[0]), rel=1e-9)
    assert h["speed_ratio"] == pytest.approx(h["mean_speed"] / h["wave_speed"], rel=1e-12)
    assert h["reference_speed_ratio"] == 0.77 and np.isfinite(h["force_ratio"])
    assert h["periods_done"] == pytest.approx(0.1, abs=0.02) and h["steps"] == len(t)
    assert h["speed_ratio_per_period"] == []  # no whole period yet
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {"velocity.png", "vorticity.png"} <= set(summary["plots"])
    for p in ("velocity.png", "vorticity.png"):
        assert (tmp_path / p).stat().st_size > 1000


def test_speed_per_period_is_the_displacement_over_each_period():
    """x = U t + a sin(2 pi t / T) + b t^2 sampled after each of 100 steps per period, as the time
    series holds it (row n after step n): period k's mean velocity is U + b T (2 k - 1) exactly,
    the oscillation cancelling over whole periods, except the first, which starts at the first
    row (one step after the start: off by at most the oscillation's displacement in one step over
    the period); a partial last period is left out."""
    T, U, a, b = 0.5, -0.3, 0.2, 0.01
    t = np.arange(1, 351) * (T / 100)  # 3.5 periods
    x = U * t + a * np.sin(2 * np.pi * t / T) + b * t ** 2
    v = speed_per_period(t, x, T)
    assert len(v) == 3
    for k, vk in enumerate(v[1:], start=2):
        assert vk == pytest.approx(U + b * T * (2 * k - 1), rel=1e-9, abs=1e-12)
    one_step = a * 2 * np.pi / 100 + abs(U) * T / 100
    assert abs(v[0] - (U + b * T)) <= one_step / (T * 0.99)
    assert speed_per_period(t, x, None) == [] and speed_per_period(t[:50], x[:50], T) == []


def test_range_per_period_is_the_extremes_of_each_whole_period():
    """alpha = c k + sin(2 pi t / T) over period k (a drift by steps): each period's range is
    [c k - 1, c k + 1] to the sampling of the sine's extremes (100 rows per period); a partial
    last period is left out."""
    T, c = 2.0, 0.1
    t = np.arange(1, 351) * (T / 100)
    k = np.minimum(np.floor((t - 1e-9) / T), 2)  # the row on a period's end belongs to it
    alpha = c * k + np.sin(2 * np.pi * t / T)
    r = range_per_period(t, alpha, T)
    assert len(r) == 3
    for j, (lo, hi) in enumerate(r):
        # a mark row is shared: the next period's drift can raise the maximum by one sample's worth
        assert lo == pytest.approx(c * j - 1, abs=2e-3) and hi == pytest.approx(c * j + 1, abs=2e-3), (j, lo, hi)
    assert range_per_period(t, alpha, None) == [] and range_per_period(t[:50], alpha[:50], T) == []


def _load_benchmark(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fields(x, path=""):
    if hasattr(x, "model_dump"):
        x = x.model_dump()
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _fields(v, f"{path}.{k}")
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            yield from _fields(v, f"{path}[{i}]")
    else:
        yield path, x


def test_the_chain_benchmark_rewrites_the_shipped_eel_with_n_links():
    # benchmarks/eel_segments.py: 8 capsule links give the shipped case file field for field;
    # 16 links halve ds and keep the body's ends (eq. 18) and the gait's last hinge at l - ds
    from importlib import resources

    from finray.casefile import load_case

    chain = _load_benchmark("eel_segments").chain_case_file
    shipped = dict(_fields(load_case(resources.files("finray.cases").joinpath("carling-eel.toml").read_text())))
    eight = dict(_fields(load_case(chain(8, "tapered_capsule"))))
    assert shipped.keys() == eight.keys()
    for key, value in shipped.items():
        assert eight[key] == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), key
    sixteen = load_case(chain(16, "wedge", "arc_length"))
    assert len(sixteen.bodies) == 16
    assert sixteen.bodies[0].shape.height_start == pytest.approx(0.0064)
    assert sixteen.bodies[15].shape.height_end == pytest.approx(0.0016)
    assert sixteen.bodies[15].hinge.law.s == pytest.approx(0.075)
    assert sixteen.bodies[15].hinge.law.conversion == "arc_length"
