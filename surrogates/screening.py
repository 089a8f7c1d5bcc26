"""Effects of two-level screening designs (Plackett-Burman, two-level factorials).

For a factor at coded levels -1/+1 the effect is mean(y at +1) - mean(y at -1), in the
response's units; its sum of squares is the split's between-level sum of squares,
effect^2 * n+ * n- / N (N * effect^2 / 4 for a balanced column, as in the textbooks), and its
contribution is that sum of squares as a percentage of the corrected total.  A column left
unbalanced (a design with failed runs left out) keeps these meanings: its contribution stays
within 0-100 %, though its effect is then estimated together with the columns it is no longer
orthogonal to.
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
        if len(hi) == 0 or len(lo) == 0:
            raise ValueError(f"effects: factor {name!r} has runs at one level only "
                             f"({len(hi)} at +1, {len(lo)} at -1)")
        effect = float(hi.mean() - lo.mean())
        # the between-level sum of squares of the split; (x . y)^2 / N equals it only for a
        # balanced column, and for an unbalanced one it counts the grand mean in
        ss = float(effect ** 2 * len(hi) * len(lo) / n)
        rows[name] = {"effect": effect, "sum_sq": ss,
                      "contribution_pct": 100.0 * ss / sst if sst > 0 else np.nan}
    return pd.DataFrame.from_dict(rows, orient="index")
