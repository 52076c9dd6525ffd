"""PNG plots of a run (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_reference_body"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_reference_body(out_dir: Path, table: dict, title: str, length_unit: str = "a",
                        time_unit: str = "T", period: float = 1.0, band=None,
                        band_label: str = "published range") -> list[Path]:
    """Rotation angle against time and the trajectory of the reference body and CoM.

    ``band = (lo, hi)`` shades a published range of the angle (e.g. paper Fig. 5).
    """
    plt = _plt()
    out_dir = Path(out_dir)
    t = np.asarray(table["t"]) / period
    paths = []
    if "angle" in table:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        if band is not None:
            ax.axhspan(band[0], band[1], color="0.85", label=band_label)
        ax.plot(t, table["angle"], color="C0", label="finray")
        if band is not None:
            ax.legend(fontsize=8, loc="lower right")
        ax.set_xlabel(f"t / {time_unit}")
        ax.set_ylabel("rotation angle of B0 (rad)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out_dir / "angle.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.plot(table["x"], table["y"], label="reference body origin", color="C0")
    ax.plot(table["com_x"], table["com_y"], "o", ms=3, label="system centre of mass", color="C3")
    ax.plot(table["x"][0], table["y"][0], "k^", label="start")
    ax.set_xlabel(f"x / {length_unit}")
    ax.set_ylabel(f"y / {length_unit}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("trajectory")
    fig.tight_layout()
    p = out_dir / "trajectory.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    return paths
