"""PNG plots of a run (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_reference_body", "plot_reference_kinematics", "plot_vorticity", "plot_vorticity_instants",
           "animate_vorticity", "limit_to_settled", "plot_sweep"]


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
    ax.plot(table["com_x"], table["com_y"], lw=1.5, label="system centre of mass", color="C3")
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


def plot_reference_kinematics(path: Path, table: dict, title: str, period: float = 1.0, time_unit: str = "T",
                              length_unit: str = "a", velocity_unit: str = "theta_dot_max a", band=None,
                              band_label: str = "published range") -> Path:
    """The reference body's rotation angle, angular velocity, velocities U, V and position X, Y
    against time, one panel each (the six panels of paper Fig. 5), from the ``angle``, ``omega``,
    ``u``, ``v``, ``x``, ``y`` columns; ``band = (lo, hi)`` shades a published range of the angle."""
    plt = _plt()
    t = np.asarray(table["t"]) / period
    panels = [("angle", "alpha (rad)"), ("omega", "d alpha / dt (rad per unit time)"),
              ("u", f"U ({velocity_unit})"), ("v", f"V ({velocity_unit})"),
              ("x", f"X ({length_unit})"), ("y", f"Y ({length_unit})")]
    fig, axs = plt.subplots(3, 2, figsize=(10, 7.5), sharex=True)
    for ax, (col, label) in zip(axs.flat, panels):
        if col not in table:
            ax.set_axis_off()
            continue
        if col == "angle" and band is not None:
            ax.axhspan(band[0], band[1], color="0.85", label=band_label)
            ax.legend(fontsize=8, loc="lower right")
        ax.plot(t, table[col], color="C0", lw=1.0)
        if col in ("u", "v"):
            ax.axhline(float(np.mean(table[col])), color="C3", ls="--", lw=0.8, label="mean over the run")
            ax.legend(fontsize=8, loc="lower right")
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel(f"t / {time_unit}")
    fig.suptitle(title)
    return save_figure(fig, path)


def _vorticity_slice(img):
    """The z vorticity of a snapshot (the middle z layer in 3D) and its solid mask."""
    w = np.asarray(img.arrays["vorticity"])
    solid = img.arrays.get("solid")
    if len(img.shape) == 3:
        k = img.shape[2] // 2
        w = w[:, :, k, 2]
        solid = None if solid is None else solid[:, :, k]
    return w, solid


def _draw_vorticity(ax, img, levels, cmap, box=None):
    """Filled vorticity contours on ``ax`` (inside ``box = (x0, x1, y0, y1)`` if given);
    returns the contour set (for a colour bar)."""
    w, solid = _vorticity_slice(img)
    x, y = img.coords(0), img.coords(1)
    if box is not None:
        i = (x >= box[0]) & (x <= box[1])
        j = (y >= box[2]) & (y <= box[3])
        x, y, w = x[i], y[j], w[np.ix_(i, j)]
        solid = None if solid is None else np.asarray(solid)[np.ix_(i, j)]
    # the two levels next to zero are left white, so round-off-sized vorticity far from the
    # bodies shows as background, not as a pattern of the lightest shades
    w = np.ma.masked_where(np.abs(w) < levels[1] - levels[0], np.clip(w, levels[0], levels[-1]))
    cf = ax.contourf(x, y, w.T, levels=levels, cmap=cmap, extend="neither")
    if solid is not None and np.max(solid) >= 0.5:
        ax.contour(x, y, np.asarray(solid).T, levels=[0.5], colors="k", linewidths=0.8)
    ax.set_aspect("equal")
    return cf


def _solid_extent(images):
    """The bounding box ``(x0, x1, y0, y1)`` of the solid (mask >= 1/2) over all ``images``;
    None without a solid."""
    lo, hi = [np.inf, np.inf], [-np.inf, -np.inf]
    for img in images:
        _, solid = _vorticity_slice(img)
        if solid is None or np.max(solid) < 0.5:
            continue
        ii, jj = np.nonzero(np.asarray(solid) >= 0.5)
        x, y = img.coords(0), img.coords(1)
        lo = [min(lo[0], x[ii].min()), min(lo[1], y[jj].min())]
        hi = [max(hi[0], x[ii].max()), max(hi[1], y[jj].max())]
    return None if not np.isfinite(lo[0]) else (lo[0], hi[0], lo[1], hi[1])


def _widen(box, pad, img):
    """``box`` widened by ``pad`` on each side (a number, or one per axis) and clipped to the
    cell centres of ``img``'s domain."""
    px, py = (float(pad), float(pad)) if np.ndim(pad) == 0 else (float(pad[0]), float(pad[1]))
    ends = [(img.coords(a)[0], img.coords(a)[-1]) for a in (0, 1)]
    return (max(box[0] - px, ends[0][0]), min(box[1] + px, ends[0][1]),
            max(box[2] - py, ends[1][0]), min(box[3] + py, ends[1][1]))


def plot_vorticity(path: Path, img, title: str | None = None, vmax: float = 5.0, n_levels: int = 40,
                   length_unit: str = "a", cmap: str = "RdBu_r", unit: str | None = None) -> Path:
    """Filled contours of the vorticity of a field snapshot (:class:`finray.io.vtk.ImageData`),
    clipped to ``+-vmax`` in ``n_levels`` levels (paper Fig. 6: -5..5, 40 levels), with the
    outline of the solid (mask 0.5); ``unit`` labels the colour bar (e.g. ``"1/s"``)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    cf = _draw_vorticity(ax, img, np.linspace(-vmax, vmax, n_levels + 1), cmap)
    fig.colorbar(cf, ax=ax, shrink=0.8, ticks=np.linspace(-vmax, vmax, 5),
                 label="vorticity" + (f" ({unit})" if unit else ""))
    t = "" if img.time is None else f" at t = {img.time:.2f}"
    ax.set_title(title or f"vorticity{t}")
    ax.set_xlabel(f"x / {length_unit}")
    ax.set_ylabel(f"y / {length_unit}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_vorticity_instants(path: Path, images, title: str, vmax: float = 5.0, n_levels: int = 40,
                            length_unit: str = "a", period: float | None = None, pad: float | None = None,
                            cmap: str = "RdBu_r") -> Path:
    """The vorticity of several snapshots, one panel each, with the same ``n_levels`` levels
    in ``+-vmax`` and one colour bar (paper Fig. 6: five instants, -5..5 in 40 levels).

    The panels show the region the solid covers over all the snapshots, widened by ``pad`` (a
    number or one per axis; default: the larger side of that region along x, so that the recent
    wake shows, and half of it along y); ``period`` labels the times in periods."""
    images = list(images)
    if not images:
        raise ValueError("plot_vorticity_instants needs at least one snapshot")
    plt = _plt()
    box = _solid_extent(images)
    if box is not None:
        size = max(box[1] - box[0], box[3] - box[2])
        box = _widen(box, (size, 0.5 * size) if pad is None else pad, images[0])
    levels = np.linspace(-vmax, vmax, n_levels + 1)
    n = len(images)
    cols = 1 if n <= 3 else 2
    rows = -(-n // cols)
    aspect = 1.0 if box is None else (box[3] - box[2]) / max(box[1] - box[0], 1e-300)
    aspect = float(np.clip(aspect, 0.2, 2.0))
    fig, axs = plt.subplots(rows, cols, figsize=(5.5 * cols + 1.0, min(1.0 + rows * (4.5 * aspect + 0.6), 16.0)),
                            squeeze=False)
    cf = None
    for k, ax in enumerate(axs.flat):
        if k >= n:
            ax.set_axis_off()
            continue
        img = images[k]
        cf = _draw_vorticity(ax, img, levels, cmap, box)
        if img.time is not None:
            when = f"t = {img.time:.3g}" + ("" if not period else f" ({img.time / period:.2f} T)")
            ax.set_title(when, fontsize=9)
        ax.set_xlabel(f"x / {length_unit}")
        ax.set_ylabel(f"y / {length_unit}")
    fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.0, 0.86, 1.0))
    cax = fig.add_axes((0.88, 0.2, 0.025, 0.6))
    fig.colorbar(cf, cax=cax, ticks=np.linspace(-vmax, vmax, 5), label="vorticity")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def animate_vorticity(path: Path, images, fps: int = 8, vmax: float = 5.0, n_levels: int = 40,
                      length_unit: str = "a", cmap: str = "RdBu_r", progress=None) -> Path:
    """A GIF of the vorticity of the snapshots ``images`` (callables or ImageData), one frame each;
    ``progress("drawing", k, n)``, if given, after each frame."""
    from matplotlib.animation import PillowWriter

    plt = _plt()
    levels = np.linspace(-vmax, vmax, n_levels + 1)
    fig, ax = plt.subplots(figsize=(7, 5))
    writer = PillowWriter(fps=fps)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    images = list(images)
    with writer.saving(fig, str(tmp), dpi=80):
        for k, item in enumerate(images):
            img = item() if callable(item) else item
            ax.clear()
            _draw_vorticity(ax, img, levels, cmap)
            ax.set_title("vorticity" + ("" if img.time is None else f", t = {img.time:.2f}"))
            ax.set_xlabel(f"x / {length_unit}")
            ax.set_ylabel(f"y / {length_unit}")
            writer.grab_frame()
            if progress is not None:
                progress("drawing", k + 1, len(images))
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_vortex_planes(path: Path, img, title: str | None = None, vmax: float = 15.0, n_levels: int = 16,
                       length_unit: str = "m", centre=None) -> Path:
    """Vorticity magnitude of a 3D snapshot in two planes through ``centre`` (default the
    domain centre): the x-z plane (side view) and the x-y plane (top view), 0..``vmax`` in
    ``n_levels`` levels (paper Figs. 18 and 24: 0..15 in 16 levels), with the solid outline."""
    if len(img.shape) != 3:
        raise ValueError("plot_vortex_planes needs a 3D snapshot")
    w = np.linalg.norm(np.asarray(img.arrays["vorticity"]), axis=-1)
    solid = img.arrays.get("solid")
    c = [img.origin[a] + 0.5 * img.spacing * img.shape[a] for a in range(3)] if centre is None else centre
    j = int(np.clip(np.floor((c[1] - img.origin[1]) / img.spacing), 0, img.shape[1] - 1))
    k = int(np.clip(np.floor((c[2] - img.origin[2]) / img.spacing), 0, img.shape[2] - 1))
    plt = _plt()
    fig, axs = plt.subplots(2, 1, figsize=(8, 7))
    levels = np.linspace(0.0, vmax, n_levels + 1)
    x = img.coords(0)
    for ax, (field, mask, yc, ylabel, name) in zip(axs, (
            (w[:, j, :], None if solid is None else solid[:, j, :], img.coords(2), "z", f"x-z plane, y = {img.coords(1)[j]:.3g}"),
            (w[:, :, k], None if solid is None else solid[:, :, k], img.coords(1), "y", f"x-y plane, z = {img.coords(2)[k]:.3g}"))):
        cf = ax.contourf(x, yc, np.clip(field.T, 0.0, vmax), levels=levels, cmap="viridis")
        if mask is not None and np.max(mask) >= 0.5:
            ax.contour(x, yc, np.asarray(mask).T, levels=[0.5], colors="w", linewidths=0.8)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(f"x / {length_unit}")
        ax.set_ylabel(f"{ylabel} / {length_unit}")
        fig.colorbar(cf, ax=ax, shrink=0.8, label="|vorticity| (1/s)")
    t = "" if img.time is None else f" at t = {img.time:.3g}"
    fig.suptitle(title or f"vorticity magnitude{t}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def limit_to_settled(ax, t, curves, t_from: float, margin: float = 0.1) -> bool:
    """Fit the y axis to the ``curves`` (arrays over ``t``) from ``t_from`` on, so that a start-up
    peak (an impulsive start's force, many times the periodic one) does not flatten the rest.
    When the earlier values go beyond the axis, says so on the plot; returns whether it did."""
    t = np.asarray(t)
    later = t >= t_from
    if not np.any(later):
        return False
    vals = np.concatenate([np.asarray(c)[later] for c in curves])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return False
    lo, hi = float(vals.min()), float(vals.max())
    pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1e-12) * margin
    lo, hi = lo - pad, hi + pad
    early = np.concatenate([np.asarray(c)[~later] for c in curves])
    early = early[np.isfinite(early)]
    clipped = bool(early.size and (early.min() < lo or early.max() > hi))
    ax.set_ylim(lo, hi)
    if clipped:
        ax.text(0.01, 0.98, "start-up peaks beyond the axis", transform=ax.transAxes, fontsize=7,
                va="top", color="0.4")
    return clipped


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Lay out, write and close a figure; returns its path."""
    plt = _plt()
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def plot_sweep(path: Path, key: str, values, panels: list[dict], title: str) -> Path:
    """One panel per headline quantity against the swept parameter ``key``.

    ``panels``: ``{"name", "y"}`` (one value per entry of ``values``, None where a run has none)
    and optionally ``"range": (lo, hi)`` (a published range, shaded; ``lo == hi`` a single value,
    drawn as a line; ``hi = None`` a bound). Numeric ``values`` are the x axis; others are
    placed in order and labelled."""
    plt = _plt()
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    x = np.asarray(values, float) if numeric else np.arange(len(values), dtype=float)
    n = len(panels)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        y = np.asarray([np.nan if v is None else v for v in panel["y"]], float)
        ax.plot(x, y, "o-", color="C0")
        pad = 0.05 * (x.max() - x.min()) if x.max() > x.min() else 0.5
        ax.set_xlim(x.min() - pad, x.max() + pad)
        if not np.any(np.isfinite(y)):
            ax.text(0.5, 0.5, "not computed in these runs", transform=ax.transAxes, ha="center", color="0.4")
        rng = panel.get("range")
        if rng is not None:
            lo, hi = rng
            if hi is not None and lo == hi:
                ax.axhline(lo, color="C2", lw=1.2, label=f"published {lo:.4g}")
            elif hi is not None and lo > 0:
                ax.axhspan(lo, hi, color="C2", alpha=0.2, label=f"published {lo:g}-{hi:g}")
            if ax.get_legend_handles_labels()[0]:  # a bound (hi None, or lo 0) is not drawn
                ax.legend(fontsize=7)
        ax.set_title(panel["name"], fontsize=10)
        ax.set_xlabel(key)
        if not numeric:
            ax.set_xticks(x, [str(v) for v in values])
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return save_figure(fig, path)
