"""Figures a DOE user opens: effects Pareto chart, predicted vs observed, 2-factor contours.

Written as PNG files with matplotlib's Agg backend (no display needed).
"""
from __future__ import annotations

from itertools import combinations
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def effects_pareto(effects: pd.DataFrame, path: Path, title: str,
                   critical: float | None = None) -> Path:
    """Bar chart of |effect| (response units), largest first; ``critical`` draws the
    smallest significant |effect| as a line."""
    e = effects["effect"].abs().sort_values()
    fig, ax = plt.subplots(figsize=(6, 0.4 * len(e) + 1.5))
    colors = ["tab:orange" if v > 0 else "tab:blue" for v in effects.loc[e.index, "effect"]]
    ax.barh(e.index.astype(str), e.to_numpy(), color=colors)
    if critical is not None and np.isfinite(critical):
        ax.axvline(critical, color="k", ls="--", lw=1, label=f"p = 0.05 ({critical:.3g})")
        ax.legend(loc="lower right")
    ax.set_xlabel("|effect| (orange: positive, blue: negative)")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def predicted_vs_observed(observed, predicted, path: Path, title: str) -> Path:
    """Scatter of predicted against observed responses with the 1:1 line."""
    observed, predicted = np.asarray(observed, float), np.asarray(predicted, float)
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.scatter(observed, predicted)
    lo = min(observed.min(), predicted.min())
    hi = max(observed.max(), predicted.max())
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set_xlabel("observed")
    ax.set_ylabel("predicted")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def contour_slices(predict, center, half_range, names: list[str], prefix: Path,
                   title: str, n: int = 41, points=None, chosen=None,
                   target: float | None = None) -> list[Path]:
    """One contour plot per factor pair, the other factors held at their centres (or at the
    ``chosen`` point); ``predict`` maps an (m, k) array of actual-unit factors to responses.

    The plotted box covers the coded -1..+1 box and every design point given (``points``:
    (m, k) actual units, drawn as dots; a rotatable CCD's axial points lie beyond +/-1).
    ``chosen`` (k,) is drawn as a star; ``target`` as a red contour line of that value.
    """
    center, half = np.asarray(center, float), np.asarray(half_range, float)
    pts = None if points is None else np.atleast_2d(np.asarray(points, float))
    reach = np.ones(len(names))
    if pts is not None and len(pts):
        reach = np.maximum(reach, np.abs((pts - center) / half).max(axis=0))
    reach = reach * 1.05          # the outermost design points inside the frame
    base = center if chosen is None else np.asarray(chosen, float)
    paths = []
    for i, j in combinations(range(len(names)), 2):
        gi = center[i] + half[i] * reach[i] * np.linspace(-1, 1, n)
        gj = center[j] + half[j] * reach[j] * np.linspace(-1, 1, n)
        xi, xj = np.meshgrid(gi, gj)
        x = np.tile(base, (xi.size, 1))
        x[:, i], x[:, j] = xi.ravel(), xj.ravel()
        z = np.asarray(predict(x)).reshape(xi.shape)
        fig, ax = plt.subplots(figsize=(6.0, 4.8))
        cs = ax.contourf(xi, xj, z, levels=15, cmap="viridis")
        ax.contour(xi, xj, z, levels=15, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=ax, label=f"predicted {title}")
        if target is not None and z.min() <= target <= z.max():
            ax.contour(xi, xj, z, levels=[target], colors="red", linewidths=1.5)
            ax.plot([], [], "r-", label=f"target {target:g}")
        if pts is not None and len(pts):
            ax.scatter(pts[:, i], pts[:, j], s=22, c="white", edgecolors="k", zorder=3,
                       label="design runs")
        if chosen is not None:
            ax.scatter([base[i]], [base[j]], marker="*", s=220, c="red", edgecolors="k",
                       zorder=4, label="chosen point")
        if pts is not None or chosen is not None or target is not None:
            ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        others = [f"{names[m]} = {base[m]:.4g}" for m in range(len(names)) if m not in (i, j)]
        ax.set_title(f"{title} over {names[i]} and {names[j]}"
                     + (f" ({', '.join(others)})" if others else ""), fontsize=10)
        fig.tight_layout()
        path = Path(f"{prefix}_{names[i]}_{names[j]}.png")
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
