"""From raw lab measurements to DEM material inputs and calibration targets (``calibrate lab``).

Every calibration starts by reducing raw lab data: seed axes to volumes, drop and rebound
heights to a restitution coefficient, tilt angles to friction coefficients, a plate
compression record to an elastic modulus, photos to pile angles.  This module does those
reductions with their uncertainty, and :func:`run_lab` writes the ``material:`` and
``targets:`` sections a study file takes.

Raw-data file (RAW.yaml)
------------------------
Paths are relative to the YAML file; every section is optional; unknown keys are rejected.
CSV files have one header row; lines starting with ``#`` and blank lines are skipped (so a
file can say where its data came from)::

    name: cotton seed, lot 12
    poisson_ratio: 0.19              # typed in, not derived here
    axes: axes.csv                   # columns length_mm, width_mm, thickness_mm; one row per seed
    density:
      displacement: density.csv      # columns mass_g, displaced_volume_ml; one row per sample
      thousand_seed_mass_g: [71.4, 71.9, 71.2]   # repeats (or a CSV with column mass_g)
      model_void_fraction: 0.1025    # voids of the multi-sphere model -> compensated density
    restitution: drop.csv            # columns pair, drop_height_mm, rebound_height_mm
    friction: tilt.csv               # columns pair, motion (sliding|rolling), angle_deg
    compression:
      file: compression.csv          # columns seed, deformation_mm, force_N (D = total deformation)
      fit_range_mm: [0.05, 0.5]      # deformations used in the Hertz fit F = C D^1.5
      at_deformation_mm: 0.5         # where the printed (exponent-less) form is evaluated
      contours:                      # the two principal sections through the contact point,
        - contour_LT.csv             #   loaded along their minor axis: columns x_mm, y_mm,
        - {file: contour_WT.png, pixel_size_mm: 0.01}   # or a photo of the section
      lower_contours: [...]          # only if the lower contact differs from the upper one
    piles:
      stacking_angle:                # the target name; written as stacking_angle_deg
        kind: cone                   # cone (two flanks) or slope (one flank)
        photos: [pile_1.png, pile_2.png]
        pixel_size_mm: 0.1           # optional: report lines in mm
        dark_pile: null              # true / false / null (decided from the image)
        apex_exclude: 0.15           # fractions of each flank's width left out of the fit
        toe_exclude: 0.15
        slope_limits_mm: [10, 60]    # slope only, needs pixel_size_mm (else pixels)
        floor_row: null              # image row of the floor, counted from the top

Output (the file :func:`run_lab` writes)
----------------------------------------
Keys carry the unit users type (mm, mm3, kg_m3, mpa, deg; none for ratios).  A measured
quantity is a mapping ``{mean, sd, n}`` (plus ``ci95: [lo, hi]`` for the means of repeated
tests); a typed-in or derived single value is ``{value}``::

    material:
      name: ...
      length_mm: {mean: 9.32, sd: 0.45, n: 100}        # width_mm, thickness_mm alike
      volume_mm3: {mean, sd, n, distribution: normal, shapiro_w, shapiro_p,
                   volume_of_mean_axes}
      equivalent_diameter_mm, geometric_mean_diameter_mm, sphericity,
      aspect_ratio_w_l, aspect_ratio_t_l: {mean, sd, n}
      density_kg_m3: {mean, sd, n, ci95}
      thousand_seed_mass_g: {mean, sd, n, ci95}
      model_density_kg_m3: {value, void_fraction}
      poisson_ratio: {value}
      elastic_modulus_mpa: {mean, sd, n, ci95, method}
      elastic_modulus_printed_form_mpa: {mean, sd, n}  # for comparison only, do not use
      shear_modulus_mpa: {mean, sd, n, ci95}
      contact_radii_mm: {upper: [R, R'], lower: [R, R'], cos_theta, K}
      restitution: {<pair>: {mean, sd, n, ci95}}
      sliding_friction: {<pair>: {mean, sd, n, ci95}}
      rolling_friction: {<pair>: {mean, sd, n, ci95}}
    targets:
      <name>_deg: {mean, sd, n, kind, photos: [...], angles: [...]}

Inside, the arithmetic is SI; mm, g, ml, MPa and deg only at the edges.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage, optimize, special, stats

from calibrate.errors import UserError
from dem.labtests.measure import (
    binarize_image,
    largest_component,
    load_grey_image,
    measure_pile_angle_image,
    save_angle_figure,
)
from dem.shapes import seed_volume

__all__ = [
    "Estimate",
    "Table",
    "read_table",
    "summarize",
    "reduce_axes",
    "restitution_from_heights",
    "friction_from_angles",
    "density_from_displacement",
    "compensated_density",
    "Ellipse",
    "fit_ellipse",
    "contour_from_image",
    "hertz_contact_cos_theta",
    "asae_K",
    "elastic_modulus_asae",
    "elastic_modulus_printed_form",
    "compression_modulus",
    "shear_modulus",
    "run_lab",
    "format_table",
]

# The constant of the ASAE S368.4 parallel-plate formula as the standard prints it.  K below
# is computed so that formula and Hertz theory agree exactly with this constant; the constant
# that goes with the sphere value K(0) = 1.3514 usually quoted from the table is 0.3376.
ASAE_CONSTANT = 0.338


# --------------------------------------------------------------------------------------
# small statistics

@dataclass
class Estimate:
    """Mean, sample sd, n and a Student-t 95 % confidence interval of the mean."""

    mean: float
    sd: float
    n: int
    ci95: tuple | None
    unit: str = ""

    def to_yaml(self, ci=True, digits=5):
        out = {"mean": _round(self.mean, digits), "sd": _round(self.sd, digits), "n": int(self.n)}
        if ci and self.ci95 is not None:
            out["ci95"] = [_round(self.ci95[0], digits), _round(self.ci95[1], digits)]
        return out


def _round(x, digits=5):
    """Round to ``digits`` significant digits, as a plain float (YAML-friendly)."""
    x = float(x)
    if not math.isfinite(x) or x == 0.0:
        return x
    return float(f"{x:.{digits}g}")


def summarize(values, unit=""):
    """:class:`Estimate` of a sample (sd with ddof 1; no sd/CI for a single value)."""
    v = np.asarray(values, dtype=float).ravel()
    n = v.size
    if n == 0:
        raise ValueError("no values to summarise")
    mean = float(v.mean())
    if n == 1:
        return Estimate(mean, float("nan"), 1, None, unit)
    sd = float(v.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n))
    return Estimate(mean, sd, n, (mean - half, mean + half), unit)


# --------------------------------------------------------------------------------------
# CSV tables with line numbers

@dataclass
class Table:
    """Columns of a CSV (numeric ones as float arrays) and the file line of each row."""

    path: Path
    columns: dict
    lines: np.ndarray

    def where(self, i, column):
        return f"file {self.path}, line {int(self.lines[i])}, column '{column}'"


def read_table(path, numeric, text=(), optional=()):
    """Read a CSV with a header row; ``numeric``/``text`` columns are required.

    Raises :class:`UserError` naming the file, line and column of a missing or non-numeric
    entry.  ``optional`` text columns are read when present.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"file {path}: not found")
    rows, lines = [], []
    header = None
    with open(path, newline="", encoding="utf-8-sig") as fh:
        for lineno, rec in enumerate(csv.reader(fh), start=1):
            if not rec or not "".join(rec).strip() or rec[0].lstrip().startswith("#"):
                continue
            rec = [c.strip() for c in rec]
            if header is None:
                header = rec
                continue
            rows.append(rec)
            lines.append(lineno)
    if header is None:
        raise UserError(f"file {path}: empty (no header row)")
    need = list(numeric) + list(text)
    missing = [c for c in need if c not in header]
    if missing:
        raise UserError(f"file {path}: missing column(s) {missing}; the header has {header}, "
                        f"needed {need}")
    if not rows:
        raise UserError(f"file {path}: no data rows")
    cols = {}
    for name in list(numeric) + list(text) + [c for c in optional if c in header]:
        j = header.index(name)
        vals = []
        for rec, ln in zip(rows, lines):
            cell = rec[j] if j < len(rec) else ""
            if name in numeric:
                try:
                    x = float(cell)
                except ValueError:
                    raise UserError(f"file {path}, line {ln}, column '{name}': {cell!r} is not a number") from None
                if not math.isfinite(x):
                    raise UserError(f"file {path}, line {ln}, column '{name}': {cell!r} is not finite")
                vals.append(x)
            else:
                vals.append(cell)
        cols[name] = np.array(vals, dtype=float) if name in numeric else np.array(vals, dtype=object)
    return Table(path, cols, np.array(lines))


# --------------------------------------------------------------------------------------
# seed axes and volumes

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


# --------------------------------------------------------------------------------------
# restitution, friction, density

def restitution_from_heights(drop_height, rebound_height, *, where=None):
    """e = sqrt(h / H) per repeat; ``where(i, column)`` names a bad row in the message."""
    H = np.asarray(drop_height, float)
    h = np.asarray(rebound_height, float)
    where = where or (lambda i, c: f"row {i + 1}, column '{c}'")
    for i in np.flatnonzero(H <= 0):
        raise UserError(f"{where(i, 'drop_height_mm')}: drop height {H[i]:g} must be > 0")
    for i in np.flatnonzero(h < 0):
        raise UserError(f"{where(i, 'rebound_height_mm')}: rebound height {h[i]:g} must be >= 0")
    for i in np.flatnonzero(h > H):
        raise UserError(f"{where(i, 'rebound_height_mm')}: rebound {h[i]:g} is above the drop "
                        f"height {H[i]:g}; e = sqrt(h/H) must not exceed 1")
    return np.sqrt(h / H)


def friction_from_angles(angle_deg, *, where=None, column="angle_deg"):
    """mu = tan(theta) of the tilt angle at which the sample slides (or starts to roll).

    For rolling, tan(theta) is the coefficient both studies report as "rolling friction";
    in a constant-torque rolling model it is the value that holds a seed at that tilt.
    """
    a = np.asarray(angle_deg, float)
    where = where or (lambda i, c: f"row {i + 1}, column '{c}'")
    for i in np.flatnonzero((a <= 0) | (a >= 90)):
        raise UserError(f"{where(i, column)}: angle {a[i]:g} deg is outside (0, 90)")
    return np.tan(np.radians(a))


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


# --------------------------------------------------------------------------------------
# contour ellipse and curvature radii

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


# --------------------------------------------------------------------------------------
# Hertz / ASAE S368.4 elastic modulus

def hertz_contact_cos_theta(r1, r2):
    """cos(theta) of the standard for a convex body (principal radii r1, r2) on a flat plate.

    cos(theta) = |1/r1 - 1/r2| / (1/r1 + 1/r2); 0 for a sphere, -> 1 for a cylinder.
    """
    k1, k2 = 1.0 / float(r1), 1.0 / float(r2)
    return abs(k1 - k2) / (k1 + k2)


def _contact_eccentricity_sq(cos_theta):
    """e^2 of the Hertz contact ellipse for the curvature ratio B/A = (1+c)/(1-c).

    Hertz: B/A = ((1/(1-e^2)) E(e) - K(e)) / (K(e) - E(e)) with K, E the complete elliptic
    integrals (scipy's parameter m = e^2).  Solved for m by Brent's method.
    """
    c = float(cos_theta)
    if not (0.0 <= c < 1.0):
        raise ValueError(f"cos(theta) must be in [0, 1), got {c}")
    if c < 1e-12:
        return 0.0
    ratio = (1.0 + c) / (1.0 - c)

    def g(logp):  # p = 1 - m = (b/a)^2, in log space for the nearly-cylindrical end
        p = math.exp(logp)
        m = 1.0 - p
        Kk = special.ellipkm1(p)
        Ee = special.ellipe(m)
        return (Ee / p - Kk) / (Kk - Ee) - ratio

    logp = optimize.brentq(g, math.log(1e-14), math.log(1.0 - 1e-9), xtol=1e-14, rtol=1e-14)
    return 1.0 - math.exp(logp)


def asae_K(cos_theta):
    """K(cos theta) of the ASAE S368.4 parallel-plate formula, computed from Hertz theory.

    Per contact the Hertz approach is delta = kappa(e) (F/E*)^(2/3) (1/R + 1/R')^(1/3) with
    kappa(e) = K(e) E(e)^(-1/3) (3 sqrt(1 - e^2) / (2 pi))^(2/3) / 2^(1/3) (Johnson, Contact
    Mechanics, sec. 4.2: delta = b K(e) p0/E*, A + B = E(e) p0 / (b E*), F = 2/3 pi a b p0).
    The standard writes delta = 0.338^(2/3) K (F/E*)^(2/3) (...)^(1/3), so
    K = kappa / 0.338^(2/3), which makes the standard's formula reproduce Hertz exactly.

    Check: for a sphere (cos theta = 0) this gives (9/32)^(1/3) / 0.338^(2/3) = 1.3503.  The
    sphere value quoted in the literature from the standard's table is, as far as I recall,
    1.3514, which would be the rounding of the constant (1.3514 goes with 0.3376, a 0.16 %
    effect on E).  The standard's text was not available here, so neither that value nor any
    other table entry has been verified, and none is reproduced from memory.
    """
    m = _contact_eccentricity_sq(cos_theta)
    Kk = special.ellipk(m) if m < 0.9 else special.ellipkm1(1.0 - m)
    Ee = special.ellipe(m)
    kappa = Kk * Ee ** (-1.0 / 3.0) * (3.0 * math.sqrt(1.0 - m) / (2.0 * math.pi)) ** (2.0 / 3.0) / 2 ** (1 / 3)
    return kappa / ASAE_CONSTANT ** (2.0 / 3.0)


def _curv_terms(upper, lower):
    (ru1, ru2), (rl1, rl2) = upper, lower
    cu = (1.0 / ru1 + 1.0 / ru2) ** (1.0 / 3.0)
    cl = (1.0 / rl1 + 1.0 / rl2) ** (1.0 / 3.0)
    Ku = asae_K(hertz_contact_cos_theta(ru1, ru2))
    Kl = asae_K(hertz_contact_cos_theta(rl1, rl2))
    return Ku, Kl, cu, cl


def elastic_modulus_asae(force, deformation, poisson, upper, lower=None):
    """Apparent modulus (Pa) by ASAE S368.4 for a convex body between two flat plates:

        E = 0.338 K^1.5 F (1 - mu^2) / D^1.5 * [(1/R_U + 1/R'_U)^(1/3) + (1/R_L + 1/R'_L)^(1/3)]^1.5

    (ASAE S368.4, Compression test of food materials of convex shape, parallel plates; the
    Hertz solution, see :func:`asae_K`).  SI units: F in N, D (total deformation, both
    contacts) in m, radii in m.  When the two contacts have different cos(theta) each keeps
    its own K inside the bracket (K_U c_U + K_L c_L); with equal K this is the printed form.
    """
    lower = upper if lower is None else lower
    Ku, Kl, cu, cl = _curv_terms(upper, lower)
    F = np.asarray(force, float)
    D = np.asarray(deformation, float)
    return ASAE_CONSTANT * F * (1.0 - poisson**2) / D**1.5 * (Ku * cu + Kl * cl) ** 1.5


def elastic_modulus_printed_form(force, deformation, poisson, upper, lower=None):
    """The formula as Study A prints it, with the exponents of the standard dropped:

        E = 0.338 K F (1 - mu^2) / D * [(1/R_U + 1/R'_U) + (1/R_L + 1/R'_L)]

    Shown for comparison only: F / (D R) is still a pressure, so the number does not depend
    on the units, but it is not Hertz' law: for a perfectly elastic seed (F ~ D^1.5) it grows
    like D^0.5, so it depends on where on the curve it is read.  Evaluated in SI (N, m).
    """
    lower = upper if lower is None else lower
    (ru1, ru2), (rl1, rl2) = upper, lower
    K = asae_K(hertz_contact_cos_theta(ru1, ru2))
    F = np.asarray(force, float)
    D = np.asarray(deformation, float)
    return ASAE_CONSTANT * K * F * (1.0 - poisson**2) / D * ((1 / ru1 + 1 / ru2) + (1 / rl1 + 1 / rl2))


def shear_modulus(E, poisson):
    """G = E / (2 (1 + nu)) of an isotropic elastic solid."""
    return np.asarray(E, float) / (2.0 * (1.0 + poisson))


@dataclass
class CompressionResult:
    seeds: list
    E_pa: np.ndarray
    E_printed_pa: np.ndarray
    C: np.ndarray
    rms_rel: np.ndarray
    at_deformation_m: float
    upper: tuple
    lower: tuple


def compression_modulus(table: Table, poisson, upper, lower=None, *, fit_range_mm=(0.0, math.inf),
                        at_deformation_mm=None):
    """E per seed from its force-deformation record (columns seed, deformation_mm, force_N).

    Hertz: F = C D^1.5 for a given E, so C is fitted by least squares over ``fit_range_mm``
    and E = ASAE(F = C, D = 1).  The printed form is evaluated at ``at_deformation_mm``
    (default: the upper end of the fit range, or the largest deformation fitted) with the
    force interpolated from the record.  Radii in metres.
    """
    D = table.columns["deformation_mm"]
    F = table.columns["force_N"]
    seed = table.columns.get("seed")
    seed = np.array(["1"] * D.size, dtype=object) if seed is None else seed
    for i in np.flatnonzero(D < 0):
        raise UserError(f"{table.where(i, 'deformation_mm')}: {D[i]:g} must be >= 0")
    for i in np.flatnonzero(F < 0):
        raise UserError(f"{table.where(i, 'force_N')}: {F[i]:g} must be >= 0")
    lo, hi = (float(v) for v in fit_range_mm)
    names, Es, Ep, Cs, rms = [], [], [], [], []
    for name in dict.fromkeys(seed):
        sel = seed == name
        d, f = D[sel], F[sel]
        order = np.argsort(d)
        d, f = d[order], f[order]
        w = (d > 0) & (d >= lo) & (d <= hi)
        if w.sum() < 3:
            raise UserError(f"file {table.path}: seed {name!r} has {int(w.sum())} points with deformation "
                            f"in {list(fit_range_mm)} mm; need 3")
        x = (d[w] * 1e-3) ** 1.5
        C = float(np.sum(x * f[w]) / np.sum(x * x))  # N / m^1.5
        rms.append(float(np.sqrt(np.mean((f[w] - C * x) ** 2)) / max(np.max(f[w]), 1e-300)))
        dref = (min(hi, d[w].max()) if at_deformation_mm is None else float(at_deformation_mm))
        if not (d.min() <= dref <= d.max()) or dref <= 0:
            raise UserError(f"file {table.path}: seed {name!r}: at_deformation_mm {dref:g} is outside "
                            f"its record ({d.min():g}..{d.max():g} mm)")
        fref = float(np.interp(dref, d, f))
        names.append(str(name))
        Cs.append(C)
        Es.append(float(elastic_modulus_asae(C, 1.0, poisson, upper, lower)))
        Ep.append(float(elastic_modulus_printed_form(fref, dref * 1e-3, poisson, upper, lower)))
    return CompressionResult(names, np.array(Es), np.array(Ep), np.array(Cs), np.array(rms),
                             (hi if at_deformation_mm is None else float(at_deformation_mm)) * 1e-3,
                             tuple(upper), tuple(lower or upper))


# --------------------------------------------------------------------------------------
# the raw-data file

_TOP_KEYS = {"name", "poisson_ratio", "axes", "density", "restitution", "friction", "compression", "piles"}
_DENSITY_KEYS = {"displacement", "thousand_seed_mass_g", "model_void_fraction"}
_COMPRESSION_KEYS = {"file", "fit_range_mm", "at_deformation_mm", "contours", "lower_contours", "poisson_ratio"}
_PILE_KEYS = {"kind", "photos", "pixel_size_mm", "dark_pile", "apex_exclude", "toe_exclude",
              "slope_limits_mm", "floor_row", "median_size"}


def _check_keys(d, allowed, where):
    if not isinstance(d, dict):
        raise UserError(f"{where}: expected a mapping, got {type(d).__name__}")
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise UserError(f"{where}: unknown key(s) {bad}; allowed: {sorted(allowed)}")


def _file_of(entry, where):
    if isinstance(entry, str):
        return entry
    if isinstance(entry, dict) and "file" in entry:
        return entry["file"]
    raise UserError(f"{where}: expected a file name or a mapping with 'file'")


def _number(v, where, lo=None, hi=None):
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise UserError(f"{where}: {v!r} is not a number") from None
    if (lo is not None and x < lo) or (hi is not None and x > hi) or not math.isfinite(x):
        raise UserError(f"{where}: {x:g} outside [{lo}, {hi}]")
    return x


@dataclass
class LabResult:
    """Everything :func:`run_lab` derived: table rows, the YAML sections, the plots written."""

    rows: list
    material: dict
    targets: dict
    plots: list
    notes: list


def _row(rows, quantity, est_or_value, unit, note=""):
    if isinstance(est_or_value, Estimate):
        rows.append((quantity, est_or_value.mean, est_or_value.sd, est_or_value.n, est_or_value.ci95, unit, note))
    else:
        rows.append((quantity, float(est_or_value), float("nan"), None, None, unit, note))


def _contour_points(entry, base, where):
    f = base / _file_of(entry, where)
    if f.suffix.lower() == ".csv":
        t = read_table(f, ["x_mm", "y_mm"])
        return t.columns["x_mm"], t.columns["y_mm"], f
    if not isinstance(entry, dict) or "pixel_size_mm" not in entry:
        raise UserError(f"{where}: a contour photo ({f.name}) needs pixel_size_mm")
    x, y = contour_from_image(f, _number(entry["pixel_size_mm"], f"{where}.pixel_size_mm", 1e-9))
    return x, y, f


def run_lab(raw_path, *, plots_dir=None):
    """Reduce the raw data named in ``raw_path`` (see the module docstring).

    Returns a :class:`LabResult`; plots go to ``plots_dir`` (skipped when None).
    """
    raw_path = Path(raw_path)
    if not raw_path.is_file():
        raise UserError(f"file {raw_path}: not found")
    import yaml

    try:
        cfg = yaml.safe_load(raw_path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise UserError(f"file {raw_path}: not valid YAML ({exc})") from None
    _check_keys(cfg, _TOP_KEYS, f"file {raw_path}")
    base = raw_path.parent
    rows, plots, notes = [], [], []
    material = {"name": str(cfg.get("name", raw_path.stem))}
    targets = {}
    if plots_dir is not None:
        plots_dir = Path(plots_dir)
        plots_dir.mkdir(parents=True, exist_ok=True)
    poisson = None
    if "poisson_ratio" in cfg:
        poisson = _number(cfg["poisson_ratio"], f"file {raw_path}, key poisson_ratio", 0.0, 0.5)
        material["poisson_ratio"] = {"value": poisson}
        _row(rows, "Poisson's ratio (typed)", poisson, "")

    axes = None
    if "axes" in cfg:
        t = read_table(base / _file_of(cfg["axes"], f"file {raw_path}, key axes"),
                       ["length_mm", "width_mm", "thickness_mm"])
        axes = reduce_axes(t)
        notes += [f"{t.path.name}: {n}" for n in axes.notes]
        for key, label, est in (("length_mm", "length L", axes.length), ("width_mm", "width W", axes.width),
                                ("thickness_mm", "thickness T", axes.thickness)):
            material[key] = est.to_yaml(ci=False)
            _row(rows, label, est, "mm")
        material["volume_mm3"] = dict(axes.volume.to_yaml(ci=False), distribution="normal",
                                      shapiro_w=_round(axes.shapiro_w), shapiro_p=_round(axes.shapiro_p),
                                      volume_of_mean_axes=_round(axes.volume_of_mean_axes))
        _row(rows, "volume (mean of seed volumes)", axes.volume, "mm^3",
             f"normal fit; Shapiro-Wilk W {axes.shapiro_w:.4f}, p {axes.shapiro_p:.3f}")
        _row(rows, "volume of the mean axes", axes.volume_of_mean_axes, "mm^3",
             f"{axes.volume.mean - axes.volume_of_mean_axes:+.3f} vs mean of volumes")
        for key, label, est, unit in (
                ("equivalent_diameter_mm", "equivalent sphere diameter", axes.equivalent_diameter, "mm"),
                ("geometric_mean_diameter_mm", "geometric mean diameter", axes.geometric_mean_diameter, "mm"),
                ("sphericity", "sphericity (LWT)^(1/3)/L", axes.sphericity, ""),
                ("aspect_ratio_w_l", "aspect ratio W/L", axes.aspect_w_l, ""),
                ("aspect_ratio_t_l", "aspect ratio T/L", axes.aspect_t_l, "")):
            material[key] = est.to_yaml(ci=False)
            _row(rows, label, est, unit)
        if plots_dir is not None:
            plots.append(_volume_histogram(axes, plots_dir / "volume_histogram.png"))

    if "density" in cfg:
        dcfg = cfg["density"]
        where = f"file {raw_path}, key density"
        _check_keys(dcfg, _DENSITY_KEYS, where)
        rho = None
        if "displacement" in dcfg:
            t = read_table(base / _file_of(dcfg["displacement"], where + ".displacement"),
                           ["mass_g", "displaced_volume_ml"])
            rho = summarize(density_from_displacement(t.columns["mass_g"], t.columns["displaced_volume_ml"],
                                                      where=t.where), "kg/m^3")
            material["density_kg_m3"] = rho.to_yaml()
            _row(rows, "density (water displacement)", rho, "kg/m^3")
        if "thousand_seed_mass_g" in dcfg:
            v = dcfg["thousand_seed_mass_g"]
            if isinstance(v, str):
                t = read_table(base / v, ["mass_g"])
                vals = t.columns["mass_g"]
                for i in np.flatnonzero(vals <= 0):
                    raise UserError(f"{t.where(i, 'mass_g')}: {vals[i]:g} must be > 0")
            else:
                vals = [_number(x, where + f".thousand_seed_mass_g[{i}]", 1e-12)
                        for i, x in enumerate(np.atleast_1d(v))]
            tsm = summarize(vals, "g")
            material["thousand_seed_mass_g"] = tsm.to_yaml()
            _row(rows, "1000-seed mass", tsm, "g")
            if axes is not None:
                # cross-check: mass of one seed over the mean volume
                rho_mv = tsm.mean / 1000.0 / axes.volume.mean * 1e6  # g/mm^3 -> kg/m^3
                _row(rows, "density from 1000-seed mass / mean volume", rho_mv, "kg/m^3", "cross-check only")
        if "model_void_fraction" in dcfg:
            phi = _number(dcfg["model_void_fraction"], where + ".model_void_fraction", 0.0, 0.99)
            if rho is None:
                raise UserError(f"{where}.model_void_fraction needs density.displacement")
            rho_m = compensated_density(rho.mean, phi)
            material["model_density_kg_m3"] = {"value": _round(rho_m), "void_fraction": phi}
            _row(rows, "model element density (compensated)", rho_m, "kg/m^3", f"void fraction {phi:g}")

    if "restitution" in cfg:
        t = read_table(base / _file_of(cfg["restitution"], f"file {raw_path}, key restitution"),
                       ["drop_height_mm", "rebound_height_mm"], optional=["pair"])
        e = restitution_from_heights(t.columns["drop_height_mm"], t.columns["rebound_height_mm"], where=t.where)
        pairs = t.columns.get("pair", np.array(["seed-plate"] * e.size, dtype=object))
        material["restitution"] = {}
        for p in dict.fromkeys(pairs):
            est = summarize(e[pairs == p])
            material["restitution"][str(p)] = est.to_yaml()
            _row(rows, f"restitution {p}", est, "", "e = sqrt(h/H)")

    if "friction" in cfg:
        t = read_table(base / _file_of(cfg["friction"], f"file {raw_path}, key friction"),
                       ["angle_deg"], text=["motion"], optional=["pair"])
        motion = np.array([str(m).lower() for m in t.columns["motion"]], dtype=object)
        for i in np.flatnonzero(~np.isin(motion, ["sliding", "rolling"])):
            raise UserError(f"{t.where(i, 'motion')}: {t.columns['motion'][i]!r}; allowed: sliding, rolling")
        mu = friction_from_angles(t.columns["angle_deg"], where=t.where)
        pairs = t.columns.get("pair", np.array(["seed-plate"] * mu.size, dtype=object))
        for kind in ("sliding", "rolling"):
            sel_k = motion == kind
            if not sel_k.any():
                continue
            material[f"{kind}_friction"] = {}
            for p in dict.fromkeys(pairs[sel_k]):
                sel = sel_k & (pairs == p)
                est = summarize(mu[sel])
                material[f"{kind}_friction"][str(p)] = est.to_yaml()
                ang = summarize(t.columns["angle_deg"][sel])
                _row(rows, f"{kind} friction {p}", est, "", f"tan of {ang.mean:.2f} +/- {ang.sd:.2f} deg")

    if "compression" in cfg:
        ccfg = cfg["compression"]
        where = f"file {raw_path}, key compression"
        _check_keys(ccfg, _COMPRESSION_KEYS, where)
        mu_c = ccfg.get("poisson_ratio", poisson)
        if mu_c is None:
            raise UserError(f"{where}: needs poisson_ratio (here or at the top level)")
        mu_c = _number(mu_c, where + ".poisson_ratio", 0.0, 0.5)
        sections = {}
        for key in ("contours", "lower_contours"):
            if key not in ccfg:
                continue
            entries = ccfg[key]
            if not isinstance(entries, list) or len(entries) != 2:
                raise UserError(f"{where}.{key}: give the two principal sections through the contact point")
            radii = []
            for k, entry in enumerate(entries):
                x, y, f = _contour_points(entry, base, f"{where}.{key}[{k}]")
                try:
                    ell = fit_ellipse(x, y)
                except ValueError as exc:
                    raise UserError(f"file {f}: {exc}") from None
                radii.append(ell.r_minor_vertex * 1e-3)
                _row(rows, f"contour {f.name}: semi-axes a, b", ell.a, "mm", f"b = {ell.b:.4f} mm")
                _row(rows, f"contour {f.name}: radius at contact a^2/b", ell.r_minor_vertex, "mm")
                if plots_dir is not None:
                    plots.append(_ellipse_plot(x, y, ell, plots_dir / f"ellipse_{f.stem}.png"))
            sections[key] = tuple(radii)
        if "contours" not in sections:
            raise UserError(f"{where}: needs contours (two seed sections for the curvature radii)")
        upper = sections["contours"]
        lower = sections.get("lower_contours", upper)
        t = read_table(base / _file_of(ccfg, where), ["deformation_mm", "force_N"], optional=["seed"])
        fr = ccfg.get("fit_range_mm", [0.0, math.inf])
        if not isinstance(fr, list) or len(fr) != 2:
            raise UserError(f"{where}.fit_range_mm: expected [low, high] in mm")
        fr = [_number(v, where + ".fit_range_mm", 0.0) for v in fr]
        at = ccfg.get("at_deformation_mm")
        at = None if at is None else _number(at, where + ".at_deformation_mm", 0.0)
        comp = compression_modulus(t, mu_c, upper, lower, fit_range_mm=fr, at_deformation_mm=at)
        cos_u = hertz_contact_cos_theta(*upper)
        E = summarize(comp.E_pa / 1e6, "MPa")
        Ep = summarize(comp.E_printed_pa / 1e6, "MPa")
        G = summarize(shear_modulus(comp.E_pa, mu_c) / 1e6, "MPa")
        material["elastic_modulus_mpa"] = dict(E.to_yaml(), method="ASAE S368.4 parallel plates, Hertz fit F = C D^1.5")
        material["elastic_modulus_printed_form_mpa"] = dict(
            Ep.to_yaml(ci=False), note=f"exponents dropped as printed in Study A, at D = {comp.at_deformation_m * 1e3:g} mm; "
                                       "for comparison only")
        material["shear_modulus_mpa"] = G.to_yaml()
        material["contact_radii_mm"] = {"upper": [_round(r * 1e3) for r in upper],
                                        "lower": [_round(r * 1e3) for r in lower],
                                        "cos_theta": _round(cos_u), "K": _round(asae_K(cos_u))}
        _row(rows, "contact cos(theta), K", cos_u, "", f"K = {asae_K(cos_u):.4f}")
        _row(rows, "elastic modulus E (ASAE S368.4)", E, "MPa", f"fit rms {100 * comp.rms_rel.max():.1f} % of Fmax")
        _row(rows, "E by the printed form (no exponents)", Ep, "MPa",
             f"at D = {comp.at_deformation_m * 1e3:g} mm; not Hertz, do not use")
        _row(rows, "shear modulus G = E / (2 (1 + nu))", G, "MPa")

    if "piles" in cfg:
        pcfg = cfg["piles"]
        if not isinstance(pcfg, dict) or not pcfg:
            raise UserError(f"file {raw_path}, key piles: expected a mapping of target name -> photos")
        for name, spec in pcfg.items():
            where = f"file {raw_path}, key piles.{name}"
            _check_keys(spec, _PILE_KEYS, where)
            photos = spec.get("photos")
            if not isinstance(photos, list) or not photos:
                raise UserError(f"{where}.photos: expected a list of image files")
            kind = spec.get("kind", "cone")
            if kind not in ("cone", "slope"):
                raise UserError(f"{where}.kind: {kind!r}; allowed: cone, slope")
            px_mm = spec.get("pixel_size_mm")
            px = None if px_mm is None else _number(px_mm, where + ".pixel_size_mm", 1e-12) * 1e-3
            lim = spec.get("slope_limits_mm")
            if lim is not None:
                lim = [_number(v, where + ".slope_limits_mm") for v in lim]
                lim = [v * 1e-3 for v in lim] if px is not None else lim
            kw = dict(pixel_size=px, dark_pile=spec.get("dark_pile"), kind=kind,
                      apex_exclude=_number(spec.get("apex_exclude", 0.15), where + ".apex_exclude", 0.0, 0.9),
                      toe_exclude=_number(spec.get("toe_exclude", 0.15), where + ".toe_exclude", 0.0, 0.9),
                      floor_row=spec.get("floor_row"), slope_limits=lim,
                      median_size=int(spec.get("median_size", 5)))
            angles = []
            for photo in photos:
                f = base / str(photo)
                try:
                    res = measure_pile_angle_image(f, **kw)
                except ValueError as exc:
                    msg = str(exc)
                    raise UserError(msg if str(f) in msg else f"file {f}: {msg}") from None
                angles.append(res.angle)
                if plots_dir is not None:
                    plots.append(save_angle_figure(res, plots_dir / f"angle_{name}_{Path(photo).stem}.png"))
            est = summarize(angles, "deg")
            key = name if str(name).endswith("_deg") else f"{name}_deg"
            targets[key] = dict(est.to_yaml(ci=False), kind=kind, photos=[str(p) for p in photos],
                                angles=[_round(a) for a in angles])
            _row(rows, f"target {key[:-4]} ({kind})", est, "deg", f"{len(photos)} photo(s)")
    return LabResult(rows, material, targets, plots, notes)


def format_table(rows):
    """The derived quantities as a fixed-width text table."""
    def fmt(x):
        if x is None or (isinstance(x, float) and not math.isfinite(x)):
            return ""
        ax = abs(x)
        return f"{x:.4g}" if (ax >= 1e4 or (0 < ax < 1e-3)) else f"{x:.4f}" if ax < 10 else f"{x:.2f}"

    head = ("quantity", "value", "sd", "n", "95% CI", "unit", "note")
    body = []
    for q, mean, sd, n, ci, unit, note in rows:
        body.append((q, fmt(mean), fmt(sd), "" if n is None else str(n),
                     "" if ci is None else f"[{fmt(ci[0])}, {fmt(ci[1])}]", unit, note))
    widths = [max(len(r[k]) for r in [head] + body) for k in range(6)]
    lines = ["  ".join(h.ljust(w) if k in (0, 4, 5) else h.rjust(w) for k, (h, w) in enumerate(zip(head, widths)))
             + "  " + head[6]]
    lines.append("-" * len(lines[0]))
    for r in body:
        lines.append("  ".join(c.ljust(w) if k in (0, 4, 5) else c.rjust(w)
                               for k, (c, w) in enumerate(zip(r[:6], widths))) + "  " + r[6])
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# plots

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
