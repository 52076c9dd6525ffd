"""Vortex topology of a 3D snapshot: isosurfaces of the Q-criterion, in an oblique view and
seen along y and along z.

The vortex cores of a flow are where rotation beats strain, ``Q = (|W|^2 - |S|^2)/2 > 0``
(Hunt, Wray & Moin 1988; Jeong & Hussain 1995 discuss it against other criteria). A surface
``Q = Q0`` with ``Q0`` a small positive level wraps the tubes and rings a swimmer sheds: the
"vortex topology" of the reference paper's Figs. 18 and 24, which it draws with the vorticity
magnitude (0 to 15 in 16 levels in Fig. 18); here the vorticity magnitude colours the
surfaces. The surfaces are triangulated by marching cubes (Lorensen & Cline 1987;
scikit-image's implementation).

Inside a body turning as a rigid body ``Q = |omega|^2/4 > 0`` too, so cells with a solid
fraction above ``SOLID_CUT`` are left out of the vortex surfaces; the bodies are drawn as the
mask's 0.5 surface.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from finray.errors import FinrayError

__all__ = ["q_from_velocity", "isosurface", "q_level", "plot_vortex_topology", "plot_vortex_topology_cycle",
           "animate_vortex_topology", "SOLID_CUT"]

SOLID_CUT = 0.01
_MAX_TRIANGLES = 60_000  # per surface: above it, marching cubes takes every second cell
_MAX_CELLS = 16_000_000  # cells marched at once (a larger grid is marched on every second cell)


def q_from_velocity(velocity: np.ndarray, spacing: float) -> np.ndarray:
    """Q from cell-centred velocity ``(nx, ny, nz, 3)`` by second-order central differences
    (one-sided at the faces): for snapshots written before they carried ``q_criterion``."""
    v = np.asarray(velocity, float)
    G = np.stack([np.stack(np.gradient(v[..., a], spacing), axis=0) for a in range(3)], axis=0)
    S = 0.5 * (G + np.swapaxes(G, 0, 1))
    W = 0.5 * (G - np.swapaxes(G, 0, 1))
    return 0.5 * (np.sum(W ** 2, axis=(0, 1)) - np.sum(S ** 2, axis=(0, 1)))


def isosurface(field: np.ndarray, level: float, spacing: float, origin, step: int = 1):
    """The surface ``field = level`` of a cell-centred 3D field as ``(vertices, faces)``:
    vertices ``(n, 3)`` in world coordinates (cell centres at ``origin + (i + 1/2) h``),
    triangles ``(m, 3)`` of vertex indices. Empty arrays when the level is not crossed."""
    from skimage.measure import marching_cubes

    f = np.asarray(field, float)
    if f.ndim != 3 or min(f.shape) < 2 or not (np.nanmin(f) < level < np.nanmax(f)):
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    verts, faces, _, _ = marching_cubes(f, level=level, spacing=(spacing,) * 3, step_size=int(step),
                                        allow_degenerate=False)
    return verts + np.asarray(origin, float) + 0.5 * spacing, faces


def _check_fraction(fraction: float) -> None:
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"the Q level's fraction of the largest Q must be in (0, 1], got {fraction}")


def q_level(q: np.ndarray, solid: np.ndarray | None = None, fraction: float = 0.05) -> float:
    """A level that shows the shed vortices: ``fraction`` times the largest Q in the fluid, the
    cells with a solid fraction below ``SOLID_CUT`` (5% draws caudal-cupping's chain of loops at
    its default resolution; 1% fills its box with shreds). Raises when the fluid has no Q > 0."""
    _check_fraction(fraction)
    q = np.asarray(q, float)
    fluid = q if solid is None else q[np.asarray(solid) < SOLID_CUT]
    top = float(np.max(fluid)) if fluid.size else 0.0
    if not top > 0.0:
        raise FinrayError("the snapshot has no vortex core (Q > 0) in the fluid to draw")
    return fraction * top


def _surface(field, level, img):
    """Marching cubes on every ``step``-th cell: 1, or coarser on grids of more than
    ``_MAX_CELLS`` cells and for surfaces of more than ``_MAX_TRIANGLES`` triangles."""
    step = 1
    while np.prod(np.asarray(np.shape(field)) // step) > _MAX_CELLS:
        step *= 2
    verts, faces = isosurface(field, level, img.spacing, img.origin, step)
    while len(faces) > _MAX_TRIANGLES and step < 4:
        step *= 2
        verts, faces = isosurface(field, level, img.spacing, img.origin, step)
    return verts, faces


def _cell_values(values: np.ndarray, points: np.ndarray, img) -> np.ndarray:
    idx = np.floor((points - np.asarray(img.origin)) / img.spacing).astype(int)
    idx = np.clip(idx, 0, np.asarray(values.shape) - 1)
    return values[idx[:, 0], idx[:, 1], idx[:, 2]]


def _view_box(img, point_sets, margin: float = 0.1):
    """The domain, cropped to the drawn surfaces with a margin of ``margin`` times the domain."""
    lo = np.asarray(img.origin, float)
    hi = lo + img.spacing * np.asarray(img.shape)
    pts = [p for p in point_sets if len(p)]
    if not pts:
        return lo, hi
    pts = np.concatenate(pts)
    pad = margin * (hi - lo)
    return np.maximum(lo, pts.min(axis=0) - pad), np.minimum(hi, pts.max(axis=0) + pad)


def _round_up(x: float) -> float:
    """``x`` rounded up to two significant digits (a colour scale's end)."""
    if not x > 0.0:
        return 1.0
    e = 10.0 ** (np.floor(np.log10(x)) - 1.0)
    return float(np.ceil(x / e) * e)


def _shade(tris: np.ndarray, towards: np.ndarray) -> np.ndarray:
    """Lambert factor of each triangle lit from the viewer: 0.45 + 0.55 |n . towards|."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return 0.45 + 0.55 * np.abs(n @ towards)


def _projected(ax, layers, view_axis: int, lo, hi, length_unit: str):
    """Draw triangle ``layers`` [(triangles (m, 3, 3), RGBA (m, 4))] seen along ``view_axis``
    from its negative side (y) or from above (z), far triangles first (painter's order)."""
    from matplotlib.collections import PolyCollection

    a, b = [c for c in range(3) if c != view_axis]
    towards = np.eye(3)[view_axis]
    tris = np.concatenate([t for t, _ in layers]) if layers else np.zeros((0, 3, 3))
    if len(tris):
        rgba = np.concatenate([c for _, c in layers]).copy()
        rgba[:, :3] *= _shade(tris, towards)[:, None]
        depth = tris[:, :, view_axis].mean(axis=1)
        order = np.argsort(depth if view_axis == 2 else -depth)  # from above: low z first; along +y: far y first
        ax.add_collection(PolyCollection(tris[order][:, :, [a, b]], facecolors=rgba[order], edgecolors="none"))
    ax.set_xlim(lo[a], hi[a])
    ax.set_ylim(lo[b], hi[b])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[a]} / {length_unit}", fontsize=8)
    ax.set_ylabel(f"{'xyz'[b]} / {length_unit}", fontsize=8)
    ax.tick_params(labelsize=7)


class _Scene:
    """The triangles of one snapshot: vortex surfaces with their |vorticity|, and the bodies."""

    def __init__(self, img, q: np.ndarray, q0: float | None):
        solid = img.arrays.get("solid")
        none = (np.zeros((0, 3)), np.zeros((0, 3), int))
        verts, faces = _surface(q, q0, img) if q0 is not None else none
        self.vortex = verts[faces]
        wmag = np.linalg.norm(np.asarray(img.arrays["vorticity"], float), axis=-1)
        self.values = _cell_values(wmag, self.vortex.mean(axis=1), img) if len(faces) else np.zeros(0)
        bv, bf = _surface(np.asarray(solid, float), 0.5, img) if solid is not None else none
        self.bodies = bv[bf]
        self.points = [verts, bv]

    def layers(self, cmap, norm):
        rgba = cmap(norm(self.values)) if len(self.values) else np.zeros((0, 4))
        if len(rgba):
            rgba[:, 3] = 0.8
        grey = np.tile([0.55, 0.55, 0.55, 1.0], (len(self.bodies), 1))
        return [(self.bodies, grey), (self.vortex, rgba)]


def _fluid_q(img) -> np.ndarray:
    """The snapshot's Q (computed from its velocity if it has none), -1 in the bodies."""
    q = img.arrays.get("q_criterion")
    q = q_from_velocity(img.arrays["velocity"], img.spacing) if q is None else np.asarray(q, float)
    solid = img.arrays.get("solid")
    return q if solid is None else np.where(np.asarray(solid) < SOLID_CUT, q, -1.0)


def _level(qs, level, fraction) -> float | None:
    """The given level, or ``fraction`` of the largest Q over the fluid Q fields ``qs``
    (:func:`_fluid_q`: the bodies already at -1); None when none has a vortex core (a flow at
    rest: the bodies alone are drawn)."""
    if level is not None:
        return float(level)
    tops = []
    for q in qs:
        try:
            tops.append(q_level(q, None, fraction))
        except FinrayError:
            pass
    return max(tops) if tops else None


def _colour_scale(plt, scenes, vmax, n_levels):
    values = np.concatenate([sc.values for sc in scenes])
    if vmax is None:
        vmax = _round_up(float(np.percentile(values, 95.0))) if len(values) else 1.0
    return plt.get_cmap("viridis", n_levels), plt.Normalize(0.0, vmax)


#: the paper's two views: (the axis looked along, the panel's name)
_VIEWS = ((1, "seen along y (x-z plane)"), (2, "seen along z (x-y plane)"))


def _colour_bar(fig, plt, cmap, norm, height: float, time_unit: str) -> None:
    """The |vorticity| colour bar below the panels of a figure ``height`` inches tall."""
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=fig.add_axes([0.25, 0.55 / height, 0.5, 0.12 / height]),
                 orientation="horizontal", label=f"|vorticity| (1/{time_unit}) on the surfaces")


def _finish(fig, plt, path, cmap, norm, height: float, time_unit: str, title: str, top: float) -> Path:
    """The colour bar below the panels, the title, and the file."""
    _colour_bar(fig, plt, cmap, norm, height, time_unit)
    fig.suptitle(title, fontsize=10, y=top)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _title(title, q0, time_unit, t=None) -> str:
    what = "no vortex core (Q > 0) in the fluid" if q0 is None else f"surfaces Q = {q0:.3g} 1/{time_unit}^2"
    when = "" if t is None else f" at t = {t:.3g} {time_unit}"
    return f"{title or 'vortex topology'}\n{what}{when}"


def plot_vortex_topology(path: Path, img, level: float | None = None, fraction: float = 0.05,
                         vmax: float | None = None, n_levels: int = 16, title: str | None = None,
                         length_unit: str = "m", time_unit: str = "s") -> Path:
    """Isosurfaces ``Q = level`` of a 3D snapshot (default ``fraction`` of the fluid's largest
    Q, :func:`q_level`), coloured by the vorticity magnitude (0..``vmax`` in ``n_levels``
    levels, as the paper's Fig. 18: 0..15 in 16; by default ``vmax`` is the 95th percentile of
    the values on the surfaces, rounded up to two significant digits), with the bodies in
    grey: an oblique view, and orthographic views along y (the x-z plane) and along z (the x-y
    plane), the paper's two views. The views are cropped to the drawn surfaces."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from finray.io.plots import _plt

    if len(img.shape) != 3:
        raise ValueError("plot_vortex_topology needs a 3D snapshot")
    q = _fluid_q(img)
    q0 = _level([q], level, fraction)
    scene = _Scene(img, q, q0)
    plt = _plt()
    cmap, norm = _colour_scale(plt, [scene], vmax, n_levels)
    layers = scene.layers(cmap, norm)
    lo, hi = _view_box(img, scene.points)
    span = hi - lo
    heights = [1.3 * max(span[1], span[2]), span[2], span[1]]
    height = float(np.clip(1.5 + 5.0 * sum(heights) / max(span[0], 1e-300), 6.0, 12.0))
    fig = plt.figure(figsize=(7.5, height))
    gs = fig.add_gridspec(3, 1, height_ratios=heights, hspace=0.3, bottom=1.3 / height, top=1.0 - 0.75 / height)
    ax = fig.add_subplot(gs[0], projection="3d")
    for tris, rgba in layers:
        if len(tris):
            ax.add_collection3d(Poly3DCollection(tris, facecolors=rgba, edgecolor="none"))
    for a, (setter, label) in enumerate(zip((ax.set_xlim, ax.set_ylim, ax.set_zlim),
                                            (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel))):
        setter(lo[a], hi[a])
        label(f"{'xyz'[a]} / {length_unit}", fontsize=8)
    ax.set_box_aspect(tuple(span))
    ax.view_init(elev=25.0, azim=-60.0)
    ax.tick_params(labelsize=6)
    ax.set_title("oblique view", fontsize=9)
    for k, (view_axis, name) in enumerate(_VIEWS):
        ax2 = fig.add_subplot(gs[k + 1])
        _projected(ax2, layers, view_axis, lo, hi, length_unit)
        ax2.set_title(name, fontsize=9)
    return _finish(fig, plt, path, cmap, norm, height, time_unit, _title(title, q0, time_unit, img.time), 0.99)


def plot_vortex_topology_cycle(path: Path, images, period: float | None = None, level: float | None = None,
                               fraction: float = 0.05, vmax: float | None = None, n_levels: int = 16,
                               title: str | None = None, length_unit: str = "m", time_unit: str = "s") -> Path:
    """The vortex topology at several instants (the paper's Fig. 18: one motion cycle, from two
    views): one row per snapshot, its Q isosurfaces seen along y (x-z plane) and along z (x-y
    plane), one level (``fraction`` of the largest fluid Q over all the instants), one colour
    scale and one view box for all, each row labelled with its time (and ``t/T`` with a
    ``period``)."""
    from finray.io.plots import _plt

    images = list(images)
    if not images:
        raise ValueError("plot_vortex_topology_cycle needs at least one snapshot")
    if any(len(img.shape) != 3 for img in images):
        raise ValueError("plot_vortex_topology_cycle needs 3D snapshots")
    qs = [_fluid_q(img) for img in images]
    q0 = _level(qs, level, fraction)
    scenes = [_Scene(img, q, q0) for img, q in zip(images, qs)]
    del qs  # the Q fields (a full grid each) are not needed while drawing
    plt = _plt()
    cmap, norm = _colour_scale(plt, scenes, vmax, n_levels)
    boxes = [_view_box(img, sc.points) for img, sc in zip(images, scenes)]
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    span = hi - lo
    n = len(images)
    row = 3.6 * max(span[1], span[2]) / max(span[0], 1e-300)
    height = float(np.clip(1.8 + n * (row + 0.6), 4.0, 16.0))
    fig, axs = plt.subplots(n, 2, figsize=(9.0, height), squeeze=False)
    for k, (img, sc) in enumerate(zip(images, scenes)):
        layers = sc.layers(cmap, norm)
        when = "" if img.time is None else f"t = {img.time:.3g} {time_unit}"
        if period and img.time is not None:
            when += f" (t/T = {img.time / period:.3g})"
        for j, (view_axis, name) in enumerate(_VIEWS):
            _projected(axs[k, j], layers, view_axis, lo, hi, length_unit)
            axs[k, j].set_title(f"{when}: {name}" if when else name, fontsize=8)
    fig.subplots_adjust(bottom=1.3 / height, top=1.0 - 0.75 / height, hspace=0.45, wspace=0.25)
    return _finish(fig, plt, path, cmap, norm, height, time_unit, _title(title, q0, time_unit), 0.995)


def _drawn_cells(img, q: np.ndarray, level: float):
    """``(first, last)`` cell bounds of the cells with ``q > level`` (when ``level > 0``) or a
    solid fraction of 1/2 or more; None where there are none."""
    solid = img.arrays.get("solid")
    drawn = q > level if level > 0.0 else np.zeros(q.shape, bool)
    if solid is not None:
        drawn |= np.asarray(solid) >= 0.5
    if not drawn.any():
        return None
    idx = [np.nonzero(drawn.any(axis=tuple(b for b in range(3) if b != a)))[0] for a in range(3)]
    return np.array([i[0] for i in idx]), np.array([i[-1] + 1 for i in idx])


def animate_vortex_topology(path: Path, images, fps: int = 8, period: float | None = None,
                            level: float | None = None, fraction: float = 0.05, vmax: float | None = None,
                            n_levels: int = 16, title: str | None = None, length_unit: str = "m",
                            time_unit: str = "s", progress=None) -> tuple[Path, float | None]:
    """A GIF of the vortex topology, one frame per snapshot (``images``: ImageData, or
    callables that read one, so that only one snapshot is in memory at a time): the Q
    isosurfaces seen along y (x-z plane) and along z (x-y plane), as in
    :func:`plot_vortex_topology_cycle`, with one level for all frames (``fraction`` of the
    largest fluid Q over all of them, unless ``level`` is given) and one colour scale (by
    default that of the frame with the largest Q). All frames show one box, cropped to the
    cores and bodies of all of them, placed in each frame's own domain (which moves with a
    frame that follows a swimmer). The snapshots are read twice: once for the level, once to draw.
    ``progress(stage, k, n)``, if given, is called after each snapshot of each pass (``stage``
    "reading" or "drawing"). Returns the file and the level (None for a flow without vortex
    cores)."""
    from matplotlib.animation import PillowWriter

    from finray.io.plots import _plt

    items = list(images)
    if not items:
        raise ValueError("animate_vortex_topology needs at least one snapshot")
    _check_fraction(fraction)

    def load(item):
        img = item() if callable(item) else item
        if len(img.shape) != 3:
            raise ValueError("animate_vortex_topology needs 3D snapshots")
        return img

    tops, boxes = [], []
    for k, item in enumerate(items):  # pass 1: each frame's largest fluid Q, and where its cores and bodies are
        img = load(item)
        if k == 0:
            shape = np.asarray(img.shape)
        q = _fluid_q(img)
        tops.append(float(np.max(q)))
        boxes.append(_drawn_cells(img, q, level if level is not None else fraction * tops[-1]))
        if progress is not None:
            progress("reading", k + 1, len(items))
    strongest = int(np.argmax(tops))
    if level is not None:
        q0 = float(level)
    else:
        q0 = fraction * tops[strongest] if tops[strongest] > 0.0 else None
    found = [b for b in boxes if b is not None]
    # one box for all frames, in cells from each frame's corner (a followed swimmer keeps its place)
    first = np.min([b[0] for b in found], axis=0) if found else np.zeros(3)
    last = np.max([b[1] for b in found], axis=0) if found else shape
    pad = np.ceil(0.1 * shape)
    first, last = np.maximum(first - pad, 0), np.minimum(last + pad, shape)
    plt = _plt()
    img = load(items[strongest])
    cmap, norm = _colour_scale(plt, [_Scene(img, _fluid_q(img), q0)], vmax, n_levels)
    span = last - first
    rows = [span[2], span[1]]
    height = float(np.clip(2.2 + 7.0 * sum(rows) / span[0], 4.0, 10.0))
    fig, axs = plt.subplots(2, 1, figsize=(7.5, height), gridspec_kw={"height_ratios": rows})
    fig.subplots_adjust(bottom=1.3 / height, top=1.0 - 0.75 / height, hspace=0.35)
    _colour_bar(fig, plt, cmap, norm, height, time_unit)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(tmp), dpi=80):
        for k, item in enumerate(items):
            img = load(item)
            layers = _Scene(img, _fluid_q(img), q0).layers(cmap, norm)
            lo = np.asarray(img.origin, float) + img.spacing * first
            hi = np.asarray(img.origin, float) + img.spacing * last
            when = img.time
            for ax, (view_axis, name) in zip(axs, _VIEWS):
                ax.clear()
                _projected(ax, layers, view_axis, lo, hi, length_unit)
                ax.set_title(name, fontsize=9)
            head = _title(title, q0, time_unit, when)
            if period and when is not None:
                head += f" (t/T = {when / period:.3g})"
            fig.suptitle(head, fontsize=10, y=0.99)
            writer.grab_frame()
            if progress is not None:
                progress("drawing", k + 1, len(items))
    plt.close(fig)
    tmp.replace(path)
    return path, q0
