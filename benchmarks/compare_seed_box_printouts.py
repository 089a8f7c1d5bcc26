"""Two sets of `seed_box_stop.py` printouts, point by point: does a change move the angles?

Issue 21 asks of any reduction of the seed box (stiffness, step, spheres per seed) that, on
at least eight seeds at three parameter points, the angles differ from the full model's by
less than the run-to-run spread.  `seed_box_stop.py` prints one row per run; this reads the
rows of two groups of printouts (A, the reference, and B, the change), and prints for each
(X7, X8) both groups' mean and sd of the repose and accumulation angles, the difference B - A
with its standard error, Welch's p, the difference over one run's sd (the reference's, and
the two groups' pooled), a paired t-test over the seeds both groups ran, and the steps and
engine seconds each group took; last, the paired t-test over every (point, seed) both groups
ran (a shift that goes the same way at every point).

    .venv/bin/python benchmarks/compare_seed_box_printouts.py \\
        --a docs/validation/seed_box_stop/f0.8_*_seed*.txt \\
        --b docs/validation/seed_box_stop/n2_seeds*.txt
"""
from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np
from scipy import stats

_ROW = re.compile(r"^\s*(\d\.\d+)\s+(\d\.\d+)\s+(\d+)\s+(\d+\.\d+)\s+(\d)\s+(-?\d+\.\d+)\s+(-?\d+\.\d+)\s")
_FILL = re.compile(r"(\d+) steps of .*? (\d+) list builds, engine (\d+) s")


def read_rows(paths) -> list[dict]:
    """Every run row of the printouts: point, seed, angles, and (where printed) steps."""
    rows = []
    for path in paths:
        try:
            lines = open(path, encoding="utf-8").read().splitlines()
        except OSError as e:
            sys.exit(f"compare_seed_box_printouts: cannot read {path}: {e.strerror}")
        for line in lines:
            m = _ROW.match(line)
            if m:
                rows.append({"point": (float(m[1]), float(m[2])), "seed": int(m[3]),
                             "flow": float(m[4]), "ke_stop": m[5] == "1",
                             "repose": float(m[6]), "accumulation": float(m[7]),
                             "steps": math.nan, "engine_s": math.nan, "file": path})
                continue
            f = _FILL.search(line)
            if f and rows and rows[-1]["file"] == path:
                rows[-1]["steps"] = float(f[1])
                rows[-1]["engine_s"] = float(f[3])
    return rows


def _by_point(rows):
    out: dict[tuple, dict[int, dict]] = {}
    for r in rows:
        seeds = out.setdefault(r["point"], {})
        if r["seed"] in seeds:
            sys.exit(f"compare_seed_box_printouts: point {r['point']} seed {r['seed']} appears "
                     f"twice ({seeds[r['seed']]['file']}, {r['file']}); give each run once")
        seeds[r["seed"]] = r
    return out


def compare(rows_a, rows_b) -> list[str]:
    a, b = _by_point(rows_a), _by_point(rows_b)
    lines = []
    for point in sorted(set(a) & set(b)):
        ra, rb = a[point], b[point]
        lines.append(f"({point[0]:g}, {point[1]:g}): A {len(ra)} runs (seeds "
                     f"{','.join(map(str, sorted(ra)))}), B {len(rb)} runs (seeds "
                     f"{','.join(map(str, sorted(rb)))})")
        for key in ("repose", "accumulation"):
            xa = np.array([r[key] for r in ra.values()])
            xb = np.array([r[key] for r in rb.values()])
            sa, sb = xa.std(ddof=1), xb.std(ddof=1)
            d = xb.mean() - xa.mean()
            se = math.sqrt(sa ** 2 / len(xa) + sb ** 2 / len(xb))
            p = stats.ttest_ind(xb, xa, equal_var=False).pvalue
            both = sorted(set(ra) & set(rb))
            paired = ""
            if len(both) >= 3:
                dd = np.array([rb[s][key] - ra[s][key] for s in both])
                paired = (f"; paired over {len(both)} seeds {dd.mean():+.2f} +/- "
                          f"{dd.std(ddof=1) / math.sqrt(len(dd)):.2f}, p = "
                          f"{stats.ttest_1samp(dd, 0.0).pvalue:.2g}")
            pooled = math.sqrt(((len(xa) - 1) * sa ** 2 + (len(xb) - 1) * sb ** 2)
                               / (len(xa) + len(xb) - 2))
            lines.append(f"  {key:12s} A {xa.mean():6.2f} / sd {sa:4.2f}   B {xb.mean():6.2f} / sd "
                         f"{sb:4.2f}   B - A {d:+.2f} +/- {se:.2f} (Welch p = {p:.2g}); |B - A| = "
                         f"{abs(d) / sa:.2f} of A's sd, {abs(d) / pooled:.2f} of the pooled sd"
                         f"{paired}")
        for name, r in (("A", ra), ("B", rb)):
            st = np.array([x["steps"] for x in r.values()])
            en = np.array([x["engine_s"] for x in r.values()])
            ke = sum(x["ke_stop"] for x in r.values())
            fl = np.array([x["flow"] for x in r.values()])
            lines.append(f"  {name}: flow {fl.min():.2f}-{fl.max():.2f} s, {ke} of {len(r)} by the "
                         f"kinetic-energy stop; steps "
                         + (f"{np.nanmin(st):,.0f}-{np.nanmax(st):,.0f}, engine s "
                            f"{np.nanmin(en):,.0f}-{np.nanmax(en):,.0f} (median {np.nanmedian(en):,.0f})"
                            if np.isfinite(st).any() else "not printed"))
    for key in ("repose", "accumulation"):
        dd = np.array([b[p][s][key] - a[p][s][key] for p in sorted(set(a) & set(b))
                       for s in sorted(set(a[p]) & set(b[p]))])
        if len(dd) >= 3:
            lines.append(f"over every point, paired by seed: {key} B - A {dd.mean():+.2f} +/- "
                         f"{dd.std(ddof=1) / math.sqrt(len(dd)):.2f} over {len(dd)} runs, p = "
                         f"{stats.ttest_1samp(dd, 0.0).pvalue:.2g}")
    only = sorted(set(a) ^ set(b))
    if only:
        lines.append(f"points in one group only (not compared): {only}")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--a", nargs="+", required=True, help="the reference's printouts")
    ap.add_argument("--b", nargs="+", required=True, help="the change's printouts")
    args = ap.parse_args(argv)
    rows_a, rows_b = read_rows(args.a), read_rows(args.b)
    for name, rows in (("--a", rows_a), ("--b", rows_b)):
        if not rows:
            sys.exit(f"compare_seed_box_printouts: no run rows in the files of {name}")
    print("\n".join(compare(rows_a, rows_b)))


if __name__ == "__main__":
    main()
