"""Vorticity figures: the panels of several instants show the region the solid covers, and a
figure needs at least one snapshot."""

from __future__ import annotations

import numpy as np
import pytest

from finray.io import plots
from finray.io.vtk import ImageData


def _snapshot(xc: float, t: float) -> ImageData:
    # a 20 x 10 domain at h = 0.1: a disk of radius 0.5 at (xc, 5) with a vortex around it
    n = (200, 100)
    x = 0.1 * (np.arange(n[0]) + 0.5)
    y = 0.1 * (np.arange(n[1]) + 0.5)
    X, Y = np.meshgrid(x, y, indexing="ij")
    r2 = (X - xc) ** 2 + (Y - 5.0) ** 2
    solid = (r2 < 0.25).astype(np.float32)
    w = 4.0 * np.exp(-r2).astype(np.float32)
    return ImageData((0.0, 0.0), 0.1, n, {"vorticity": w, "solid": solid}, time=t)


def test_the_panels_cover_the_solid_over_all_instants_widened_by_the_pad(tmp_path):
    imgs = [_snapshot(4.0, 1.0), _snapshot(6.0, 2.0)]
    box = plots._solid_extent(imgs)
    # the disk's cells over both instants: x from 3.55 to 6.45, y from 4.55 to 5.45
    assert box == pytest.approx((3.55, 6.45, 4.55, 5.45), abs=1e-9)
    wide = plots._widen(box, 5.0, imgs[0])  # clipped to the domain's cell centres
    assert wide == pytest.approx((0.05, 11.45, 0.05, 9.95), abs=1e-9)
    assert plots._widen(box, (1.0, 0.5), imgs[0]) == pytest.approx((2.55, 7.45, 4.05, 5.95), abs=1e-9)
    assert plots._solid_extent([ImageData((0.0, 0.0), 0.1, (4, 4), {"vorticity": np.zeros((4, 4))})]) is None
    path = plots.plot_vorticity_instants(tmp_path / "w.png", imgs, "two instants", period=2.0)
    assert path.stat().st_size > 1000


def test_a_figure_of_instants_needs_a_snapshot(tmp_path):
    with pytest.raises(ValueError, match="at least one snapshot"):
        plots.plot_vorticity_instants(tmp_path / "w.png", [], "none")


def test_a_start_up_peak_is_left_beyond_the_axis_and_said_so():
    # a force of amplitude 1 about 0.5 after an impulsive start of 30 at t = 0: the axis fits the
    # settled signal (0.5 +- 1, 10% margin), not the peak, and the plot says a peak lies beyond
    plt = plots._plt()
    t = np.linspace(0.0, 5.0, 501)
    f = 0.5 + np.sin(2 * np.pi * t)
    f[0] = 30.0
    fig, ax = plt.subplots()
    assert plots.limit_to_settled(ax, t, [f], 0.5)
    lo, hi = ax.get_ylim()
    assert lo == pytest.approx(-0.5 - 0.2, abs=1e-3) and hi == pytest.approx(1.5 + 0.2, abs=1e-3)
    assert any("beyond the axis" in x.get_text() for x in ax.texts)
    fig2, ax2 = plt.subplots()
    assert not plots.limit_to_settled(ax2, t[1:], [f[1:]], 0.5)  # nothing beyond: no note
    assert not ax2.texts
    plt.close(fig)
    plt.close(fig2)
