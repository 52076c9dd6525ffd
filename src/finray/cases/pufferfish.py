"""``pufferfish``: the self-propelled pufferfish with deformable median fins (paper case 4, section 3.4).

The set-up is the shipped case file ``pufferfish.toml`` (rigid ellipsoidal body, dorsal,
anal and caudal fin-ray fins, eqs. 27-29 with Table 3, the geometry chosen where the paper
gives only figures, 30 periods from rest with the frame following the fish along x, y and z).

Headline numbers (``summary.json``), over the last period:

* ``mean_speed_bl_per_s``: the centre of mass's mean forward (-x) speed in body lengths
  (L = 0.11 m) per second, against the paper's 1.71 BL/s and the live fish's 2 BL/s
  (Li et al. 2018, ``cases.md`` case 4);
* ``power_in`` (W, eq. 34: each fin's pressure moment about its base axis times its mean ray
  angular velocity), ``power_out`` (W, eq. 32: the fins' x force, eq. 33, times the mean
  speed) and ``efficiency`` (eq. 31); the paper: 1.79 mW, 0.8 mW, 45.44%;
* ``speed_per_period_bl_per_s``: the same forward speed over each period of the run, from the
  first (how the fish accelerates or slows);
* ``distance_body_lengths`` (the paper: about 8 BL in 30 periods) and the force coefficients
  ``Cf_x_<body>`` = F_x / (1/2 rho u_x^2 A) (eq. 30), A the largest cross-section of the body
  (pi b c of the ellipsoid), the sign as in paper Fig. 23 (negative: thrust, towards -x), from
  the surface stress, and ``Cf_x_<body>_momentum`` from the momentum exchange
  (:func:`finray.power.momentum_exchange_force`, the force the coupled dynamics feels).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from finray.casefile import load_case, load_setup, shipped_case_text
from finray.cases import Case, flat_parameters, register
from finray.cases.vacuum import check_positive
from finray.errors import CaseError
from finray.power import momentum_exchange_force
from finray.report import (last_period, power_headline, read_run_folder, speed_per_period, summary,
                            vorticity_animation, write_summary)
from finray.setup import CoupledSetup

__all__ = ["build", "report", "PAPER_BL_PER_S", "LIVE_FISH_BL_PER_S", "PAPER_POWER_IN", "PAPER_POWER_OUT",
           "PAPER_EFFICIENCY"]

CASE_FILE = "pufferfish.toml"
_TEXT = shipped_case_text("pufferfish")
FINS = ("dorsal", "anal", "caudal")

PAPER_BL_PER_S = 1.71  # paper section 3.4, after about 30 periods
LIVE_FISH_BL_PER_S = 2.0  # Li et al. 2018, the live fish
PAPER_POWER_IN = 1.79e-3  # W, eq. 34
PAPER_POWER_OUT = 0.8e-3  # W, eq. 32
PAPER_EFFICIENCY = 0.4544  # eq. 31
PAPER_DISTANCE_BL = 8.0  # about 8 BL in 30 periods (paper Fig. 22)


def _flat(spec) -> dict:
    d, t = spec.domain, spec.time
    return {"h": d.h, "fin_cells": spec.bodies[1].shape.thickness / d.h, "periods": t.periods,
            "steps_per_period": t.steps_per_period, "float64": d.precision == "float64"}


DEFAULTS, QUICK = flat_parameters(_TEXT, _flat)


def fields(params: dict) -> dict:
    """The case-file fields the flat parameters set (checked first)."""
    check_positive(params, "pufferfish", "h", "fin_cells", "periods", "steps_per_period")
    if params["fin_cells"] < 2:
        raise CaseError(f"case 'pufferfish': fin_cells = {params['fin_cells']!r}; the fins must be at least "
                        "2 cells thick for the grid to represent them")
    ov = {"domain.h": float(params["h"]), "time.periods": float(params["periods"]),
          "time.steps_per_period": int(params["steps_per_period"]),
          "domain.precision": "float64" if params["float64"] else "float32"}
    for i in (1, 2, 3):
        ov[f"bodies[{i}].shape.thickness"] = float(params["fin_cells"] * params["h"])
    return ov


def build(params: dict) -> CoupledSetup:
    """The coupled set-up: the case file with the flat parameters applied."""
    setup = load_setup(_TEXT, fields(params), label=f"case file {CASE_FILE}")
    return dataclasses.replace(setup, params=dict(params))


def _cross_section() -> float:
    """Largest cross-section of the body ellipsoid, ``pi b c`` (the area of eq. 30)."""
    body = load_case(_TEXT).bodies[0].shape
    return math.pi * body.b * body.c


def report(out_dir: Path) -> dict:
    """Headline numbers and plots (paper Figs. 22-24) of a pufferfish run folder."""
    from finray.io.plots import _plt, plot_vortex_planes, save_figure
    from finray.io.topology import plot_vortex_topology

    run = read_run_folder(out_dir)
    if run.steps_done < 3:
        raise CaseError(f"{run.path} has no time series yet (status {run.meta.get('status')!r})")
    tab, meta = run.table, run.meta
    T, L = float(meta["period"]), float(meta.get("body_length") or 0.11)
    t, cx = tab["t"], tab["com_x"]
    last = last_period(t, T)
    span = t[last][-1] - t[last][0]
    u = float(-(cx[last][-1] - cx[last][0]) / span) if span > 0 else float("nan")  # forward = -x
    rho = float((meta.get("params") or {}).get("fluid", {}).get("density", 1000.0))
    A = _cross_section()
    q = 0.5 * rho * u * u * A
    headline = {"mean_speed_bl_per_s": u / L, "mean_speed": u, "paper_bl_per_s": PAPER_BL_PER_S,
                "live_fish_bl_per_s": LIVE_FISH_BL_PER_S,
                "distance_body_lengths": float(-(cx[-1] - cx[0]) / L), "periods_done": float((t[-1] - t[0]) / T),
                "speed_per_period_bl_per_s": [-v / L for v in speed_per_period(t, cx, T)]}
    headline.update(power_headline(tab, last))
    headline.update({"paper_power_in": PAPER_POWER_IN, "paper_power_out": PAPER_POWER_OUT,
                     "paper_efficiency": PAPER_EFFICIENCY})
    cf = {}
    for b in ("body",) + FINS:
        if f"Fp_x_{b}" in tab:
            fx = tab[f"Fp_x_{b}"] + tab[f"Fv_x_{b}"]
            cf[b] = fx / q if q > 0 else np.full_like(fx, np.nan)
            headline[f"Cf_x_{b}"] = float(cf[b][last].mean())
        if f"Pm_x_{b}" in tab and q > 0:  # the momentum exchange: what the coupled dynamics feels
            headline[f"Cf_x_{b}_momentum"] = float((momentum_exchange_force(tab, b, "x")[last] / q).mean())
    headline.update({"steps": run.steps_done, "dt": meta.get("dt"), "cells": int(np.prod(meta["grid"]["shape"]))})
    plt = _plt()
    ucx = np.gradient(cx, t)
    fig, axs = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    axs[0].plot(t / T, -ucx / L, label="finray (centre of mass)")
    axs[0].axhline(PAPER_BL_PER_S, color="k", ls="--", lw=0.8, label="paper: 1.71 BL/s")
    axs[0].axhline(LIVE_FISH_BL_PER_S, color="C3", ls=":", lw=0.8, label="live fish: 2 BL/s")
    axs[0].set_ylabel("forward speed -u_x (BL/s)")
    axs[0].legend(fontsize=8)
    axs[1].plot(t / T, -(cx - cx[0]) / L)
    axs[1].set_ylabel("distance -x (BL)")
    axs[1].set_xlabel("t / T")
    fig.suptitle("pufferfish: velocity and displacement along x (paper Fig. 22)")
    plots = [save_figure(fig, run.path / "velocity.png")]
    if cf:
        fig, ax = plt.subplots(figsize=(7, 4))
        tl = (t[last] - t[last][0]) / T
        for b, c in cf.items():
            ax.plot(tl, c[last], label=b)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("t / T (last period)")
        ax.set_ylabel("C_f = F_x / (0.5 rho u_x^2 A)")
        ax.set_title("pufferfish: force coefficients, eq. 30 (paper Fig. 23; negative: thrust)")
        ax.legend(fontsize=8)
        plots.append(save_figure(fig, run.path / "force_coefficients.png"))
    img = run.last_snapshot()
    if img is not None and len(img.shape) == 3:  # paper Fig. 24
        centre = (float(cx[-1]) - 0.0, float(tab["com_y"][-1]), float(tab["com_z"][-1])) if "com_z" in tab else None
        plots.append(plot_vortex_planes(run.path / "vortex_planes.png", img, centre=centre,
                                        title="pufferfish: |vorticity| (paper Fig. 24)"))
        plots.append(plot_vortex_topology(run.path / "vortex_topology.png", img,
                                          title="pufferfish: vortex topology (paper Fig. 24)"))
    plots += vorticity_animation(run, vmax=15.0, length_unit="m")  # z vorticity, the middle z layer
    data = summary(run, headline, plots)
    write_summary(run, data)
    return data


register(Case("pufferfish", "Self-propelled pufferfish with deformable dorsal, anal and caudal fins (paper case 4), 3D",
              DEFAULTS, QUICK, builder=build, reporter=report, case_file=CASE_FILE, fields=fields))
