"""Estimates of repeated measurements: mean, sample sd, n, Student-t 95 % interval.

Every measured quantity of :func:`calibrate.lab.run_lab` is an :class:`Estimate`; ``_round``
keeps the numbers written to YAML to a few significant digits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats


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
