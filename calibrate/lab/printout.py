"""The printed table of derived quantities: its rows and their fixed-width layout.

A row is ``(quantity, mean, sd, n, ci95, unit, note)``; ``sd``, ``n`` and ``ci95`` are empty
for a typed-in or derived single value.
"""
from __future__ import annotations

import math

from calibrate.lab.estimates import Estimate


def _row(rows, quantity, est_or_value, unit, note=""):
    """Append the row of an :class:`Estimate` or of a single value to ``rows``."""
    if isinstance(est_or_value, Estimate):
        rows.append((quantity, est_or_value.mean, est_or_value.sd, est_or_value.n, est_or_value.ci95, unit, note))
    else:
        rows.append((quantity, float(est_or_value), float("nan"), None, None, unit, note))


def format_table(rows):
    """The derived quantities as a fixed-width text table."""
    def fmt(x):
        if x is None or (isinstance(x, float) and not math.isfinite(x)):
            return ""
        ax = abs(x)
        return f"{x:.4g}" if (ax >= 1e4 or (0 < ax < 1e-3)) else f"{x:.4f}" if ax < 10 else f"{x:.2f}"

    head = ("quantity", "value", "sd", "n", "95% CI", "unit", "note")
    body = []
    for q, mean, sd, n, ci, unit, note in rows:
        body.append((q, fmt(mean), fmt(sd), "" if n is None else str(n),
                     "" if ci is None else f"[{fmt(ci[0])}, {fmt(ci[1])}]", unit, note))
    widths = [max(len(r[k]) for r in [head] + body) for k in range(6)]
    lines = ["  ".join(h.ljust(w) if k in (0, 4, 5) else h.rjust(w) for k, (h, w) in enumerate(zip(head, widths)))
             + "  " + head[6]]
    lines.append("-" * len(lines[0]))
    for r in body:
        lines.append("  ".join(c.ljust(w) if k in (0, 4, 5) else c.rjust(w)
                               for k, (c, w) in enumerate(zip(r[:6], widths))) + "  " + r[6])
    return "\n".join(lines)
