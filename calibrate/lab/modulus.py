"""Plate compression to the elastic and shear moduli (ASAE S368.4, Hertz theory).

The factor K(cos theta) of the standard is computed from Hertz' contact ellipse rather than
read from its table; :func:`compression_modulus` fits F = C D^1.5 to each seed's record.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special

from calibrate.errors import UserError
from calibrate.lab.reading import Table

# The constant of the ASAE S368.4 parallel-plate formula as the standard prints it.  K below
# is computed so that formula and Hertz theory agree exactly with this constant; the constant
# that goes with the sphere value K(0) = 1.3514 usually quoted from the table is 0.3376.
ASAE_CONSTANT = 0.338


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
