#!/usr/bin/env python3
"""Adaptive calibration against the response-surface workflow, on a noisy stand-in with a
known optimum.

The stand-in has two responses of X7 in 0.1..0.3 and X8 in 0.01..0.09 (Study B's box), smooth
but not quadratic, that meet the lab's pair (repose 34.70, accumulation 29.05 deg) exactly at
X7 = 0.18, X8 = 0.04 and nowhere else in the box, plus normal noise of ``--noise`` deg (1 deg:
the run-to-run scatter of a DEM angle).  For each seed both methods calibrate it:

* ``rsm``: the source's workflow, a rotatable central composite of 13 runs (5 centre points;
  axial points on the bounds), a full quadratic, NSGA-II on both relative errors (minimax);
* ``adaptive``: :func:`calibrate.adaptive.calibrate_adaptive` with at most ``--max-runs``
  runs in rounds of ``--batch``.

``--case one`` is Study A's shape instead: one response (a stacking angle, target 24.92 deg)
of three factors in Study A's box (A 0.15-0.35, B 0.2-0.4, C 0.05-0.25), smooth, met on a
surface of points (the source's A, B, C are one of many), with the same noise; only the
adaptive methods run there.  ``--compromise expected,mean`` runs the adaptive method with
each way of choosing its compromise (:mod:`calibrate.adaptive`).

It prints, per method, the median over the seeds of the true worst relative error at the
chosen point (the noise-free stand-in, %), of the distance to the true optimum (unit cube of
the bounds; case two), the runs used, and the share of seeds whose chosen point is truly
within 1 % and 2 % of every target (what a verification at the point can pass).

    .venv/bin/python benchmarks/bench_adaptive.py                  # 10 seeds, at most 10 runs
    .venv/bin/python benchmarks/bench_adaptive.py --seeds 3 --noise 0.5
    .venv/bin/python benchmarks/bench_adaptive.py --case one --seeds 20 --max-runs 16 --compromise expected,mean

Each seed's line ends with why its sequence stopped (converged, max_runs or, with
``--stop-unreachable``, unreachable).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from calibrate.adaptive import COMPROMISES, calibrate_adaptive  # noqa: E402

BOUNDS = {"X7": (0.1, 0.3), "X8": (0.01, 0.09)}
TARGETS = {"repose": (34.70, 0.49, 10), "accumulation": (29.05, 0.32, 10)}
OPTIMUM = {"X7": 0.18, "X8": 0.04}


def truth(x7, x8):
    """The noise-free stand-in: both targets met at (0.18, 0.04), gradients independent."""
    a, b = x7 - 0.18, x8 - 0.04
    repose = 34.70 + 45.0 * a + 60.0 * b - 150.0 * a ** 2 + 2.0 * np.sin(25.0 * b)
    accumulation = 29.05 + 20.0 * a + 150.0 * b + 800.0 * a * b + 1.5 * (np.exp(12.0 * a) - 1 - 12.0 * a)
    return repose, accumulation


BOUNDS_ONE = {"A": (0.15, 0.35), "B": (0.2, 0.4), "C": (0.05, 0.25)}
TARGETS_ONE = {"angle": (24.92, 0.5, 10)}


def truth_one(A, B, C):
    """The one-response stand-in: rises with B and C, falls with A, curved in B and C; 24.92
    deg on a surface through the box."""
    return (18.0 + 10.0 * (B - 0.2) / 0.2 + 6.0 * (C - 0.05) / 0.2 - 2.0 * (A - 0.15) / 0.2
            + 3.0 * np.sin(6.0 * B) * (C - 0.15) / 0.1)


def worst_error_one(p) -> float:
    return 100.0 * abs(truth_one(p["A"], p["B"], p["C"]) - 24.92) / 24.92


def make_simulate_one(noise: float):
    def simulate(params, seed):
        rng = np.random.default_rng(seed)
        y = truth_one(params["A"], params["B"], params["C"])
        return {"angle": float(y + noise * rng.standard_normal())}
    return simulate


def worst_error(p) -> float:
    r, a = truth(p["X7"], p["X8"])
    return 100.0 * max(abs(r - 34.70) / 34.70, abs(a - 29.05) / 29.05)


def distance(p) -> float:
    return float(np.hypot((p["X7"] - OPTIMUM["X7"]) / 0.2, (p["X8"] - OPTIMUM["X8"]) / 0.08))


def make_simulate(noise: float):
    def simulate(params, seed):
        rng = np.random.default_rng(seed)
        r, a = truth(params["X7"], params["X8"])
        return {"repose": float(r + noise * rng.standard_normal()),
                "accumulation": float(a + noise * rng.standard_normal())}
    return simulate


def rsm_workflow(simulate, seed: int):
    from calibrate import objectives as O
    from calibrate.design import central_composite
    from calibrate.objectives import fit_surrogate
    from calibrate.optimize import optimize

    design = central_composite({"X7": (0.13, 0.27), "X8": (0.02, 0.08)}, alpha="rotatable",
                               center=5)
    seeds = [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(seed).spawn(len(design))]
    rows = []
    for (_, x), s in zip(design.iterrows(), seeds):
        p = {"X7": float(x["X7"]), "X8": float(x["X8"])}
        rows.append({**p, **simulate(p, s)})
    df = pd.DataFrame(rows)
    model = fit_surrogate(df, ["X7", "X8"], ["repose", "accumulation"], "quadratic", "quadratic")
    res = optimize(model, ["X7", "X8"], ["repose", "accumulation"],
                   [O.target("repose", 34.70), O.target("accumulation", 29.05)], dict(BOUNDS),
                   population=100, generations=100, seed=seed, compromise="minimax")
    return {f: float(res.chosen[f]) for f in ("X7", "X8")}, len(df)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--noise", type=float, default=1.0, help="noise sd of each response (deg)")
    ap.add_argument("--max-runs", type=int, default=10)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--case", choices=("two", "one"), default="two",
                    help="two responses of X7, X8 (default) or one response of A, B, C")
    ap.add_argument("--compromise", default="expected",
                    help="comma-separated: the adaptive method's compromise(s), expected and/or mean")
    ap.add_argument("--stop-unreachable", action="store_true",
                    help="the adaptive method also ends as out of reach when its models' 95 %% "
                    "bands exclude the targets everywhere (a study's on_unreachable: stop); on "
                    "these stand-ins, which reach their targets, it should never do so")
    args = ap.parse_args(argv)
    comps = [c.strip() for c in args.compromise.split(",") if c.strip()]
    if args.seeds < 1 or args.max_runs < 4 or args.batch < 1 or not args.noise >= 0:
        ap.error("--seeds >= 1, --max-runs >= 4, --batch >= 1, --noise >= 0")
    if not comps or any(c not in COMPROMISES for c in comps):
        ap.error("--compromise: expected and/or mean, comma-separated")
    if args.case == "two":
        simulate, bounds, targets, err = make_simulate(args.noise), BOUNDS, TARGETS, worst_error
    else:
        simulate, bounds, targets, err = (make_simulate_one(args.noise), BOUNDS_ONE, TARGETS_ONE,
                                          worst_error_one)
    rows = []
    for seed in range(args.seeds):
        line = []
        if args.case == "two":
            t0 = time.perf_counter()
            chosen, n = rsm_workflow(simulate, seed)
            rows.append({"method": "rsm (CCD 13 + quadratic + NSGA-II)", "seed": seed, "runs": n,
                         "worst_error_pct": err(chosen), "distance": distance(chosen),
                         "seconds": time.perf_counter() - t0})
            line.append(f"rsm {rows[-1]['worst_error_pct']:.2f} % ({n} runs)")
        for comp in comps:
            t0 = time.perf_counter()
            res = calibrate_adaptive(simulate, bounds, targets, max_runs=args.max_runs,
                                     batch=args.batch, seed=seed, compromise=comp,
                                     stop_unreachable=args.stop_unreachable)
            rows.append({"method": f"adaptive, compromise {comp} (<= {args.max_runs} runs, "
                         f"batch {args.batch})", "seed": seed, "runs": res.n_runs,
                         "worst_error_pct": err(res.chosen),
                         "distance": distance(res.chosen) if args.case == "two" else np.nan,
                         "seconds": time.perf_counter() - t0})
            line.append(f"adaptive {comp} {rows[-1]['worst_error_pct']:.2f} % ({res.n_runs} "
                        f"runs, {res.stopped})")
        print(f"seed {seed}: " + ", ".join(line), flush=True)
    df = pd.DataFrame(rows)
    where = ("true optimum X7 = 0.18, X8 = 0.04" if args.case == "two"
             else "one response of A, B, C, the target met on a surface")
    print(f"\n# stand-in ({args.case}): noise sd {args.noise:g} deg, {where}; medians over "
          f"{args.seeds} seeds, and the share of seeds truly within 1 % and 2 %")
    g = df.groupby("method", sort=False)
    table = g[["runs", "worst_error_pct", "distance", "seconds"]].median()
    table["mean_error_pct"] = g["worst_error_pct"].mean()
    table["max_error_pct"] = g["worst_error_pct"].max()
    table["within_1pct"] = g["worst_error_pct"].apply(lambda e: float((e <= 1.0).mean()))
    table["within_2pct"] = g["worst_error_pct"].apply(lambda e: float((e <= 2.0).mean()))
    print(table.round(3).to_string())


if __name__ == "__main__":
    main()
