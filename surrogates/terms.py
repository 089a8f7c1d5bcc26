"""Polynomial model terms over coded factors, and their names.

A term is a tuple of exponents, one per factor: for factors (A, B, F), ``(1, 0, 0)`` is ``A``,
``(1, 1, 0)`` is ``A:B`` and ``(2, 0, 0)`` is ``A^2``; the intercept ``(0, 0, 0)`` is kept
apart.  Terms are listed in the order DOE software prints them: main effects, two-factor
interactions (A:B, A:C, ..., B:C, ...), then squares.
"""
from __future__ import annotations

from itertools import combinations
from math import comb

import numpy as np

MODELS = ("linear", "2fi", "quadratic")


def model_terms(model: str, n_factors: int) -> list[tuple[int, ...]]:
    """Terms (without the intercept) of a ``linear``, ``2fi`` or ``quadratic`` model."""
    if model not in MODELS:
        raise ValueError(f"model {model!r} is not one of {', '.join(MODELS)}")
    eye = np.eye(n_factors, dtype=int)
    terms = [tuple(int(v) for v in row) for row in eye]
    if model in ("2fi", "quadratic"):
        terms += [tuple(int(v) for v in eye[i] + eye[j])
                  for i, j in combinations(range(n_factors), 2)]
    if model == "quadratic":
        terms += [tuple(int(v) for v in 2 * row) for row in eye]
    return terms


def term_name(term: tuple[int, ...], factor_names: list[str]) -> str:
    """``A``, ``A:B``, ``A^2`` (``A^2:B`` for higher monomials); ``Intercept`` for all zeros."""
    parts = []
    for name, power in zip(factor_names, term):
        if power == 1:
            parts.append(name)
        elif power > 1:
            parts.append(f"{name}^{power}")
    return ":".join(parts) if parts else "Intercept"


def model_matrix(x: np.ndarray, terms: list[tuple[int, ...]], intercept: bool = True) -> np.ndarray:
    """Columns ``prod_i x_i**e_i`` for each term (after a column of ones if ``intercept``)."""
    x = np.asarray(x, dtype=float)
    cols = [np.ones(len(x))] if intercept else []
    for term in terms:
        col = np.ones(len(x))
        for i, power in enumerate(term):
            if power:
                col = col * x[:, i] ** power
        cols.append(col)
    return np.column_stack(cols) if cols else np.empty((len(x), 0))


def contains(big: tuple[int, ...], small: tuple[int, ...]) -> bool:
    """True if monomial ``small`` divides ``big`` and differs from it (hierarchy check)."""
    return big != small and all(b >= s for b, s in zip(big, small))


def to_actual_units(intercept: float, coefs: dict[tuple[int, ...], float],
                    center: np.ndarray, half_range: np.ndarray) -> dict[tuple[int, ...], float]:
    """Re-express a polynomial in coded x = (X - center) / half_range as one in actual X.

    Each coded monomial is expanded by the binomial theorem; the result is keyed by
    monomial (all zeros = intercept).  A reduced, non-hierarchical coded model can gain
    lower-order actual-unit terms that it lacks in coded units (e.g. ``A^2`` alone brings
    an ``A`` term).
    """
    n = len(center)
    out: dict[tuple[int, ...], float] = {(0,) * n: float(intercept)}
    for term, beta in coefs.items():
        # expansion of prod_i ((X_i - c_i)/h_i)^{e_i}: a list of (monomial, factor)
        partial = [((0,) * n, float(beta))]
        for i, power in enumerate(term):
            if not power:
                continue
            nxt = []
            for mono, val in partial:
                for k in range(power + 1):  # X_i^k (-c_i)^(power-k) / h_i^power
                    factor = comb(power, k) * (-center[i]) ** (power - k) / half_range[i] ** power
                    new = list(mono)
                    new[i] += k
                    nxt.append((tuple(new), val * factor))
            partial = nxt
        for mono, val in partial:
            out[mono] = out.get(mono, 0.0) + val
    return out
