"""Time NSGA-II (population 200, 600 generations, as in the source) on fitted surrogates.

Prints, for each case, the wall time of :func:`calibrate.optimize.optimize` (the whole run:
NSGA-II with every generation's population predicted in one vectorised call of the
surrogate, plus building the result table and choosing the compromise), the number of
evaluations, the Pareto set's size and the compromise.  Target: under 10 s per case.

Cases
- two responses, quadratic response surface;
- two responses, Gaussian process (scikit-learn, Matern 2.5, one GP per response);
- baseline: the same NSGA-II on an analytic two-objective problem (no surrogate), the part
  of the time that is pymoo's own;
- Study A's one-response target set (the published Box-Behnken angle table, target
  24.92 deg, F fixed): the tolerance-set search of the same machinery.

The two-response table is SYNTHETIC: the source published no central-composite table for
Study B, so the 13 runs of its rotatable design (SPEC: X7 = 0.1, 0.13, 0.2, 0.27, 0.3 and
X8 = 0.01, 0.02, 0.05, 0.08, 0.09; 5 centre points) are filled from two known smooth
functions chosen to give angles near the measured ones (repose 34.70 deg, accumulation
29.05 deg) that no single point meets together (the repose angle peaks at 34.5 deg inside
the box), so the front is a real trade-off; the objectives are the relative errors RERA and
REAA.

    .venv/bin/python benchmarks/bench_nsga.py [--pop 200] [--gen 600] [--seed 0] [--reps 1]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from calibrate.analysis import read_runs  # noqa: E402
from calibrate.objectives import fit_surrogate, target  # noqa: E402
from calibrate.optimize import optimize  # noqa: E402

X7 = {-2: 0.1, -1: 0.13, 0: 0.2, 1: 0.27, 2: 0.3}   # coded -1.4142 (written -2) .. +1.4142
X8 = {-2: 0.01, -1: 0.02, 0: 0.05, 1: 0.08, 2: 0.09}


def synthetic_ccd() -> pd.DataFrame:
    """Rotatable CCD on X7, X8 with two known responses (deg); see the module doc."""
    c = [(-1, -1), (1, -1), (-1, 1), (1, 1), (-2, 0), (2, 0), (0, -2), (0, 2)] + [(0, 0)] * 5
    df = pd.DataFrame({"X7": [X7[a] for a, _ in c], "X8": [X8[b] for _, b in c]})
    df["repose"] = 34.5 - 150 * (df.X7 - 0.24) ** 2 - 1500 * (df.X8 - 0.06) ** 2
    df["accumulation"] = 24 + 15 * df.X7 + 50 * df.X8 + 2 * np.sin(20 * df.X8)
    return df


def timed(label, fn, reps):
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    best = min(times)
    print(f"{label:<46s} {best:7.2f} s" + (f"  (best of {reps}: "
          + ", ".join(f"{t:.2f}" for t in times) + ")" if reps > 1 else ""), flush=True)
    return out, best


def describe(res):
    ch = res.chosen
    free = ", ".join(f"{f} = {ch[f]:.4g}" for f in res.free)
    objs = ", ".join(f"{c} = {ch[c]:.3g}" for c in res.objective_columns)
    return (f"    {res.n_eval} evaluations, {len(res.pareto)} points; chosen ({res.rule}): "
            f"{free}; {objs}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pop", type=int, default=200)
    ap.add_argument("--gen", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=1, help="repeat each case, report the best")
    a = ap.parse_args(argv)
    from sklearn.exceptions import ConvergenceWarning

    # the GP's hyperparameter optimizer warns on 13 noise-free runs (noise level at its lower
    # bound); the fit is only there to be timed against
    warnings.filterwarnings("ignore", category=ConvergenceWarning)

    print(f"NSGA-II population {a.pop}, {a.gen} generations, seed {a.seed}; "
          f"{os.cpu_count()} CPUs; one process")
    df = synthetic_ccd()
    factors, responses = ["X7", "X8"], ["repose", "accumulation"]
    objectives = [target("repose", 34.70), target("accumulation", 29.05)]
    bounds = {"X7": (0.1, 0.3), "X8": (0.01, 0.09)}
    quad = fit_surrogate(df, factors, responses, "quadratic")
    t0 = time.perf_counter()
    gp = fit_surrogate(df, factors, responses, "gp", seed=a.seed)
    print(f"(GP fit, 2 responses, 13 runs: {time.perf_counter() - t0:.2f} s, not counted)")

    results = {}
    for name, model in (("quadratic", quad), ("gp", gp)):
        res, t = timed(f"two responses, {name} surrogate",
                       lambda m=model: optimize(m, factors, responses, objectives, bounds,
                                                population=a.pop, generations=a.gen, seed=a.seed), a.reps)
        print(describe(res))
        results[name] = t

    # baseline: pymoo's own cost on an analytic problem of the same shape
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    class Analytic(Problem):
        def __init__(self):
            super().__init__(n_var=2, n_obj=2, xl=0.0, xu=1.0)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = np.column_stack([((x - [0.3, 0.2]) ** 2).sum(1),
                                        ((x - [0.7, 0.9]) ** 2).sum(1)])

    timed("baseline: pymoo NSGA-II on an analytic problem",
          lambda: minimize(Analytic(), NSGA2(pop_size=a.pop), ("n_gen", a.gen), seed=a.seed),
          a.reps)

    data = read_runs(ROOT / "studies" / "data" / "studyA_bbd_angle.csv", ["A", "B", "F"],
                     ["angle"])
    angle = fit_surrogate(data, ["A", "B", "F"], ["angle"])
    res, _ = timed("Study A target set (1 response, quadratic)",
                   lambda: optimize(angle, ["A", "B", "F"], ["angle"], [target("angle", 24.92)],
                                    {"A": (0.2, 0.25), "B": (0.35, 0.4)}, fixed={"F": 5e6},
                                    population=a.pop, generations=a.gen, seed=a.seed, tolerance=1e-3), a.reps)
    print(describe(res))
    print(f"    A from {res.pareto.A.min():.4f} to {res.pareto.A.max():.4f}, "
          f"max |angle - 24.92| = {np.abs(res.pareto.angle - 24.92).max():.2e} deg")
    ok = all(t < 10 for t in results.values())
    print("target < 10 s per two-response case: " + ("met" if ok else "NOT met"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
