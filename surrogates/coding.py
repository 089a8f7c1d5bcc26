"""Coding of factors: coded x = (X - center) / half_range, in the factor's own units.

How the coding is inferred from a factor's values read from a file (a design's runs):
the centre is the midpoint of the smallest and largest values; the half range is half the
distance between the levels that the design codes as -1 and +1.  Those are the extremes
for two-, three- and other-level designs, and the second-smallest and second-largest of
five levels, as in a central composite design (factorial points at +-1, axial points at
+-alpha).  An equally spaced five-level factor is therefore coded -2..+2; pass the coding
explicitly when that is not what the design meant.
"""
from __future__ import annotations

import numpy as np


def infer_coding(values) -> tuple[float, float]:
    """(center, half_range) of one factor's column, in the factor's units (see module doc).

    A constant column has no half range; it is returned as 0 and left to the caller to
    report (a constant factor cannot be fitted).
    """
    levels = np.unique(np.asarray(values, dtype=float))
    lo, hi = float(levels[0]), float(levels[-1])
    center = 0.5 * (lo + hi)
    if len(levels) == 5:
        half = 0.5 * (levels[3] - levels[1])
    else:
        half = 0.5 * (hi - lo)
    return center, float(half)


def code(x: np.ndarray, center, half_range) -> np.ndarray:
    """Coded values (dimensionless) of actual values ``x`` (n_runs, n_factors)."""
    return (np.asarray(x, dtype=float) - np.asarray(center, float)) / np.asarray(half_range, float)


def decode(xc: np.ndarray, center, half_range) -> np.ndarray:
    """Actual values of coded values ``xc`` (n_runs, n_factors)."""
    return np.asarray(xc, dtype=float) * np.asarray(half_range, float) + np.asarray(center, float)
