"""``three-link-vacuum``: the paper's case 1 swimmer (Eldredge 2008) without fluid.

Three identical uniform ellipses (length a, aspect ratio 10), 0.2a tip gaps with
the hinges in the middle of the gaps, B0 in the middle, theta_1 = cos(t - pi/2),
theta_2 = -cos(t) (eq. 16). Released from rest with zero total momentum, the
swimmer cannot translate its centre of mass in vacuum, but its reference body
rotates and moves: the purely kinematic part of the paper's Fig. 5.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from finray import swimmers
from finray.cases import Case, register
from finray.cases.vacuum import check_positive, finish, read_run, run_model
from finray.io.plots import plot_reference_body
from finray.mbd import initial_state, zero_momentum_velocity

DEFAULTS = {
    "a": 1.0,  # link length
    "aspect": 10.0,  # major / minor axis
    "gap": 0.2,  # tip-to-tip gap in units of a
    "density": 1.0,  # body density (only scales torques in vacuum)
    "amplitude": 1.0,  # hinge amplitude, rad (eq. 16)
    "omega": 1.0,  # hinge angular frequency, rad per unit time (eq. 16)
    "periods": 10.0,
    "steps_per_period": 500,  # dt = T/500 as in the paper
    "output_every": 5,
}
QUICK = {"periods": 2.0, "steps_per_period": 200, "output_every": 2}


def run(out_dir: Path, params: dict, progress: bool = True) -> dict:
    check_positive(params, "three-link-vacuum", "a", "aspect", "density", "omega", "periods",
                   "steps_per_period", "output_every")
    model = swimmers.three_link(params["a"], params["aspect"], params["gap"], params["density"],
                                params["amplitude"], params["omega"])
    state = initial_state(model)
    state = state._replace(velocity=zero_momentum_velocity(model, state))
    T = 2 * math.pi / params["omega"]
    dt = T / params["steps_per_period"]
    n_steps = int(round(params["periods"] * params["steps_per_period"]))
    recs, wall = run_model(model, state, out_dir, dt, n_steps, params["output_every"], progress,
                           label="three-link-vacuum")
    h = np.asarray(recs.momentum)
    # the momentum is not in timeseries.csv: the report keeps it from here
    finish(out_dir, "three-link-vacuum", params, {"momentum_drift": float(np.abs(h - h[0]).max())}, wall, [])
    return report(out_dir)


def report(out_dir: Path) -> dict:
    """Headline and plots from the folder's ``timeseries.csv`` and ``summary.json`` (``finray plot DIR``)."""
    out_dir = Path(out_dir)
    old, params, table = read_run(out_dir, "three-link-vacuum", tuple(DEFAULTS),
                                 ("angle", "x", "y", "com_x", "com_y"))
    T = 2 * math.pi / params["omega"]
    ang = table["angle"]
    com = np.stack([table["com_x"], table["com_y"]], axis=1)
    headline = {
        "alpha_min": float(ang.min()),
        "alpha_max": float(ang.max()),
        "alpha_drift_per_period": float((ang[-1] - ang[0]) / params["periods"]),
        "x_range": float(np.ptp(table["x"])),
        "y_range": float(np.ptp(table["y"])),
        "com_drift": float(np.abs(com - com[0]).max()),
        "momentum_drift": (old.get("headline") or {}).get("momentum_drift"),
        "steps": int(round(params["periods"] * params["steps_per_period"])),
        "dt": T / params["steps_per_period"],
    }
    plots = plot_reference_body(out_dir, table, "three-link swimmer in vacuum (eq. 16)", period=T)
    return finish(out_dir, "three-link-vacuum", params, headline, old["wall_time_s"], plots)


register(Case("three-link-vacuum",
              "Eldredge's three-link swimmer (paper case 1) in vacuum: prescribed hinges, free base",
              DEFAULTS, QUICK, run, reporter=report,
              notes={"a": "link length", "aspect": "major over minor axis of each ellipse",
                     "gap": "tip-to-tip gap, in a", "density": "body density (in vacuum it only scales the torques)",
                     "amplitude": "hinge amplitude, rad (eq. 16)", "omega": "hinge angular frequency (eq. 16)",
                     "periods": "periods of the hinge motion", "steps_per_period": "time steps per period",
                     "output_every": "steps between two rows of timeseries.csv"}))
