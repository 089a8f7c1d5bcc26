"""Experimental designs as DataFrames: ``run_id``, one actual-unit column per factor and one
``<factor>_coded`` column per factor (dimensionless, -1/+1 at the factor's LOW/HIGH).

Factors are given as ``{name: (low, high)}`` in the factor's own units.  Generators come from
pyDOE3 where it prints the standard form (Box-Behnken, central composite with a named alpha)
and are written here where it does not:

- Plackett-Burman: pyDOE3's ``pbdesign`` builds Hadamard matrices whose rows and signs
  differ from the cyclic Plackett & Burman (1946) form that DOE software prints (first
  column the generator, each next column shifted down one run, last run all -1).
- Two-level factorials: pyDOE3 varies the last factor fastest; DOE software prints the
  Yates standard order, first factor fastest.
- Central composite with a numeric alpha, and steepest-ascent paths (not in pyDOE3).
Latin hypercube and Sobol samples come from ``scipy.stats.qmc``.
"""
from __future__ import annotations

from itertools import product

import numpy as np
import pandas as pd
from pyDOE3 import bbdesign, ccdesign
from scipy.stats import qmc

from calibrate.errors import UserError

# Plackett & Burman (1946) generators: the first column of the design, N - 1 runs
PB_GENERATORS = {
    12: "++-+++---+-",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}

Factors = dict  # {name: (low, high)}, actual units


def _frame(coded: np.ndarray, factors: Factors, fixed: dict | None = None,
           extra_coded: dict | None = None) -> pd.DataFrame:
    """Assemble the design DataFrame from coded levels (n_runs, n_factors)."""
    names = list(factors)
    df = pd.DataFrame({"run_id": np.arange(1, len(coded) + 1)})
    for j, name in enumerate(names):
        lo, hi = factors[name]
        values = 0.5 * (lo + hi) + 0.5 * (hi - lo) * coded[:, j]
        # LOW and HIGH exactly as the user typed them (no 0.19000000000000003)
        values = np.where(coded[:, j] == -1.0, lo, np.where(coded[:, j] == 1.0, hi, values))
        df[name] = values
    for name, value in (fixed or {}).items():
        df[name] = value  # fixed factors: same value in every run, no coded column
    for j, name in enumerate(names):
        df[f"{name}_coded"] = coded[:, j] + 0.0
    for name, col in (extra_coded or {}).items():
        df[f"{name}_coded"] = col
    return df


def _check_factors(factors: Factors) -> None:
    if not factors:
        raise UserError("a design needs at least one --factor NAME=LOW:HIGH")
    for name, (lo, hi) in factors.items():
        if not hi > lo:
            raise UserError(f"factor '{name}': HIGH ({hi:g}) must exceed LOW ({lo:g})")


def randomize(design: pd.DataFrame, seed: int) -> pd.DataFrame:
    """Shuffle the runs (seeded); ``std_order`` keeps each run's place in standard order."""
    rng = np.random.default_rng(seed)
    out = design.copy()
    out.insert(1, "std_order", out["run_id"].to_numpy())
    out = out.iloc[rng.permutation(len(out))].reset_index(drop=True)
    out["run_id"] = np.arange(1, len(out) + 1)
    return out


def plackett_burman_matrix(runs: int) -> np.ndarray:
    """Coded (runs, runs - 1) Plackett-Burman matrix in the standard printed order."""
    if runs not in PB_GENERATORS:
        raise UserError(f"Plackett-Burman runs must be one of {sorted(PB_GENERATORS)}, "
                        f"not {runs}")
    gen = np.array([1.0 if c == "+" else -1.0 for c in PB_GENERATORS[runs]])
    cols = [np.roll(gen, j) for j in range(runs - 1)]  # each column shifted down one run
    return np.vstack([np.column_stack(cols), -np.ones(runs - 1)])


def plackett_burman(factors: Factors, runs: int = 12, fixed: dict | None = None) -> pd.DataFrame:
    """Plackett-Burman screening design; unused columns are kept as ``dummyK_coded``."""
    _check_factors(factors)
    if len(factors) > runs - 1:
        raise UserError(f"a {runs}-run Plackett-Burman screens at most {runs - 1} factors, "
                        f"not {len(factors)}")
    m = plackett_burman_matrix(runs)
    k = len(factors)
    dummies = {f"dummy{j - k + 1}": m[:, j] for j in range(k, runs - 1)}
    return _frame(m[:, :k], factors, fixed, dummies)


def yates_full_factorial(k: int) -> np.ndarray:
    """Coded 2^k full factorial in Yates standard order (first factor alternates fastest)."""
    return np.array([row[::-1] for row in product([-1.0, 1.0], repeat=k)])


def factorial(factors: Factors, generators: dict[str, str] | None = None,
              fixed: dict | None = None) -> pd.DataFrame:
    """Two-level full factorial, or a fraction given by generators.

    ``generators`` maps each generated factor to a product of base factors, e.g.
    ``{"D": "A*B*C"}`` (``"ABC"`` also works when factor names are single letters).
    Factors without a generator are the base factors of a full factorial.
    """
    _check_factors(factors)
    generators = generators or {}
    names = list(factors)
    unknown = [g for g in generators if g not in factors]
    if unknown:
        raise UserError(f"generator for unknown factor '{unknown[0]}'; factors: {', '.join(names)}")
    base = [n for n in names if n not in generators]
    full = yates_full_factorial(len(base))
    cols = {n: full[:, i] for i, n in enumerate(base)}
    for gname, expr in generators.items():
        parts = expr.split("*") if "*" in expr else list(expr.replace(" ", ""))
        sign = -1.0 if parts and parts[0].startswith("-") else 1.0
        parts[0] = parts[0].lstrip("-+")
        col = np.full(len(full), sign)
        for p in parts:
            if p not in cols or p in generators:
                raise UserError(f"generator {gname}={expr}: '{p}' is not a base factor "
                                f"({', '.join(base)})")
            col = col * cols[p]
        cols[gname] = col
    coded = np.column_stack([cols[n] for n in names])
    return _frame(coded, factors, fixed)


def _centre(k: int, n: int) -> np.ndarray:
    return np.zeros((n, k))


def box_behnken(factors: Factors, center: int = 3, fixed: dict | None = None) -> pd.DataFrame:
    """Box-Behnken design: edge mid-points of the coded cube plus ``center`` centre runs.

    pyDOE3 pairs every two factors; for 3 to 5 factors that is the textbook design
    (3 factors: 12 edge points), for 6 or more it is larger than the tabled designs.
    """
    _check_factors(factors)
    if len(factors) < 3:
        raise UserError(f"a Box-Behnken design needs at least 3 factors, not {len(factors)}")
    edges = bbdesign(len(factors), center=0)
    return _frame(np.vstack([edges, _centre(len(factors), center)]), factors, fixed)


def ccd_alpha(k: int, alpha: str | float) -> float:
    """Axial distance (coded): 'rotatable' (2^k)^(1/4), 'face' 1, 'inscribed' as rotatable."""
    if alpha in ("rotatable", "inscribed"):
        return float((2 ** k) ** 0.25)
    if alpha == "face":
        return 1.0
    try:
        value = float(alpha)
    except (TypeError, ValueError):
        raise UserError(f"--alpha {alpha!r}: use rotatable, face, inscribed or a number") from None
    if not value > 0:
        raise UserError(f"--alpha {alpha}: the axial distance must be positive")
    return value


def central_composite(factors: Factors, alpha: str | float = "rotatable", center: int = 5,
                      fixed: dict | None = None) -> pd.DataFrame:
    """Central composite design: 2^k factorial, 2k axial points, ``center`` centre runs.

    LOW/HIGH are the factorial points (coded -1/+1) for the circumscribed designs
    ('rotatable' or a number; axial points lie beyond at +-alpha) and for 'face'
    (alpha = 1).  For 'inscribed' LOW/HIGH are the axial points and the factorial points
    shrink to +-1/alpha, so no run leaves the given range.
    """
    _check_factors(factors)
    k = len(factors)
    if k < 2:
        raise UserError("a central composite design needs at least 2 factors")
    a = ccd_alpha(k, alpha)
    if alpha in ("rotatable", "face", "inscribed"):
        face = {"rotatable": "ccc", "face": "ccf", "inscribed": "cci"}[alpha]
        core = ccdesign(k, center=(0, 0), alpha="rotatable", face=face)
        # pyDOE3 orders the factorial core with the last factor fastest: re-sort to Yates order
        fact, axial = core[: 2 ** k], core[2 ** k:]
        fact = fact[np.lexsort([fact[:, j] for j in range(k)])]  # primary key: last factor
    else:
        fact = yates_full_factorial(k)
        axial = np.vstack([s * a * np.eye(k)[i] for i in range(k) for s in (-1.0, 1.0)])
    coded = np.vstack([fact, axial, _centre(k, center)])
    return _frame(coded, factors, fixed)


def latin_hypercube(factors: Factors, runs: int, seed: int = 0,
                    fixed: dict | None = None) -> pd.DataFrame:
    """Latin hypercube sample over the LOW..HIGH box (scipy.stats.qmc, seeded)."""
    _check_factors(factors)
    u = qmc.LatinHypercube(d=len(factors), seed=seed).random(runs)
    return _frame(2.0 * u - 1.0, factors, fixed)


def sobol(factors: Factors, runs: int, seed: int = 0, fixed: dict | None = None) -> pd.DataFrame:
    """Scrambled Sobol sample over the LOW..HIGH box; ``runs`` should be a power of 2."""
    _check_factors(factors)
    u = qmc.Sobol(d=len(factors), scramble=True, seed=seed).random(runs)
    return _frame(2.0 * u - 1.0, factors, fixed)


def steepest_path(start: dict[str, float], step: dict[str, float], runs: int,
                  fixed: dict | None = None) -> pd.DataFrame:
    """Steepest-ascent path from a start point and per-factor step sizes (actual units).

    Run i (0-based) is ``start + i * step``.  The coded column is in steps from the start
    (0, 1, 2, ...), since a path has no design box.
    """
    if set(start) != set(step):
        raise UserError("steepest path: give a start and a step for the same factors")
    names = list(start)
    df = pd.DataFrame({"run_id": np.arange(1, runs + 1)})
    i = np.arange(runs, dtype=float)
    for n in names:
        df[n] = start[n] + i * step[n]
    for n, v in (fixed or {}).items():
        df[n] = v
    for n in names:
        df[f"{n}_coded"] = i
    return df


def steepest_from_model(coef_coded: dict[str, float], factors: Factors, runs: int,
                        key: str | None = None, key_step: float = 1.0,
                        ascent: bool = True) -> pd.DataFrame:
    """Path of steepest ascent (or descent) from a first-order model in coded units.

    Starts at the design centre; the factor ``key`` (default: largest |coefficient|) moves
    ``key_step`` coded units per run, every other factor j moves
    ``key_step * b_j / |b_key|`` (signs follow the gradient).  Coded columns hold the
    coded position along the path.
    """
    _check_factors(factors)
    names = list(factors)
    missing = [n for n in names if n not in coef_coded]
    if missing:
        raise UserError(f"steepest ascent: no first-order coefficient for '{missing[0]}'")
    b = np.array([coef_coded[n] for n in names], dtype=float) * (1.0 if ascent else -1.0)
    j = int(np.argmax(np.abs(b))) if key is None else names.index(key)
    if b[j] == 0:
        raise UserError("steepest ascent: the key factor's coefficient is zero")
    direction = b / abs(b[j]) * key_step
    coded = np.arange(runs)[:, None] * direction[None, :]
    return _frame(coded, factors)
