#!/usr/bin/env python3
"""Wall time of one free-drop run (Study A's restitution test) once its kernel is loaded.

The drop test is the cheapest lab test and the one a restitution calibration repeats tens of
times; held to 2 s a run on the 2-core machine.  The first run loads (or compiles) the
kernel and is not counted.

    .venv/bin/python benchmarks/bench_drop.py --reps 5
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from dem.labtests import DropTest  # noqa: E402

TARGET_S = 2.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args(argv)
    t = DropTest()
    t0 = time.perf_counter()
    t.run({}, seed=0)
    print(f"first run (kernel load or compile): {time.perf_counter() - t0:.2f} s")
    times = []
    for k in range(args.reps):
        t0 = time.perf_counter()
        res = t.run({"restitution_seed_wall": 0.3}, seed=1 + k)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"drop runs: median {med:.3f} s, max {max(times):.3f} s over {args.reps} "
          f"(restitution {res.responses['restitution']:.4f}); target < {TARGET_S:g} s: "
          f"{'met' if max(times) < TARGET_S else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
