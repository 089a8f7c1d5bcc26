#!/usr/bin/env python3
"""Do the virtual lab tests respond to friction as piles do?  A printed table.

Each test runs at a reduced fidelity (multi-sphere seeds; the cylinder lift at its
``reduced`` preset, the seed box at its ``full_device`` preset: Study B's box, disk and seed
count with the reduced seed box's seeds, see dem/labtests/seed_box.py; ``--fidelity small`` is the
quick alternative, whose short box loses the rolling-friction trend of the repose angle; ``--fidelity`` picks any preset) with one parameter
at a time set to three levels over Study B's screening ranges, the others at the test's
defaults:

* ``friction_seed_seed`` (X7, sliding friction seed-seed): 0.10, 0.30, 0.50
* ``rolling_friction_seed_seed`` (X8, rolling friction seed-seed): 0.01, 0.09, 0.17

with ``--reps`` replicates (seeds 1..reps, or from ``--first-seed``) per level; the table gives the mean and the sd
over replicates of every angle response, and whether the means rise monotonically (the
cylinder lift's stacking angle against rolling friction with the default 0.35 mm lever: whether
the levels differ by no more than chance, one-way ANOVA p > 0.05, as in the source).  A first
row of the cylinder lift checks the other end: frictionless one-sphere seeds (all sliding
and rolling friction 0), which must spread flat (< 5 deg).

Command lines (from the repository root)::

    .venv/bin/python benchmarks/labtest_trends.py --tests cylinder_lift --reps 3   # about 3 min
    .venv/bin/python benchmarks/labtest_trends.py --tests seed_box --reps 3 --threads 1 \
        --factors friction_seed_seed          # 9 runs of the full-size device, about 20 min
    .venv/bin/python benchmarks/labtest_trends.py --tests seed_box --fidelity small   # ~2.5 min
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402
from scipy.stats import f_oneway  # noqa: E402

from dem.labtests import CylinderLift, SeedBox  # noqa: E402
from dem.labtests import cylinder_lift, seed_box  # noqa: E402

TESTS = {"cylinder_lift": CylinderLift, "seed_box": SeedBox}
FIDELITY = {"cylinder_lift": "reduced", "seed_box": "full_device"}
PRESETS = {"cylinder_lift": cylinder_lift.PRESETS, "seed_box": seed_box.PRESETS}
LEVELS = {"friction_seed_seed": (0.10, 0.30, 0.50),
          "rolling_friction_seed_seed": (0.01, 0.09, 0.17)}
FRICTIONLESS = {"friction_seed_seed": 0.0, "rolling_friction_seed_seed": 0.0,
                "friction_seed_wall": 0.0, "rolling_friction_seed_wall": 0.0}


def angles(res):
    return {k: v for k, v in res.responses.items() if k.endswith("_angle")}


def flat_expected(test_name: str, factor: str, settings: dict) -> bool:
    """The one trend expected flat: the stacking angle against the seed-seed rolling friction
    when the torque's lever is Study A's element radius (docs/validation/seed-models.md)."""
    return (test_name == "cylinder_lift" and factor == "rolling_friction_seed_seed"
            and settings["rolling_model"] == "constant_torque_fixed")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tests", default="cylinder_lift,seed_box")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--first-seed", type=int, default=1, help="replicates use seeds first..first+reps-1")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--factors", default=",".join(LEVELS))
    ap.add_argument("--fidelity", default=None,
                    help="preset of every test (default: cylinder_lift reduced, seed_box small)")
    args = ap.parse_args(argv)
    names = [t.strip() for t in args.tests.split(",") if t.strip()]
    factors = [f.strip() for f in args.factors.split(",") if f.strip()]
    seeds = list(range(args.first_seed, args.first_seed + args.reps))
    all_ok = True
    t_all = time.perf_counter()
    bad = [f for f in factors if f not in LEVELS]
    if bad:
        ap.error(f"--factors: {', '.join(map(repr, bad))} not among: {', '.join(LEVELS)}")
    unknown = [n for n in names if n not in TESTS]
    if unknown:
        ap.error(f"--tests: {', '.join(map(repr, unknown))} not among: {', '.join(TESTS)}")
    fid = {n: args.fidelity or FIDELITY[n] for n in names}
    for n, f in fid.items():
        if f not in PRESETS[n]:
            ap.error(f"--fidelity: {f!r} is not a preset of {n} (presets: {', '.join(PRESETS[n])})")
    print(f"# labtest_trends: fidelity {', '.join(f'{n} {f}' for n, f in fid.items())}, "
          f"replicates {seeds}, threads {args.threads or 'default'}")
    print(f"{'test':<14} {'factor':<27} {'level':>6}  {'response':<20} {'mean':>7} {'sd':>6}  runs (deg)")
    for name in names:
        cls = TESTS[name]
        if name == "cylinder_lift":
            # the flat end: frictionless one-sphere seeds, measured 0.3 s after the lift (they
            # never stop spreading on the plate; later the layer breaks up in the side views)
            flat = cls(fidelity="reduced", n_spheres=1, threads=args.threads, pile_time_cap=0.3)
            r = flat.run(FRICTIONLESS, seed=1)
            for k, v in angles(r).items():
                ok = v < 5.0
                all_ok &= ok
                print(f"{name:<14} {'frictionless spheres':<27} {0:>6.2f}  {k:<20} {v:>7.2f} "
                      f"{'':>6}  {'< 5 deg: ok' if ok else '< 5 deg: FAILED'}", flush=True)
        test = cls(fidelity=fid[name], threads=args.threads)
        for factor in factors:
            means: dict[str, list] = {}
            samples: dict[str, list] = {}
            for level in LEVELS[factor]:
                results = [test.run({factor: level}, seed=s) for s in seeds]
                runs = [angles(r) for r in results]
                # how many runs ended by the kinetic-energy criterion (not at the time cap)
                ended = sum(int(r.info.get("pile_settled", r.info.get("flow_stopped", 0)))
                            for r in results)
                failed = sum(bool(r.failure) for r in results)   # e.g. the funnel arched
                # a failed run is not data: printed, left out of the level's mean and sd
                data = [rr for rr, r in zip(runs, results) if not r.failure]
                for k in runs[0]:
                    vals = np.array([rr[k] for rr in data])
                    shown = np.array([rr[k] for rr in runs])
                    means.setdefault(k, []).append(vals.mean() if len(vals) else float("nan"))
                    samples.setdefault(k, []).append(vals)
                    sd = vals.std(ddof=1) if len(vals) > 1 else float("nan")
                    mean = vals.mean() if len(vals) else float("nan")
                    print(f"{name:<14} {factor:<27} {level:>6.2f}  {k:<20} {mean:>7.2f} "
                          f"{sd:>6.2f}  "
                          + " ".join(f"{v:.2f}" + ("(failed)" if r.failure else "")
                                     for v, r in zip(shown, results)) + "  "
                          f"(settled {ended}/{len(results)}"
                          + (f", {failed} failed: not data" if failed else "") + ")", flush=True)
            for k, m in means.items():
                if flat_expected(name, factor, test.settings):
                    # the lever of Study A's 0.35 mm elements: the source found no effect of
                    # its rolling friction on the stacking angle (C: 0.05 deg over 0.13-0.26)
                    p = f_oneway(*samples[k]).pvalue \
                        if all(len(v) > 1 for v in samples[k]) else float("nan")
                    ok = bool(p > 0.05)
                    print(f"{name:<14} {factor:<27} {'':>6}  {k:<20} no significant effect, as "
                          f"in the source: {'yes' if ok else 'NO'} (one-way ANOVA p = {p:.3f}; "
                          f"{', '.join(f'{x:.2f}' for x in m)})", flush=True)
                else:
                    ok = bool(np.all(np.diff(m) > 0))
                    print(f"{name:<14} {factor:<27} {'':>6}  {k:<20} rises monotonically: "
                          f"{'yes' if ok else 'NO'} ({' < '.join(f'{x:.2f}' for x in m)})",
                          flush=True)
                all_ok &= ok
    print(f"# all checks {'passed' if all_ok else 'NOT passed'}; {time.perf_counter() - t_all:.0f} s")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
