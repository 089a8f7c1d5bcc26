"""Materials and their pair interactions, reduced to per-pair tables before a run.

Per material: density (kg/m^3), shear modulus G (Pa), Poisson's ratio.  Per pair of
materials: restitution, sliding friction, rolling friction.  The effective quantities follow
docs/sources.md: E = 2 G (1 + nu); 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2;
1/G* = 2(2-nu1)(1+nu1)/E1 + 2(2-nu2)(1+nu2)/E2; beta = ln(e) / sqrt(ln(e)^2 + pi^2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.errors import DemInputError


def _check(name: str, value: float, lo: float, hi: float, lo_open: bool, hi_open: bool, what: str):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DemInputError(f"{what}: {name} must be a number, got {value!r}") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise DemInputError(f"{what}: {name} = {value!r} is outside the allowed range {rng}")
    return v


@dataclass(frozen=True)
class Material:
    """A material: density (kg/m^3), shear modulus (Pa), Poisson's ratio (-)."""

    name: str
    density: float
    shear_modulus: float
    poisson: float
    index: int = -1

    def __post_init__(self):
        what = f"material {self.name!r}"
        _check("density", self.density, 0.0, math.inf, True, True, what)
        _check("shear_modulus", self.shear_modulus, 0.0, math.inf, True, True, what)
        _check("poisson", self.poisson, 0.0, 0.5, False, True, what)

    @property
    def youngs_modulus(self) -> float:
        """E = 2 G (1 + nu), Pa."""
        return 2.0 * self.shear_modulus * (1.0 + self.poisson)


@dataclass(frozen=True)
class Interaction:
    """Pair coefficients: restitution in (0, 1], sliding and rolling friction >= 0, the
    rolling viscous damping ratio of the EPSD rolling law (0.3 as Ai et al. 2011 use) and
    the lever (m) of the "constant_torque_fixed" rolling law (0: not given)."""

    restitution: float
    friction: float
    rolling_friction: float
    rolling_damping: float = 0.3
    rolling_lever: float = 0.0

    def validate(self, what: str):
        _check("restitution", self.restitution, 0.0, 1.0, True, False, what)
        _check("friction", self.friction, 0.0, math.inf, False, True, what)
        _check("rolling_friction", self.rolling_friction, 0.0, math.inf, False, True, what)
        _check("rolling_damping", self.rolling_damping, 0.0, math.inf, False, True, what)
        _check("rolling_lever", self.rolling_lever, 0.0, math.inf, False, True, what)


def damping_ratio(restitution: float) -> float:
    """beta = ln(e) / sqrt(ln(e)^2 + pi^2) (<= 0; 0 for e = 1)."""
    le = math.log(restitution)
    return le / math.sqrt(le * le + math.pi * math.pi)


# columns of the table of pair_table, as the kernels read them
E_EFF, G_EFF, BETA, MU, MU_R, DAMP_N, DAMP_T, ETA_R, L_R, LEVER_KIND = range(10)


def pair_table(materials: list[Material], interactions: dict[tuple[int, int], Interaction],
               lever_kind: float = 0.0) -> np.ndarray:
    """(n, n, 10) table of [E*, G*, beta, mu, mu_r, damp_n, damp_t, eta_r, l_r, lever_kind]
    for every ordered pair of materials (l_r: the fixed rolling lever, m; lever_kind: which
    lever the type-A rolling law takes, one of dem.contact.rolling's LEVER_*, the contact
    model's);
    damp_n = -2 sqrt(5/6) beta sqrt(2 E*) and damp_t = -2 sqrt(5/6) beta sqrt(8 G*)
    are the damping factors of the normal and tangential laws.

    A pair that is never given an interaction keeps NaN: a contact between those materials
    is an error, caught before the run by :func:`missing_pairs`.
    """
    n = len(materials)
    table = np.full((n, n, 10), np.nan)
    for a in range(n):
        for b in range(n):
            inter = interactions.get((min(a, b), max(a, b)))
            if inter is None:
                continue
            ma, mb = materials[a], materials[b]
            ea, eb = ma.youngs_modulus, mb.youngs_modulus
            e_eff = 1.0 / ((1 - ma.poisson ** 2) / ea + (1 - mb.poisson ** 2) / eb)
            g_eff = 1.0 / (2 * (2 - ma.poisson) * (1 + ma.poisson) / ea
                           + 2 * (2 - mb.poisson) * (1 + mb.poisson) / eb)
            beta = damping_ratio(inter.restitution)
            c = -2.0 * math.sqrt(5.0 / 6.0) * beta
            table[a, b] = (e_eff, g_eff, beta, inter.friction, inter.rolling_friction,
                           c * math.sqrt(2.0 * e_eff), c * math.sqrt(8.0 * g_eff),
                           inter.rolling_damping, inter.rolling_lever, lever_kind)
    return table


def rayleigh_time(radius: float | np.ndarray, material: Material) -> float | np.ndarray:
    """T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766), s (SPEC)."""
    return (math.pi * np.asarray(radius) * math.sqrt(material.density / material.shear_modulus)
            / (0.1631 * material.poisson + 0.8766))
