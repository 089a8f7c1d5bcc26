#!/usr/bin/env python3
"""Wall time of the virtual lab tests at full scale and at reduced fidelity.

For each case it prints: seeds, spheres, time step, simulated time, steps, wall time of the
whole run (placement, simulation, measurement, images), engine time, sphere-steps per second
of the engine, the responses, and the target it is held to on the 2-core machine:

* cylinder_lift full (Study A: 100 g, five-sphere seeds): < 3 min
* seed_box full (Study B: 5,272 five-sphere seeds): < 8 min
* either test at fidelity="reduced": < 20 s

A warm-up run of a tiny configuration of each test loads (or compiles) the kernels first,
so no case pays for compilation (the seed-box warm-up is too small to build a pile and says
so; it only loads the kernels).  The machine is shared: run it when it is quiet, and compare
figures from the same run only.  ``--threads 2`` uses both cores; on a busy machine use
``--threads 1`` (OpenMP threads spin: the reduced cylinder lift took 109 s on 2 threads
against 10 s on 1 thread under a load average of 4).

Command lines (from the repository root)::

    .venv/bin/python benchmarks/bench_labtests.py                       # reduced, then full (~30 min,
                                                                        # 27 of them Study B full)
    .venv/bin/python benchmarks/bench_labtests.py --fidelity reduced    # the reduced presets only
    .venv/bin/python benchmarks/bench_labtests.py --fidelity small --tests seed_box   # trend device
    .venv/bin/python benchmarks/bench_labtests.py --tests cylinder_lift --fidelity full --threads 2
    .venv/bin/python benchmarks/bench_labtests.py --tests seed_box --fidelity reduced --threads 1 \
        --skin 0.5,1,1.5       # the Verlet skin: same responses, fewer list rebuilds
    .venv/bin/python benchmarks/bench_labtests.py --tests seed_box --fidelity full --threads 2 \
        --set shear_modulus_scale=0.1 --skin 1,2   # a reduction's time
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numba  # noqa: E402

from dem.errors import DemInputError  # noqa: E402
from dem.labtests import CylinderLift, SeedBox  # noqa: E402
from dem.labtests import cylinder_lift, seed_box  # noqa: E402
from seed_box_devices import parse_settings  # noqa: E402  (this folder is on the path as the script's)

TESTS = {"cylinder_lift": CylinderLift, "seed_box": SeedBox}
PRESETS = {"cylinder_lift": cylinder_lift.PRESETS, "seed_box": seed_box.PRESETS}
TARGET_S = {("cylinder_lift", "full"): 180.0, ("seed_box", "full"): 480.0,
            ("cylinder_lift", "reduced"): 20.0, ("seed_box", "reduced"): 20.0}
WARMUP = {"cylinder_lift": dict(n_spheres=3, seed_mass=0.004, shear_modulus_scale=0.1,
                                fill_time_cap=0.2, pile_time_cap=0.1),
          "seed_box": dict(n_spheres=3, count_scale=0.25, n_seeds=400, shear_modulus_scale=0.1,
                           fill_time_cap=0.1, flow_time_cap=0.2, min_flow_time=0.1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tests", default="cylinder_lift,seed_box")
    ap.add_argument("--fidelity", default="reduced,full")
    ap.add_argument("--threads", type=int, default=None,
                    help="Numba threads (default: Numba's, i.e. all cores)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-warmup", action="store_true")
    ap.add_argument("--skin", default=None,
                    help="skin_factor values to compare, comma separated (default: the test's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a setting over the preset (SI), e.g. shear_modulus_scale=0.1; "
                    "repeatable")
    args = ap.parse_args(argv)
    over = parse_settings(args.set)
    names = [t.strip() for t in args.tests.split(",") if t.strip()]
    fids = [f.strip() for f in args.fidelity.split(",") if f.strip()]
    for name in names:
        if name not in TESTS:
            ap.error(f"--tests: {name!r} is not one of: {', '.join(TESTS)}")
    for fid in fids:
        if not any(fid in PRESETS[n] for n in names):
            ap.error(f"--fidelity: {fid!r} is not a preset of {', '.join(names)}; presets: "
                     + ", ".join(sorted({p for n in names for p in PRESETS[n]})))
    threads = args.threads or numba.get_num_threads()
    if over:
        print(f"# settings over the presets: {over}")
    print(f"# bench_labtests: {platform.node()} {os.cpu_count()} cores, numba {numba.__version__} "
          f"({numba.config.THREADING_LAYER}), threads {threads}, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if not args.no_warmup:
        for name in names:
            t0 = time.perf_counter()
            try:
                TESTS[name](threads=threads, **WARMUP[name]).run({}, seed=0)
            except Exception as exc:      # a warm-up that measures nothing may fail to find a pile
                print(f"# warm-up {name}: {type(exc).__name__}: {exc}")
            print(f"# warm-up {name} (kernel load or compile): {time.perf_counter() - t0:.1f} s")
    skins = [None] if args.skin is None else [float(x) for x in args.skin.split(",")]
    head = (f"{'test':<14} {'fidelity':<8} {'skin':>4} {'seeds':>6} {'sph/seed':>8} {'spheres':>7} "
            f"{'dt (s)':>9} {'sim (s)':>7} {'steps':>7} {'wall (s)':>8} {'engine':>7} {'sph-steps/s':>11} "
            f"{'target':>7}  responses")
    print(head)
    print("-" * len(head))
    rows = []
    for fid, name, skin in [(f, n, k) for f in fids for n in names for k in skins]:
        if fid not in PRESETS[name]:
            continue                          # e.g. "small": a seed-box preset only
        extra = {**over, **({} if skin is None else {"skin_factor": skin})}
        try:
            test = TESTS[name](fidelity=fid, threads=threads, **extra)
        except DemInputError as exc:
            raise SystemExit(f"bench_labtests: {exc}") from None
        res = test.run({}, seed=args.seed)
        i = res.info
        target = TARGET_S.get((name, fid))       # the small seed box has no target
        ok = "-" if target is None else ("ok" if i["wall_seconds"] < target else "MISS")
        resp = ", ".join(f"{k} {v:.2f}" for k, v in res.responses.items())
        line = (f"{name:<14} {fid:<8} {test.settings['skin_factor']:>4.2g} {int(i['n_seeds']):>6} "
                f"{int(i['spheres_per_seed']):>8} {int(i['n_spheres_total']):>7} "
                f"{i['time_step']:>9.3g} {i['sim_time']:>7.3f} {int(i['steps']):>7} "
                f"{i['wall_seconds']:>8.1f} {i['engine_seconds']:>7.1f} "
                f"{i['sphere_steps_per_second']:>11.3g} {ok:>4} "
                f"{'none' if target is None else f'<{target:g}s':>5}  {resp}")
        print(line, flush=True)
        if res.failure:
            print(f"    FAILED (not data): {res.failure}", flush=True)
        phases = {k: v for k, v in i.items() if k.endswith("_time") and k != "sim_time"}
        print("    phases (simulated s): " + ", ".join(f"{k} {v:.3f}" for k, v in phases.items())
              + "; " + ", ".join(f"{k} {i[k]:.4g}" for k in
                                 ("list_rebuilds", "fill_height", "lift_distance", "pile_height",
                                  "seeds_on_disk", "seeds_in_box", "seeds_spilled", "fill_settled",
                                  "pile_settled", "flow_stopped") if k in i))
        rows.append((name, fid, i["wall_seconds"], target))
    print(f"# load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return rows


if __name__ == "__main__":
    main()
