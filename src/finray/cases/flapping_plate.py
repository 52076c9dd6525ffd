"""``flapping-plate``: a rigid plate on a torsional spring, heaved at its leading edge (issue 4).

Two links: a shapeless driver B0 whose base is heaved, ``y(t) = h0 sin(omega t)``, with
``x`` and the rotation fixed (a tethered swimmer), and a rigid plate B1 of chord ``c``
and thickness ``thickness * c`` (an ellipse) hinged at its leading edge by a passive
torsional spring of stiffness ``k`` (no damper). The fluid pitches the plate; the
plate's pitch response and the mean thrust on the tether depend on ``k``.

Published behaviour compared with: for a heaving plate with a torsional spring at its
leading edge, thrust peaks when the heave frequency is near the natural frequency of
the *fluid-loaded* spring-plate system (Moore 2014, J. Fluid Mech. 757, 666; Floryan &
Rowley 2018, J. Fluid Mech. 853, 271 — linear inviscid theory; Spagnolie et al. 2010,
Phys. Fluids 22, 041903, for the free-swimming version). The fluid-loaded natural
stiffness used here for the heave frequency omega is

    k_res = omega^2 (I_s + I_a),   I_a = 9 pi rho c^4 / 128,

``I_s`` the plate's moment of inertia about the hinge and ``I_a`` the added moment of
inertia of a flat plate pitching about its leading edge (non-circulatory term of
Theodorsen's theory: pi rho b^4 (1/8 + a^2) with half-chord b = c/2 and a = -1).
The sweep reports the thrust and the pitch response against ``k / k_res``. The
resonance of the driven system is measured where the pitch lags the heave by a
quarter period (the plate is a base-excited oscillator: the inertial forcing is in
phase with the heave displacement). The check: the thrust has an interior maximum
and it lies at that measured resonance (within 30% in k). At Re = 150 the measured
resonance sits at about 2.3 k_res: the circulatory and viscous loads roughly double
the effective added inertia of the non-circulatory estimate.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

__all__ = ["resonant_stiffness", "flapping_plate", "stiffness_sweep"]


def _plate(c, thickness, density):
    from finray.mbd import inertia

    return inertia.ellipse(c, thickness * c, density)


def resonant_stiffness(omega: float, c: float = 1.0, thickness: float = 0.12, density: float = 1.0,
                       rho: float = 1.0) -> float:
    """``k_res = omega^2 (I_s + I_a)`` of the module docstring."""
    props = _plate(c, thickness, density)
    i_s = float(np.asarray(props.inertia).reshape(-1)[-1]) + props.mass * (c / 2) ** 2  # about the hinge
    i_a = 9 * math.pi * rho * c ** 4 / 128
    return omega ** 2 * (i_s + i_a)


def flapping_plate(stiffness: float, heave: float = 0.25, frequency: float = 1.0, re: float = 150.0,
                   thickness: float = 0.12, density: float = 1.0, cells_per_c: int = 20, domain=(8.0, 6.0),
                   periods: float = 4.0, steps_per_period: int = 200, measure_periods: float = 2.0,
                   float64: bool = False, progress=None) -> dict:
    """One tethered run: mean thrust and pitch response over the last ``measure_periods``.

    ``re = U c / nu`` with the peak heave speed ``U = 2 pi f h0``. Thrust is the mean
    hydrodynamic force along -x (the plate trails along +x) on the whole swimmer, from the
    tether's constraint force: ``F_h = -F_tether`` on average (no mean acceleration).
    ``series``: time, heave, pitch and the tether's x force at each step end. ``progress``:
    a :class:`finray.runner.ProgressLine` shown after each chunk.
    """
    from finray import coupling
    from finray.bodies import geometry as geo
    from finray.fluid import flow
    from finray.fluid.grid import Grid
    from finray.mbd import Body, Hinge, build_model, initial_state, inertia
    from finray.mbd.model import Base
    from finray.mbd.motion import Sinusoid

    c = 1.0
    omega = 2 * math.pi * frequency
    T = 1.0 / frequency
    u_ref = omega * heave
    nu = u_ref * c / re
    base = Base(modes={"x": "fixed", "angle": "fixed", "y": "prescribed"}, laws={"y": Sinusoid(heave, omega, 0.0)})
    driver = inertia.direct(1e-3, [0.0, 0.0], [[1e-6]])
    bodies = [Body("driver", driver), Body("plate", _plate(c, thickness, density))]
    hinges = [None, Hinge.at([0.0, 0.0], [c / 2, 0.0], mode="passive", stiffness=float(stiffness))]
    model = build_model(bodies, [-1, 0], hinges, base=base, dim=2, law_horizon=T)
    shapes = (None, geo.Ellipse(c, thickness * c))
    n = int(cells_per_c)
    lx, ly = domain
    dtype = jnp.float64 if float64 else jnp.float32
    grid = Grid((int(round(lx * n)), int(round(ly * n))), c / n, [("noslip", "noslip")] * 2,
                origin=(-0.4 * lx, -ly / 2), dtype=dtype)
    prm = flow.params(grid, nu=nu)
    dt = T / steps_per_period
    n_steps = int(round(periods * steps_per_period))
    t0 = time.perf_counter()
    cs, infos = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), dt, n_steps,
                                          chunk=min(n_steps, 200),
                                          callback=progress.chunk_callback(n_steps * dt) if progress else None)
    wall = time.perf_counter() - t0
    t = np.concatenate([np.asarray(i.state.t) for i in infos])
    q = np.concatenate([np.asarray(i.state.q)[:, 1] for i in infos])
    tether = np.concatenate([np.asarray(i.base_force)[:, 1] for i in infos])  # x component
    out = {"stiffness": float(stiffness), **_measure(t, q, tether, frequency, measure_periods), "re": re,
           "cells": grid.ncells, "steps": n_steps, "wall_s": wall}
    out["series"] = {"t": t, "heave": heave * np.sin(omega * t), "pitch": q, "tether_x": tether}
    return out


def _measure(t, q, tether, frequency: float, measure_periods: float) -> dict:
    """Mean thrust and the pitch's first harmonic over the last ``measure_periods``.

    Thrust: ``F_h,x = -F_tether`` on average, and thrust is ``-F_h,x``, so it is the tether's mean
    x force. Pitch: amplitude and phase relative to the heave ``sin(omega t)``."""
    omega, T = 2 * math.pi * frequency, 1.0 / frequency
    m = t > t[-1] - measure_periods * T + 1e-9
    a1 = 2 * np.mean(q[m] * np.sin(omega * t[m]))
    b1 = 2 * np.mean(q[m] * np.cos(omega * t[m]))
    return {"thrust": float(np.mean(tether[m])), "pitch_amplitude": float(math.hypot(a1, b1)),
            "pitch_phase": float(math.atan2(b1, a1)), "pitch_max": float(np.max(np.abs(q[m])))}


def stiffness_sweep(ratios=(0.25, 0.5, 1.0, 2.0, 4.0), show_progress: bool = False, **kw) -> dict:
    """Runs at ``k = ratio * k_res``; the ratio of the thrust maximum (parabola in log k through the best point).
    ``show_progress``: a progress line on stderr for each run."""
    from finray.runner import ProgressLine

    omega = 2 * math.pi * kw.get("frequency", 1.0)
    k_res = resonant_stiffness(omega, thickness=kw.get("thickness", 0.12), density=kw.get("density", 1.0))
    runs = []
    for i, r in enumerate(ratios):
        line = ProgressLine(f"flapping-plate k = {r:.3g} k_res ({i + 1}/{len(ratios)})") if show_progress else None
        try:
            runs.append(flapping_plate(r * k_res, progress=line, **kw))
        finally:
            if line is not None:
                line.close()
    return {"k_res": k_res, **_resonance(ratios, runs), "runs": runs}


def _resonance(ratios, runs) -> dict:
    """The sweep's thrust and pitch lists, the thrust peak and the quarter-period lag (in k / k_res)."""
    thrust = np.array([r["thrust"] for r in runs])
    x = np.log(np.asarray(ratios, dtype=float))
    i = int(np.argmax(thrust))
    peak = float(np.exp(x[i]))
    if 0 < i < len(x) - 1:  # vertex of the parabola through the best point and its neighbours
        p = np.polyfit(x[i - 1:i + 2], thrust[i - 1:i + 2], 2)
        if p[0] < 0:
            peak = float(np.exp(-p[1] / (2 * p[0])))
    phase = np.array([r["pitch_phase"] for r in runs])
    quad = float("nan")  # first crossing of the quarter-period lag, interpolated in log k
    for j in range(len(x) - 1):
        if (phase[j] + math.pi / 2) * (phase[j + 1] + math.pi / 2) <= 0 and phase[j + 1] != phase[j]:
            quad = float(np.exp(x[j] + (x[j + 1] - x[j]) * (-math.pi / 2 - phase[j]) / (phase[j + 1] - phase[j])))
            break
    return {"ratios": list(map(float, ratios)), "thrust": thrust.tolist(),
            "pitch_amplitude": [r["pitch_amplitude"] for r in runs], "pitch_phase": phase.tolist(),
            "peak_ratio": peak, "peak_index": i, "quadrature_ratio": quad}


DEFAULTS = {"heave": 0.25, "frequency": 1.0, "re": 150.0, "thickness": 0.12, "density": 1.0, "cells_per_c": 32,
            "periods": 6.0, "steps_per_period": 300, "ratio_min": 0.125, "ratio_max": 8.0, "n_ratios": 7,
            "float64": False}
QUICK = {"cells_per_c": 20, "periods": 4.0, "steps_per_period": 200, "ratio_min": 0.25, "ratio_max": 4.0,
         "n_ratios": 5}


NOTES = {"heave": "heave amplitude h0 of the leading edge, in chords c", "frequency": "heave frequency f",
         "re": "Reynolds number U c / nu with the peak heave speed U = 2 pi f h0",
         "thickness": "plate thickness, in c (an ellipse)", "density": "plate density over the fluid's",
         "cells_per_c": "cells per chord", "periods": "heave periods of each run",
         "steps_per_period": "time steps per heave period", "ratio_min": "smallest spring stiffness, in k_res",
         "ratio_max": "largest spring stiffness, in k_res",
         "n_ratios": "stiffnesses in the sweep, geometrically spaced", "float64": "double precision"}


MEASURE_PERIODS = 2.0  # the last periods of each run, over which thrust and pitch are measured


def _run(out_dir: Path, params: dict, progress: bool = True) -> dict:
    from finray.cases.vacuum import check_positive, summary, write_summary
    from finray.io.output import write_csv

    check_positive(params, "flapping-plate", "heave", "frequency", "re", "thickness", "density", "cells_per_c",
                   "periods", "steps_per_period", "ratio_min", "ratio_max", "n_ratios")
    p = dict(params)
    ratios = np.geomspace(p.pop("ratio_min"), p.pop("ratio_max"), int(p.pop("n_ratios")))
    t0 = time.perf_counter()
    res = stiffness_sweep(tuple(ratios), show_progress=progress, measure_periods=MEASURE_PERIODS, **p)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # one block of rows per stiffness: k / k_res, t, heave, pitch, tether force
    rows = [np.column_stack([np.full_like(run["series"]["t"], r), *run["series"].values()])
            for r, run in zip(res["ratios"], res["runs"])]
    write_csv(out_dir / "timeseries.csv", ["k_ratio", *res["runs"][0]["series"]], np.concatenate(rows))
    # the parameters and wall time; report measures the headline from timeseries.csv
    write_summary(out_dir, summary("flapping-plate", params, {}, time.perf_counter() - t0))
    return report(out_dir)


def report(out_dir: Path) -> dict:
    """Thrust, pitch response and resonance from the folder's ``timeseries.csv`` (``finray plot
    DIR``), its plots, and ``summary.json`` with them."""
    from finray.cases.vacuum import read_run, write_summary

    out_dir = Path(out_dir)
    data, params, table = read_run(out_dir, "flapping-plate", tuple(DEFAULTS),
                                   ("k_ratio", "t", "heave", "pitch", "tether_x"))
    ratios = list(dict.fromkeys(table["k_ratio"].tolist()))  # in the order of the runs
    runs = []
    for r in ratios:
        m = table["k_ratio"] == r
        runs.append(_measure(table["t"][m], table["pitch"][m], table["tether_x"][m], params["frequency"],
                             MEASURE_PERIODS))
    res = _resonance(ratios, runs)
    k_res = resonant_stiffness(2 * math.pi * params["frequency"], thickness=params["thickness"],
                               density=params["density"])
    data["headline"] = {"k_res": k_res, **{k: res[k] for k in ("ratios", "thrust", "pitch_amplitude", "pitch_phase",
                                                               "peak_ratio", "quadrature_ratio")}}
    data["reference"] = {"peak_ratio": "at the resonance (quadrature_ratio): thrust peaks at the fluid-loaded "
                                       "natural frequency",
                         "source": "Moore 2014 JFM 757; Floryan & Rowley 2018 JFM 853; Spagnolie et al. 2010"}
    data["plots"] = [_plot(out_dir, res).name, _plot_pitch(out_dir, table, ratios, params["frequency"]).name]
    write_summary(out_dir, data)
    return data


def _plot_pitch(out_dir: Path, table: dict, ratios: list, frequency: float) -> Path:
    from finray.io.plots import _plt, save_figure

    plt = _plt()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8.4, 5.4), sharex=True)
    for i, r in enumerate(ratios):
        m = table["k_ratio"] == r
        t = table["t"][m] * frequency
        ax.plot(t, table["pitch"][m], lw=0.9, color=f"C{i % 10}", label=f"k = {r:.3g} k_res")
        bx.plot(t, table["tether_x"][m], lw=0.7, color=f"C{i % 10}")
    m = table["k_ratio"] == ratios[0]
    ax.plot(table["t"][m] * frequency, table["heave"][m], color="k", lw=0.8, ls=":", label="heave (c)")
    ax.set_ylabel("pitch (rad)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    bx.set_ylabel("thrust: tether x force")
    bx.set_xlabel("t f")
    bx.grid(alpha=0.3)
    ax.set_title("heaved plate on a torsional spring: pitch and thrust against time")
    return save_figure(fig, out_dir / "pitch.png")


def _plot(out_dir: Path, res: dict) -> Path:
    from finray.io.plots import _plt

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogx(res["ratios"], res["thrust"], "o-", label="mean thrust")
    ax.axvline(1.0, color="grey", ls="--", label="added-mass estimate k_res")
    if np.isfinite(res["quadrature_ratio"]):
        ax.axvline(res["quadrature_ratio"], color="k", ls=":", label="measured resonance (pitch lag T/4)")
    ax.set_xlabel("k / k_res")
    ax.set_ylabel("mean thrust (rho U^2 c units)")
    ax2 = ax.twinx()
    ax2.semilogx(res["ratios"], res["pitch_amplitude"], "s:", color="C1", label="pitch amplitude")
    ax2.set_ylabel("pitch amplitude (rad)")
    ax.legend(loc="upper left")
    ax2.legend(loc="upper right")
    ax.set_title("heaved plate on a torsional spring")
    fig.tight_layout()
    path = out_dir / "thrust_vs_stiffness.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _register():
    from finray.cases import Case, register

    register(Case("flapping-plate", "heaved plate on a torsional spring: thrust resonance with hinge stiffness",
                  DEFAULTS, QUICK, _run, reporter=report, notes=NOTES))


_register()
