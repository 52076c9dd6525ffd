"""PNG plots of the fluid solver's validation runs (``finray run cylinder-re100`` and the others):
force histories with the published ranges, cavity centreline profiles against Ghia, Ghia & Shin
(1982), and error-against-grid convergence plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from finray.io.plots import _plt, limit_to_settled, save_figure

__all__ = ["plot_force_history", "plot_cavity_profiles", "plot_convergence"]


def plot_force_history(path: Path, table: dict, title: str, bands: dict | None = None,
                       window_from: float | None = None) -> Path:
    """Drag (surface stress and momentum exchange) and, where the table has it, lift against time.

    ``bands``: ``{"cd": (lo, hi), "cl": (lo, hi)}`` published ranges, shaded (the lift's as a
    band of amplitudes about the run's mean lift); ``window_from``: the start of the averaging
    window, marked."""
    plt = _plt()
    bands = bands or {}
    t = np.asarray(table["t"])
    lift = "cl" in table
    fig, axes = plt.subplots(2 if lift else 1, 1, figsize=(7.5, 5.6 if lift else 3.2), sharex=True, squeeze=False)
    ax = axes[0, 0]
    if "cd" in bands:
        ax.axhspan(*bands["cd"], color="0.85", label="published range")
    ax.plot(t, table["cd"], color="C0", lw=1.0, label="surface stress")
    if "cd_momentum_exchange" in table:
        ax.plot(t, table["cd_momentum_exchange"], color="C1", lw=0.8, alpha=0.8, label="momentum exchange")
    t_from = window_from if window_from is not None else t[0] + 0.2 * (t[-1] - t[0])
    drag = [table["cd"]] + ([table["cd_momentum_exchange"]] if "cd_momentum_exchange" in table else [])
    limit_to_settled(ax, t, drag, t_from)
    if "cd" in bands:
        lo, hi = ax.get_ylim()
        ax.set_ylim(min(lo, bands["cd"][0] - 0.05), max(hi, bands["cd"][1] + 0.05))
    ax.set_ylabel("drag coefficient")
    ax.set_title(title)
    if lift:
        ax2 = axes[1, 0]
        cl = np.asarray(table["cl"])
        later = t >= t_from
        mean = float(np.mean(cl[later])) if np.any(later) else 0.0
        if "cl" in bands:
            lo, hi = bands["cl"]
            ax2.axhspan(mean + lo, mean + hi, color="0.85", label="published amplitude")
            ax2.axhspan(mean - hi, mean - lo, color="0.85")
        ax2.plot(t, cl, color="C0", lw=1.0, label="surface stress")
        limit_to_settled(ax2, t, [cl], t_from)
        if "cl" in bands:
            lo, hi = ax2.get_ylim()
            ax2.set_ylim(min(lo, mean - 1.15 * bands["cl"][1]), max(hi, mean + 1.15 * bands["cl"][1]))
        ax2.set_ylabel("lift coefficient")
        axes_list = [ax, ax2]
    else:
        axes_list = [ax]
    for a in axes_list:
        if window_from is not None:
            a.axvline(window_from, color="0.5", lw=0.8, ls="--")
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    axes_list[-1].set_xlabel("t U / D")
    return save_figure(fig, path)


def plot_cavity_profiles(path: Path, table: dict, title: str) -> Path:
    """u on the vertical centreline and v on the horizontal one, against Ghia et al.'s points."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4.2))
    a.plot(table["u"], table["y"], color="C0", label="finray")
    a.plot(table["ghia_u"], table["ghia_y"], "ko", ms=4, mfc="none", label="Ghia, Ghia & Shin 1982")
    a.set_xlabel("u on x = 1/2")
    a.set_ylabel("y")
    b.plot(table["x"], table["v"], color="C0", label="finray")
    b.plot(table["ghia_x"], table["ghia_v"], "ko", ms=4, mfc="none", label="Ghia, Ghia & Shin 1982")
    b.set_xlabel("x")
    b.set_ylabel("v on y = 1/2")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_convergence(path: Path, series: list[tuple[str, np.ndarray, np.ndarray, str]], title: str,
                     order: float = 2.0) -> Path:
    """Log-log error against step (grid spacing or time step), one line per ``(label, step, error,
    xlabel)``, each with a reference slope of ``order`` through its first point."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(series), figsize=(4.6 * len(series), 4), squeeze=False)
    for ax, (label, step, err, xlabel) in zip(axes[0], series):
        step, err = np.asarray(step, float), np.asarray(err, float)
        ax.loglog(step, err, "o-", color="C0", label=label)
        ax.loglog(step, err[0] * (step / step[0]) ** order, "--", color="0.5", label=f"order {order:g}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("max velocity error")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)
