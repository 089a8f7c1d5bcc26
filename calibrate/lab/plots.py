"""The plots a user opens to check the reductions: volume histogram, fitted ellipses.

(The pile photos' angle fits are drawn by :func:`dem.labtests.measure.save_angle_figure`.)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import stats

from calibrate.lab.contours import Ellipse
from calibrate.lab.seed import AxesResult


def _figure(w=6.0, h=4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h))
    FigureCanvasAgg(fig)
    return fig


def _volume_histogram(axes: AxesResult, path):
    fig = _figure()
    ax = fig.add_subplot(111)
    V = axes.volumes
    ax.hist(V, bins="auto", density=True, color="0.75", edgecolor="0.3", label=f"{V.size} seeds")
    x = np.linspace(V.min() - axes.volume.sd, V.max() + axes.volume.sd, 300)
    ax.plot(x, stats.norm.pdf(x, axes.volume.mean, axes.volume.sd), color="tab:red",
            label=f"normal {axes.volume.mean:.2f} +/- {axes.volume.sd:.2f} mm$^3$")
    ax.axvline(axes.volume_of_mean_axes, color="tab:blue", ls="--", label="volume of the mean axes")
    ax.set_xlabel("seed volume (mm$^3$)")
    ax.set_ylabel("density")
    ax.set_title(f"Shapiro-Wilk W = {axes.shapiro_w:.4f}, p = {axes.shapiro_p:.3f}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    return Path(path)


def _ellipse_plot(x, y, ell: Ellipse, path):
    fig = _figure(5.0, 4.0)
    ax = fig.add_subplot(111)
    ax.plot(x, y, ".", ms=1.5, color="0.4", label="contour")
    ex, ey = ell.points()
    ax.plot(ex, ey, color="tab:red", lw=1.2, label=f"ellipse a {ell.a:.3f}, b {ell.b:.3f} mm")
    ax.set_aspect("equal")
    ax.set_xlabel("mm")
    ax.set_ylabel("mm")
    ax.set_title(f"radius at the minor vertex a$^2$/b = {ell.r_minor_vertex:.3f} mm", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    return Path(path)
