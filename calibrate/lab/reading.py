"""Reading the raw data: CSV tables with line numbers, the raw-data YAML and its checks.

Every bad entry is a :class:`~calibrate.errors.UserError` naming the file, and the line and
column (CSV) or the key (YAML) where it is.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calibrate.errors import UserError


@dataclass
class Table:
    """Columns of a CSV (numeric ones as float arrays) and the file line of each row."""

    path: Path
    columns: dict
    lines: np.ndarray

    def where(self, i, column):
        return f"file {self.path}, line {int(self.lines[i])}, column '{column}'"


def read_table(path, numeric, text=(), optional=()):
    """Read a CSV with a header row; ``numeric``/``text`` columns are required.

    Raises :class:`UserError` naming the file, line and column of a missing or non-numeric
    entry.  ``optional`` text columns are read when present.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"file {path}: not found")
    rows, lines = [], []
    header = None
    with open(path, newline="", encoding="utf-8-sig") as fh:
        for lineno, rec in enumerate(csv.reader(fh), start=1):
            if not rec or not "".join(rec).strip() or rec[0].lstrip().startswith("#"):
                continue
            rec = [c.strip() for c in rec]
            if header is None:
                header = rec
                continue
            rows.append(rec)
            lines.append(lineno)
    if header is None:
        raise UserError(f"file {path}: empty (no header row)")
    need = list(numeric) + list(text)
    missing = [c for c in need if c not in header]
    if missing:
        raise UserError(f"file {path}: missing column(s) {missing}; the header has {header}, "
                        f"needed {need}")
    if not rows:
        raise UserError(f"file {path}: no data rows")
    cols = {}
    for name in list(numeric) + list(text) + [c for c in optional if c in header]:
        j = header.index(name)
        vals = []
        for rec, ln in zip(rows, lines):
            cell = rec[j] if j < len(rec) else ""
            if name in numeric:
                try:
                    x = float(cell)
                except ValueError:
                    raise UserError(f"file {path}, line {ln}, column '{name}': {cell!r} is not a number") from None
                if not math.isfinite(x):
                    raise UserError(f"file {path}, line {ln}, column '{name}': {cell!r} is not finite")
                vals.append(x)
            else:
                vals.append(cell)
        cols[name] = np.array(vals, dtype=float) if name in numeric else np.array(vals, dtype=object)
    return Table(path, cols, np.array(lines))


# The keys each section of the raw-data file may have (the format: :mod:`calibrate.lab`); any
# other key is rejected, so that a misspelt one is not silently ignored.
_TOP_KEYS = {"name", "poisson_ratio", "axes", "density", "restitution", "friction", "compression", "piles"}
_DENSITY_KEYS = {"displacement", "thousand_seed_mass_g", "model_void_fraction"}
_COMPRESSION_KEYS = {"file", "fit_range_mm", "at_deformation_mm", "contours", "lower_contours", "poisson_ratio"}
_PILE_KEYS = {"kind", "photos", "pixel_size_mm", "dark_pile", "apex_exclude", "toe_exclude",
              "slope_limits_mm", "floor_row", "median_size"}


def _load_raw(raw_path):
    """The raw-data YAML as a mapping, its top-level keys checked."""
    raw_path = Path(raw_path)
    if not raw_path.is_file():
        raise UserError(f"file {raw_path}: not found")
    import yaml

    try:
        cfg = yaml.safe_load(raw_path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise UserError(f"file {raw_path}: not valid YAML ({exc})") from None
    _check_keys(cfg, _TOP_KEYS, f"file {raw_path}")
    return cfg


def _check_keys(d, allowed, where):
    """``d`` must be a mapping with no key outside ``allowed``; ``where`` names it."""
    if not isinstance(d, dict):
        raise UserError(f"{where}: expected a mapping, got {type(d).__name__}")
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise UserError(f"{where}: unknown key(s) {bad}; allowed: {sorted(allowed)}")


def _file_of(entry, where):
    """The file an entry names: the entry itself, or its ``file`` key."""
    if isinstance(entry, str):
        return entry
    if isinstance(entry, dict) and "file" in entry:
        return entry["file"]
    raise UserError(f"{where}: expected a file name or a mapping with 'file'")


def _number(v, where, lo=None, hi=None):
    """``v`` as a finite float in [lo, hi] (either bound may be None)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise UserError(f"{where}: {v!r} is not a number") from None
    if (lo is not None and x < lo) or (hi is not None and x > hi) or not math.isfinite(x):
        raise UserError(f"{where}: {x:g} outside [{lo}, {hi}]")
    return x
