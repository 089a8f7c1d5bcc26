"""Two results stores of one design, run by run: what a change of fidelity does to the responses.

Two studies that plan the same runs (the same stage, parameters and seeds: the same study
seed) but run the lab test at two fidelities write two stores whose runs share their keys.
This prints, for every run both stores hold, each response at both fidelities and the
difference, then per response the mean difference with its standard error and a paired
t-test, the spread of the differences against the run-to-run spread the caller gives, and,
for a screening stage, the main effects (and their p-values) each store's runs give, side
by side.  The wall and engine seconds of both show what the reduction saves.

    .venv/bin/python benchmarks/compare_stores.py results/coated_cottonseed_repose \\
        results/seed_box_stiffness_x0.1 --stage screening --factors X1,X2,X3,X4,X5,X6,X7,X8 \\
        --spread repose_angle=1.0,accumulation_angle=2.5
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from scipy import stats

from calibrate.analysis import analyze_table
from calibrate.errors import UserError
from calibrate.store import ResultStore


def _pairs(spec: str, what: str) -> dict[str, float]:
    out = {}
    for part in filter(None, (p.strip() for p in spec.split(","))):
        name, _, value = part.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sys.exit(f"compare_stores: --{what} {part!r}: expected NAME=NUMBER")
    return out


def _p(p) -> str:
    return "  -  " if p is None else f"{p:.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reference", help="output folder of the reference study (its store)")
    ap.add_argument("other", help="output folder of the study run at the other fidelity")
    ap.add_argument("--stage", default="screening")
    ap.add_argument("--responses", default="repose_angle,accumulation_angle")
    ap.add_argument("--factors", default="", help="comma-separated: fit the main effects of both")
    ap.add_argument("--spread", default="", help="NAME=SD,...: the run-to-run sd of each response "
                    "at one point (from replicates), to judge the differences against")
    a = ap.parse_args(argv)
    responses = [r for r in a.responses.split(",") if r]
    spread = _pairs(a.spread, "spread")
    factors = [f for f in a.factors.split(",") if f]
    stored = []
    for folder in (a.reference, a.other):
        with ResultStore(folder, mode="r") as store:
            stored.append({r.key: r for r in store.runs(a.stage) if r.ok})
    ref, oth = stored
    keys = [k for k in ref if k in oth]
    if not keys:
        sys.exit(f"compare_stores: the two stores share no finished run of stage {a.stage}")
    for folder, runs in zip((a.reference, a.other), stored):
        missing = [r for r in responses if any(r not in runs[k].responses for k in keys)]
        if missing:
            have = sorted(runs[keys[0]].responses)
            sys.exit(f"compare_stores: --responses {','.join(missing)}: not in the runs of "
                     f"{folder} (they hold {', '.join(have)})")
    print(f"stage {a.stage}: {len(keys)} runs in both ({len(ref)} in {a.reference}, "
          f"{len(oth)} in {a.other})")
    head = "row  " + "  ".join(f"{r[:10]:>10} ref {r[:10]:>10} oth  diff" for r in responses)
    print(head + "   wall s ref / oth   engine s ref / oth")
    diffs = {r: [] for r in responses}
    for k in sorted(keys, key=lambda k: ref[k].row):
        x, y = ref[k], oth[k]
        cells = []
        for r in responses:
            d = y.responses[r] - x.responses[r]
            diffs[r].append(d)
            cells.append(f"{x.responses[r]:14.2f} {y.responses[r]:14.2f} {d:+5.2f}")
        es = [float(z.info.get("engine_seconds", math.nan)) for z in (x, y)]
        print(f"{x.row + 1:3d}  " + "  ".join(cells)
              + f"   {x.wall_seconds:7.0f} / {y.wall_seconds:5.0f}   {es[0]:7.0f} / {es[1]:5.0f}")
    n = len(keys)
    print()
    for r in responses:
        d = np.asarray(diffs[r])
        mean, sd = float(d.mean()), float(d.std(ddof=1)) if n > 1 else math.nan
        se = sd / math.sqrt(n)
        p = float(stats.ttest_1samp(d, 0.0).pvalue) if n > 1 else math.nan
        line = (f"{r}: other - reference = {mean:+.2f} +/- {se:.2f} (mean +/- se over {n} "
                f"runs), sd of the differences {sd:.2f}, paired t-test p = {p:.3f}")
        if r in spread:
            line += (f"; a difference of two independent runs has sd sqrt(2) x {spread[r]:g} = "
                     f"{math.sqrt(2) * spread[r]:.2f}")
        print(line)
    eng = [[float(t[k].info.get("engine_seconds", math.nan)) for k in keys] for t in (ref, oth)]
    print(f"engine seconds a run: reference median {np.median(eng[0]):.0f}, other median "
          f"{np.median(eng[1]):.0f} (ratio of the sums {np.nansum(eng[0]) / np.nansum(eng[1]):.2f})")
    if factors:
        print()
        res = []
        for folder, name in zip((a.reference, a.other), ("reference", "other")):
            with ResultStore(folder, mode="r") as store:
                table = store.table(a.stage)
            table = table[table["key"].isin(keys) & (table["status"] == "ok")]
            res.append(analyze_table(table, factors, responses, model="linear",
                                     where=f"{name}: ")[0])
        for r in responses:
            print(f"main effects of {r} (low to high level; p): reference | other")
            for f in factors:
                e0, e1 = res[0][r]["effects"][f], res[1][r]["effects"][f]
                print(f"  {f:4s} {e0['effect']:+7.2f} (p {_p(e0['p'])}) | "
                      f"{e1['effect']:+7.2f} (p {_p(e1['p'])})")
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except UserError as exc:
        raise SystemExit(f"compare_stores: {exc}") from None
