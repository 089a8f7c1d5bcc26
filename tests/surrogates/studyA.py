"""Helpers for the regression tests against Study A's published tables (SPEC, Study A)."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

DATA = Path(__file__).resolve().parents[2] / "studies" / "data"


def load(name: str) -> pd.DataFrame:
    """A table of studies/data (lines starting '#' are provenance notes)."""
    return pd.read_csv(DATA / name, comment="#")


def matches_printed(value: float, printed: str) -> bool:
    """True if ``value`` agrees with ``printed`` to every printed decimal: within half a unit
    of the last printed digit (17.405 agrees with a printed 17.40 and with 17.41)."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return abs(value - float(printed)) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9)
