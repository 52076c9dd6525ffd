"""``elongated-eel``: Carling's eel gait on a slender 3D eel in the reduced-order fluid.

The chain and gait of paper case 2 (``finray.swimmers.carling_eel``: 8 links, eqs. 18-21),
here a neutrally buoyant 3D eel of round sections whose diameter is Carling's width
(eq. 18), swimming free in the plane in Lighthill's elongated-body fluid with resistive
drag (:mod:`finray.elongated`, ``methods.md`` 5): added mass in the recursion, the tail
term, normal drag ``C_n`` and tangential friction ``C_t`` (default: Blasius' laminar
``1.328 / sqrt(Re)`` at the default wave speed, ``Re = c l / nu = 5333``).

A run takes seconds where the Navier-Stokes ``carling-eel`` takes hours. It answers a
different question: the theory is slender-body and three-dimensional, with no vortex-body
interaction, so its speed is not to be compared with Carling's 2D flow (0.77 of the wave
speed) or with ``carling-eel``. Headline: ``mean_speed`` (m/s, centre of mass, last
period), ``wave_speed`` (``l / T``), ``speed_ratio`` and ``speed_ratio_per_period``,
``power_in`` (W: the actuator torques times the hinge rates, eq. 34, mean over the last
period), ``cost_of_transport`` (``power_in / (mass mean_speed)``, J/(kg m)) and ``mass`` (kg).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from finray import elongated, swimmers
from finray.cases import Case, register
from finray.cases.vacuum import check_positive, finish, read_run, run_model
from finray.errors import CaseError
from finray.io.plots import _plt, plot_reference_body, save_figure
from finray.mbd import initial_state

DEFAULTS = {
    "length": 0.08,  # body length l (m)
    "period": 1.2,  # undulation period T (s)
    "amplitude": 0.125,  # tail half-amplitude, in l (eq. 19)
    "n_segments": 8,
    "fluid_density": 1000.0,
    "density_ratio": 1.0,
    "c_n": 1.0,
    "c_t": 0.0182,  # 1.328 / sqrt(5333)
    "periods": 15.0,
    "steps_per_period": 300,
    "output_every": 3,
}
QUICK = {"periods": 3.0, "steps_per_period": 120, "output_every": 2}
NOTES = {
    "length": "body length l (m)", "period": "undulation period T (s)",
    "amplitude": "tail half-amplitude of the midline wave, in body lengths (eq. 19)",
    "n_segments": "links of the chain", "fluid_density": "water density (kg/m^3)",
    "density_ratio": "body density over the fluid's", "c_n": "normal drag coefficient of a section",
    "c_t": ("tangential (skin friction) coefficient on the wetted perimeter (Blasius 1.328 / sqrt(Re) "
            "at the default Re = 5333; set it anew when l or T change)"),
    "periods": "periods of the gait", "steps_per_period": "RK4 steps per period",
    "output_every": "steps between two rows of timeseries.csv",
}


def _check(params: dict):
    check_positive(params, "elongated-eel", "length", "period", "amplitude", "fluid_density", "density_ratio",
                   "periods", "steps_per_period", "output_every")
    for name in ("c_n", "c_t"):
        v = params[name]
        if not (isinstance(v, (int, float)) and v >= 0 and math.isfinite(v)):
            raise CaseError(f"case 'elongated-eel': parameter {name!r} must be >= 0, got {v!r}")
    n = params["n_segments"]
    if not (isinstance(n, int) and n >= 2):
        raise CaseError(f"case 'elongated-eel': parameter 'n_segments' must be an integer >= 2, got {n!r}")
    for name in ("steps_per_period", "output_every"):
        if not isinstance(params[name], int):
            raise CaseError(f"case 'elongated-eel': parameter {name!r} must be an integer, got {params[name]!r}")


def width(s, length):
    """Carling's full width, eq. 18, scaled with the body length."""
    return (0.0064 - 0.0048 * (3.0 - 2.0 * s / length) * (s / length) ** 2) * length / 0.08


def eel(params: dict):
    """The tree (section masses) and its strips."""
    length, n = params["length"], params["n_segments"]
    model = swimmers.carling_eel(length=length, n_segments=n, period=params["period"],
                                 amplitude=params["amplitude"], ramp=params["period"])
    ds = length / n
    rho = params["fluid_density"]
    body = elongated.elongated_body(model, [(f"S{j}", 0.0, ds) for j in range(n)], lambda s: width(s, length),
                                    rho=rho, c_n=params["c_n"], c_t=params["c_t"])
    return elongated.with_section_masses(model, body, rho * params["density_ratio"]), body


def run(out_dir: Path, params: dict, progress: bool = True) -> dict:
    _check(params)
    model, body = eel(params)
    dt = params["period"] / params["steps_per_period"]
    n_steps = int(round(params["periods"] * params["steps_per_period"]))
    _, wall = run_model(elongated.with_added_mass(model, body), initial_state(model), out_dir, dt, n_steps,
                        params["output_every"], progress, label="elongated-eel", f_ext=elongated.fluid_wrench(body))
    finish(out_dir, "elongated-eel", params, {}, wall, [])  # the parameters, for report
    return report(out_dir)


def report(out_dir: Path) -> dict:
    """Headline and plots from the folder's ``timeseries.csv`` and ``summary.json`` (``finray plot DIR``)."""
    out_dir = Path(out_dir)
    old, params, table = read_run(out_dir, "elongated-eel", tuple(DEFAULTS), ("t", "com_x"))
    wall = old["wall_time_s"]
    T, length = params["period"], params["length"]
    t, cx = table["t"], table["com_x"]
    wave = length / T
    starts = np.arange(0.0, t[-1] - T + 1e-9 * T, T)
    per = [float(-(np.interp(a + T, t, cx) - np.interp(a, t, cx)) / T) for a in starts]
    mean_speed = per[-1] if per else float("nan")
    # input power (eq. 34): the actuator torques times the hinge rates, mean over the last period
    model, _ = eel(params)
    hinges = [model.names[j] for j in model.order[1:]]
    p_in = sum(table[f"torque_{n}"] * np.gradient(table[f"theta_{n}"], t) for n in hinges)
    last = t >= t[-1] - T * (1 + 1e-9)
    pl, tl = p_in[last], t[last]
    power_in = float(np.sum(0.5 * (pl[1:] + pl[:-1]) * np.diff(tl)) / (tl[-1] - tl[0])) if per else float("nan")
    mass = float(np.sum(np.asarray(model.mass)))
    headline = {
        "mean_speed": mean_speed, "wave_speed": wave, "speed_ratio": mean_speed / wave,
        "speed_ratio_per_period": [v / wave for v in per],
        "power_in": power_in, "cost_of_transport": power_in / (mass * mean_speed) if per else float("nan"),
        "mass": mass,
        "distance_body_lengths": float(-(cx[-1] - cx[0]) / length),
        "c_n": params["c_n"], "c_t": params["c_t"],
        "steps": int(round(params["periods"] * params["steps_per_period"])),
        "dt": T / params["steps_per_period"],
    }
    plots = plot_reference_body(out_dir, table, "elongated-eel: reference body", length_unit="m", period=T)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(t / T, -np.gradient(cx, t) / wave, lw=0.8, label="centre of mass, instantaneous")
    if per:
        ax.step(np.append(starts, starts[-1] + T) / T, np.append(per, per[-1]) / wave, where="post", color="C3",
                label="mean over each period")
    ax.set_xlabel("t / T")
    ax.set_ylabel("forward speed / wave speed")
    ax.set_title("elongated-eel: Lighthill's elongated-body fluid with drag")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    plots.append(save_figure(fig, out_dir / "velocity.png"))
    return finish(out_dir, "elongated-eel", params, headline, wall, plots)


register(Case("elongated-eel",
              "Carling's eel gait (paper case 2) on a slender 3D eel in Lighthill's elongated-body fluid, in seconds",
              DEFAULTS, QUICK, run, reporter=report, validate=_check, notes=NOTES))
