"""Seed sections to curvature radii: contour points from a photo, the ellipse fitted to them.

The radius of the fitted ellipse at its minor vertex is the curvature radius at the contact
point that :mod:`calibrate.lab.modulus` takes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from calibrate.errors import UserError
from dem.labtests.measure import binarize_image, largest_component, load_grey_image


@dataclass
class Ellipse:
    """A fitted ellipse: centre, semi-axes a >= b, angle of the major axis (rad).

    ``r_minor_vertex = a^2 / b`` is the radius of curvature at the ends of the minor axis
    (where a seed loaded along its minor axis touches the plate); ``r_major_vertex = b^2/a``.
    """

    center: tuple
    a: float
    b: float
    angle: float
    rms_residual: float

    @property
    def r_minor_vertex(self):
        return self.a**2 / self.b

    @property
    def r_major_vertex(self):
        return self.b**2 / self.a

    def points(self, n=200):
        t = np.linspace(0, 2 * np.pi, n)
        c, s = np.cos(self.angle), np.sin(self.angle)
        x = self.a * np.cos(t)
        y = self.b * np.sin(t)
        return self.center[0] + c * x - s * y, self.center[1] + s * x + c * y


def fit_ellipse(x, y):
    """Least-squares ellipse through contour points (Fitzgibbon, Pilu & Fisher 1999, in the
    numerically stable form of Halir & Flusser 1998: algebraic distance under the constraint
    4AC - B^2 = 1, which always returns an ellipse).  Coordinates are centred and scaled
    before the fit for conditioning.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.size < 6:
        raise ValueError(f"an ellipse fit needs at least 6 contour points, got {x.size}")
    mx, my = x.mean(), y.mean()
    sc = max(x.std(), y.std())
    u, v = (x - mx) / sc, (y - my) / sc
    D1 = np.c_[u * u, u * v, v * v]
    D2 = np.c_[u, v, np.ones_like(u)]
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    Tm = -np.linalg.solve(S3, S2.T)
    M = S1 + S2 @ Tm
    M = np.array([M[2] / 2.0, -M[1], M[0] / 2.0])
    w, vec = np.linalg.eig(M)
    vec = np.real(vec)
    cond = 4 * vec[0] * vec[2] - vec[1] ** 2
    ok = np.flatnonzero(cond > 0)
    if ok.size == 0:
        raise ValueError("the contour points do not define an ellipse")
    a1 = vec[:, ok[0]]
    a1 = a1 if a1[0] + a1[2] > 0 else -a1  # sign fixed so the quadratic part is positive definite
    A, B, C = a1
    Dd, E, F = Tm @ a1
    den = B * B - 4 * A * C
    x0 = (2 * C * Dd - B * E) / den
    y0 = (2 * A * E - B * Dd) / den
    f0 = A * x0 * x0 + B * x0 * y0 + C * y0 * y0 + Dd * x0 + E * y0 + F
    lam, evec = np.linalg.eigh(np.array([[A, B / 2], [B / 2, C]]))  # lam ascending, > 0
    with np.errstate(invalid="ignore"):
        axes = np.sqrt(-f0 / lam)  # the smaller eigenvalue belongs to the major axis
    if not (np.all(np.isfinite(axes)) and np.all(lam > 0)):
        raise ValueError("the contour points do not define an ellipse")
    ang = math.atan2(evec[1, 0], evec[0, 0])
    ell = Ellipse((mx + sc * x0, my + sc * y0), float(sc * axes[0]), float(sc * axes[1]), ang, 0.0)
    # rms of the geometric-ish residual: radial distance to the fitted curve, approximately
    c, s = math.cos(ang), math.sin(ang)
    xr = (x - ell.center[0]) * c + (y - ell.center[1]) * s
    yr = -(x - ell.center[0]) * s + (y - ell.center[1]) * c
    rho = np.hypot(xr, yr)
    th = np.arctan2(yr / ell.b, xr / ell.a)
    rho_fit = np.hypot(ell.a * np.cos(th), ell.b * np.sin(th))
    ell.rms_residual = float(np.sqrt(np.mean((rho - rho_fit) ** 2)))
    return ell


def contour_from_image(path, pixel_size_mm, *, dark_object=None, median_size=3):
    """Contour points (mm) of the largest object in a photo of a seed section.

    Median filter, grey, Otsu binarisation (the same steps as the pile photos), largest
    component, holes filled; the contour is taken on the pixel edges between object and
    background (unbiased to within the pixel), y pointing up.
    """
    try:
        grey = load_grey_image(path, median_size=median_size)
        mask = binarize_image(grey, dark_pile=dark_object)
    except ValueError as exc:
        msg = str(exc)
        raise UserError(msg if str(path) in msg else f"file {path}: {msg}") from None
    mask = ndimage.binary_fill_holes(largest_component(mask))
    if mask.sum() < 50:
        raise UserError(f"file {path}: no seed contour found (largest object {int(mask.sum())} pixels)")
    if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
        raise UserError(f"file {path}: the seed touches the image border; the whole outline must be in view")
    nrow = mask.shape[0]
    i, j = np.nonzero(mask[:, 1:] != mask[:, :-1])       # vertical edges at x = j + 1
    xs = [j + 1.0]
    ys = [nrow - (i + 0.5)]
    i, j = np.nonzero(mask[1:, :] != mask[:-1, :])       # horizontal edges at row boundary i + 1
    xs.append(j + 0.5)
    ys.append(nrow - (i + 1.0))
    return np.concatenate(xs) * pixel_size_mm, np.concatenate(ys) * pixel_size_mm
