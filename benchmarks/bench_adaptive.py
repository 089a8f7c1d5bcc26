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

It prints, per method, the median over the seeds of the true worst relative error at the
chosen point (the noise-free stand-in, %), of the distance to the true optimum (unit cube of
the bounds) and of the runs used.

    .venv/bin/python benchmarks/bench_adaptive.py                  # 10 seeds, at most 10 runs
    .venv/bin/python benchmarks/bench_adaptive.py --seeds 3 --noise 0.5
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from calibrate.adaptive import calibrate_adaptive  # noqa: E402

BOUNDS = {"X7": (0.1, 0.3), "X8": (0.01, 0.09)}
TARGETS = {"repose": (34.70, 0.49, 10), "accumulation": (29.05, 0.32, 10)}
OPTIMUM = {"X7": 0.18, "X8": 0.04}


def truth(x7, x8):
    """The noise-free stand-in: both targets met at (0.18, 0.04), gradients independent."""
    a, b = x7 - 0.18, x8 - 0.04
    repose = 34.70 + 45.0 * a + 60.0 * b - 150.0 * a ** 2 + 2.0 * np.sin(25.0 * b)
    accumulation = 29.05 + 20.0 * a + 150.0 * b + 800.0 * a * b + 1.5 * (np.exp(12.0 * a) - 1 - 12.0 * a)
    return repose, accumulation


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
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.max_runs < 4 or args.batch < 1 or not args.noise >= 0:
        ap.error("--seeds >= 1, --max-runs >= 4, --batch >= 1, --noise >= 0")
    simulate = make_simulate(args.noise)
    rows = []
    for seed in range(args.seeds):
        t0 = time.perf_counter()
        chosen, n = rsm_workflow(simulate, seed)
        rows.append({"method": "rsm (CCD 13 + quadratic + NSGA-II)", "seed": seed, "runs": n,
                     "worst_error_pct": worst_error(chosen), "distance": distance(chosen),
                     "seconds": time.perf_counter() - t0})
        t0 = time.perf_counter()
        res = calibrate_adaptive(simulate, BOUNDS, TARGETS, max_runs=args.max_runs,
                                 batch=args.batch, seed=seed)
        rows.append({"method": f"adaptive (<= {args.max_runs} runs, batch {args.batch})",
                     "seed": seed, "runs": res.n_runs, "worst_error_pct": worst_error(res.chosen),
                     "distance": distance(res.chosen), "seconds": time.perf_counter() - t0})
        print(f"seed {seed}: rsm {rows[-2]['worst_error_pct']:.2f} % ({rows[-2]['runs']} runs), "
              f"adaptive {rows[-1]['worst_error_pct']:.2f} % ({rows[-1]['runs']} runs, {res.stopped})",
              flush=True)
    df = pd.DataFrame(rows)
    print(f"\n# stand-in: noise sd {args.noise:g} deg, true optimum X7 = 0.18, X8 = 0.04; "
          f"medians over {args.seeds} seeds")
    print(df.groupby("method", sort=False)[["runs", "worst_error_pct", "distance", "seconds"]]
          .median().round(3).to_string())


if __name__ == "__main__":
    main()
