"""The seed itself: size and shape from its measured axes, its density.

Axes to volumes (by :func:`dem.shapes.seed_volume`) and their distribution; water
displacement to particle density, and the density of a multi-sphere model that keeps the
seed's mass.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from calibrate.errors import UserError
from calibrate.lab.estimates import Estimate, summarize
from calibrate.lab.reading import Table
from dem.shapes import seed_volume


@dataclass
class AxesResult:
    length: Estimate
    width: Estimate
    thickness: Estimate
    volumes: np.ndarray = field(repr=False)
    volume: Estimate = None
    volume_of_mean_axes: float = float("nan")
    shapiro_w: float = float("nan")
    shapiro_p: float = float("nan")
    equivalent_diameter: Estimate = None
    geometric_mean_diameter: Estimate = None
    sphericity: Estimate = None
    aspect_w_l: Estimate = None
    aspect_t_l: Estimate = None
    notes: list = field(default_factory=list)


def reduce_axes(table: Table):
    """Axes (mm) -> means and sd, volumes by :func:`dem.shapes.seed_volume`, normal fit.

    Checks every row: axes > 0, width and thickness not larger than the length (the volume
    formula takes L as the longest axis).  Sphericity is Mohsenin's (L W T)^(1/3) / L;
    the equivalent diameter that of the sphere of the same volume, (6 V / pi)^(1/3).
    The normal fit is the sample mean and sd of the volumes, tested by Shapiro-Wilk.
    """
    L = table.columns["length_mm"]
    W = table.columns["width_mm"]
    T = table.columns["thickness_mm"]
    for name, a in (("length_mm", L), ("width_mm", W), ("thickness_mm", T)):
        bad = np.flatnonzero(a <= 0)
        if bad.size:
            raise UserError(f"{table.where(bad[0], name)}: {a[bad[0]]:g} must be > 0")
    for name, a in (("width_mm", W), ("thickness_mm", T)):
        bad = np.flatnonzero(a > L)
        if bad.size:
            i = bad[0]
            raise UserError(f"{table.where(i, name)}: {a[i]:g} mm is larger than the length "
                            f"{L[i]:g} mm; the length must be the longest axis")
    if L.size < 3:
        raise UserError(f"file {table.path}: need at least 3 seeds, got {L.size}")
    notes = []
    swapped = int(np.sum(T > W))
    if swapped:
        notes.append(f"{swapped} seed(s) with thickness > width (width is usually the larger minor axis)")
    V = seed_volume(L, W, T)
    Dg = np.cbrt(L * W * T)
    w_stat, p = stats.shapiro(V)
    if p < 0.05:
        notes.append(f"volumes depart from a normal distribution (Shapiro-Wilk p = {p:.3f}); "
                     "the normal fit is a summary, check the histogram")
    return AxesResult(
        summarize(L, "mm"), summarize(W, "mm"), summarize(T, "mm"), V, summarize(V, "mm3"),
        float(seed_volume(L.mean(), W.mean(), T.mean())), float(w_stat), float(p),
        summarize(np.cbrt(6.0 * V / np.pi), "mm"), summarize(Dg, "mm"), summarize(Dg / L),
        summarize(W / L), summarize(T / L), notes)


def density_from_displacement(mass_g, volume_ml, *, where=None):
    """Particle density (kg/m^3) per sample from its mass (g) and displaced water (ml)."""
    m = np.asarray(mass_g, float)
    v = np.asarray(volume_ml, float)
    where = where or (lambda i, c: f"row {i + 1}, column '{c}'")
    for name, a in (("mass_g", m), ("displaced_volume_ml", v)):
        for i in np.flatnonzero(a <= 0):
            raise UserError(f"{where(i, name)}: {a[i]:g} must be > 0")
    return m / v * 1000.0  # g/cm^3 -> kg/m^3


def compensated_density(density, void_fraction):
    """Density of a multi-sphere/bonded model that keeps the real seed's mass.

    The spheres fill only ``1 - void_fraction`` of the seed volume, so the element density
    is ``density / (1 - void_fraction)`` (Study A: 954 -> 1063 kg/m^3, voids 10.25 %).
    """
    phi = float(void_fraction)
    if not (0.0 <= phi < 1.0):
        raise ValueError(f"void fraction must be in [0, 1), got {phi}")
    return float(density) / (1.0 - phi)
