"""Checks on a design (generated here or read from a user's file) before a model is fitted.

Problems the model survives are returned as warnings naming the columns; problems that make
the model impossible to fit raise :class:`calibrate.errors.UserError`.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from calibrate.errors import UserError
from surrogates.anova import replicate_groups
from surrogates.quadratic import aliased_terms
from surrogates.screening import is_two_level
from surrogates.terms import model_matrix, model_terms, term_name

MIN_LEVELS = {"linear": 2, "2fi": 2, "quadratic": 3, "reduced": 3}


def check_levels(xc: np.ndarray, names: list[str], model: str, where: str = "") -> None:
    """Error if a factor has too few distinct levels for ``model`` (constant: never fits)."""
    for j, name in enumerate(names):
        levels = np.unique(np.round(xc[:, j], 9))
        if len(levels) < 2:
            raise UserError(f"{where}column '{name}' is constant ({levels[0]:g} coded in every "
                            "run): it cannot be a factor; drop it from --factors")
        need = MIN_LEVELS[model]
        if len(levels) < need:
            raise UserError(f"{where}column '{name}' has only {len(levels)} distinct levels: "
                            f"a {model} model needs {need}; use --model linear or 2fi")


def check_runs(xc: np.ndarray, names: list[str], model: str, where: str = "") -> None:
    """Error if the design has fewer distinct points than the model has coefficients,
    or if model terms are aliased (the model matrix is rank deficient)."""
    base = "quadratic" if model == "reduced" else model
    terms = model_terms(base, len(names))
    n_coef = len(terms) + 1
    n_runs = len(xc)
    n_points = len(np.unique(replicate_groups(xc)))
    if n_runs < n_coef or n_points < n_coef:
        raise UserError(f"{where}{n_runs} runs at {n_points} distinct points, but the {base} "
                        f"model in {', '.join(names)} has {n_coef} coefficients: add runs or "
                        "choose a smaller --model")
    term_names = [term_name(t, names) for t in terms]
    bad = aliased_terms(model_matrix(xc, terms), term_names)
    if bad:
        raise UserError(f"{where}terms {', '.join(bad)} are aliased with other terms in this "
                        f"design (columns {', '.join(names)}): the {base} model cannot be fitted")


def design_warnings(xc: np.ndarray, names: list[str], tol_r: float = 0.05) -> list[str]:
    """Balance, orthogonality, aliasing and replication of coded columns (n_runs, n_factors)."""
    xc = np.asarray(xc, dtype=float)
    out = []
    for j, name in enumerate(names):
        low, high = int((xc[:, j] < -1e-9).sum()), int((xc[:, j] > 1e-9).sum())
        if low != high:
            out.append(f"column '{name}' is unbalanced: {low} runs below the centre, "
                       f"{high} above")
    for (i, a), (j, b) in combinations(enumerate(names), 2):
        ci, cj = xc[:, i] - xc[:, i].mean(), xc[:, j] - xc[:, j].mean()
        denom = np.sqrt((ci @ ci) * (cj @ cj))
        r = float(ci @ cj / denom) if denom > 0 else 0.0
        if abs(r) > tol_r:
            out.append(f"columns '{a}' and '{b}' are not orthogonal (correlation {r:+.3f}): "
                       "their effects are estimated together")
    if is_two_level(xc) and len(names) >= 3:
        out.extend(_two_level_aliasing(xc, names))
    if len(np.unique(replicate_groups(xc))) == len(xc):
        out.append("no replicated design points: no pure error and no lack-of-fit test; "
                   "add centre runs")
    return out


def _two_level_aliasing(xc: np.ndarray, names: list[str]) -> list[str]:
    """Aliasing of main effects with two-factor interactions in a two-level design."""
    full, partial = [], 0.0
    for j, name in enumerate(names):
        for a, b in combinations([k for k in range(len(names)) if k != j], 2):
            r = float(xc[:, j] @ (xc[:, a] * xc[:, b]) / len(xc))
            if abs(r) > 1 - 1e-9:
                full.append(f"{name} = {'-' if r < 0 else ''}{names[a]}:{names[b]}")
            else:
                partial = max(partial, abs(r))
    out = []
    if full:
        shown = ", ".join(full[:6]) + (" ..." if len(full) > 6 else "")
        out.append(f"main effects are fully aliased with two-factor interactions ({shown}): "
                   "a main effect estimate is the sum of the two")
    if partial > 1e-9:
        out.append(f"main effects are partially aliased with two-factor interactions "
                   f"(|correlation| up to {partial:.2f}, as in a Plackett-Burman design): the "
                   "effects assume interactions are negligible")
    return out
