"""``carling-eel``: Carling's anguilliform swimmer (paper case 2, section 3.2), its report.

The case itself is the shipped case file ``carling-eel.toml`` (8 segments, eqs. 18-21,
T = 1.2 s, water, frame following the eel). This module reads a run folder and writes
the headline numbers and the plots of paper Figs. 10-11:

* ``mean_speed`` (m/s): the centre of mass's mean forward speed over the last period
  (the wave runs head -> tail along +x, so the eel swims towards -x);
* ``wave_speed`` (m/s): the backward wave speed ``l / T`` of the midline law (wavelength l);
* ``speed_ratio`` = mean_speed / wave_speed, against Carling, Williams & Bowtell (1998):
  a final mean speed of 0.77 times the wave speed (``cases.md``, case 2);
* ``speed_ratio_per_period``: the same ratio over each period of the run, from the first
  (how far the eel is from its final speed);
* ``force_ratio``: the oscillation (standard deviation over the last period) of the
  centre-of-mass acceleration along x over that along y, which is the net forward over the
  net lateral force oscillation (Carling et al. report about 2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from finray.cases import Case, register
from finray.errors import CaseError
from finray.report import (last_period, power_headline, read_run_folder, speed_per_period, summary,
                            vorticity_animation, write_summary)

__all__ = ["report", "CARLING_SPEED_RATIO"]

CASE_FILE = "carling-eel.toml"
CARLING_SPEED_RATIO = 0.77  # Carling, Williams & Bowtell 1998: final mean speed / wave speed


def _case_numbers(meta: dict) -> tuple[float, float]:
    """Body length and period of the run (from its case file parameters, else the paper's)."""
    length, period = meta.get("body_length"), meta.get("period")
    if not (length and period):
        raise CaseError("run.json gives no body length or period: not a carling-eel run folder")
    return float(length), float(period)


def report(out_dir: Path) -> dict:
    """Headline numbers and plots of a carling-eel run folder (reads only the folder)."""
    from finray.io.plots import _plt, plot_vorticity, save_figure

    run = read_run_folder(out_dir)
    if run.steps_done < 3:
        raise CaseError(f"{run.path} has no time series yet (status {run.meta.get('status')!r})")
    tab = run.table
    length, T = _case_numbers(run.meta)
    t = tab["t"]
    cx, cy = tab["com_x"], tab["com_y"]
    ucx, ucy = np.gradient(cx, t), np.gradient(cy, t)
    last = last_period(t, T)
    span = t[last][-1] - t[last][0]
    # mean forward (-x) speed of the CoM over the last period, from its displacement
    mean_speed = float(-(cx[last][-1] - cx[last][0]) / span) if span > 0 else float("nan")
    wave_speed = length / T
    ax_, ay_ = np.gradient(ucx, t), np.gradient(ucy, t)
    headline = {
        "mean_speed": mean_speed, "wave_speed": wave_speed, "speed_ratio": mean_speed / wave_speed,
        "speed_ratio_per_period": [-v / wave_speed for v in speed_per_period(t, cx, T)],
        "reference_speed_ratio": CARLING_SPEED_RATIO,
        "mean_lateral_speed": float(ucy[last].mean()),
        "force_ratio": float(np.std(ax_[last]) / max(np.std(ay_[last]), 1e-300)),
        "distance_body_lengths": float(-(cx[-1] - cx[0]) / length),
        "periods_done": float((t[-1] - t[0]) / T), "steps": run.steps_done, "dt": run.meta.get("dt"),
        "cells": int(np.prod(run.meta["grid"]["shape"])),
    }
    headline.update(power_headline(tab, last))
    plt = _plt()
    fig, axs = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    axs[0].plot(t / T, -ucx, label="forward (CoM, -x)")
    axs[0].plot(t / T, -tab["u"], lw=0.6, alpha=0.6, label="forward (head segment)")
    axs[0].axhline(CARLING_SPEED_RATIO * wave_speed, color="k", ls="--", lw=0.8,
                   label="Carling et al.: 0.77 x wave speed")
    axs[0].set_ylabel("forward velocity (m/s)")
    axs[0].legend(fontsize=8)
    axs[1].plot(t / T, ucy, label="lateral (CoM)")
    axs[1].plot(t / T, tab["v"], lw=0.6, alpha=0.6, label="lateral (head segment)")
    axs[1].set_ylabel("lateral velocity (m/s)")
    axs[1].set_xlabel("t / T")
    axs[1].legend(fontsize=8)
    fig.suptitle("carling-eel: velocities (paper Fig. 10)")
    path = save_figure(fig, run.path / "velocity.png")
    plots = [path]
    img = run.last_snapshot()
    if img is not None:  # the wake, paper Fig. 11: z vorticity from -3 to 3 (1/s) in 20 intervals
        plots.append(plot_vorticity(run.path / "vorticity.png", img, vmax=3.0, n_levels=20, length_unit="m",
                                    unit="1/s"))
    plots += vorticity_animation(run, vmax=3.0, length_unit="m")
    data = summary(run, headline, plots)
    write_summary(run, data)
    return data


register(Case("carling-eel", "Carling's 8-segment anguilliform eel (paper case 2), self-propelled in water, 2D",
              {}, {}, reporter=report, case_file=CASE_FILE))
