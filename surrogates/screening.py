"""Effects of two-level screening designs (Plackett-Burman, two-level factorials).

For a factor at coded levels -1/+1 the effect is mean(y at +1) - mean(y at -1), in the
response's units; its sum of squares is N * effect^2 / 4 for a balanced column, and its
contribution is that sum of squares as a percentage of the corrected total.
"""
from __future__ import annotations

import numpy as np
import pandas as pd


def is_two_level(xc: np.ndarray, tol: float = 1e-9) -> bool:
    """True if every coded column takes only the values -1 and +1."""
    xc = np.asarray(xc, dtype=float)
    return bool(np.all(np.isclose(np.abs(xc), 1.0, atol=tol)))


def two_level_effects(xc: np.ndarray, y: np.ndarray, names: list[str]) -> pd.DataFrame:
    """Effect, sum of squares and contribution (%) of each coded -1/+1 column.

    Returns a DataFrame indexed by factor name with columns ``effect`` (response units),
    ``sum_sq`` (response units squared) and ``contribution_pct``.
    """
    xc = np.asarray(xc, dtype=float)
    y = np.asarray(y, dtype=float)
    if not is_two_level(xc):
        raise ValueError("effects need every factor at exactly two coded levels, -1 and +1")
    n = len(y)
    sst = float(((y - y.mean()) ** 2).sum())
    rows = {}
    for j, name in enumerate(names):
        hi, lo = y[xc[:, j] > 0], y[xc[:, j] < 0]
        effect = float(hi.mean() - lo.mean())
        # contrast sum of squares (balanced column): (sum of +/- y)^2 / N = N effect^2 / 4
        ss = float((xc[:, j] @ y) ** 2 / n)
        rows[name] = {"effect": effect, "sum_sq": ss,
                      "contribution_pct": 100.0 * ss / sst if sst > 0 else np.nan}
    return pd.DataFrame.from_dict(rows, orient="index")
