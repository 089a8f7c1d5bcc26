#!/usr/bin/env python3
"""DEM runs to a verified calibration on a real lab test, adaptive against response surface.

The lab test is the free drop of Study A (dem/labtests/drop.py: one seed-volume sphere dropped
from 150 mm onto steel, restitution e = sqrt(h/H) against the lab's 0.46 +/- 0.037, n 10),
calibrated over the seed-steel restitution parameter (0.35..0.60) and friction (0.40..0.60):

* ``studies/drop_restitution.yaml``: rotatable central composite (13 runs), reduced
  quadratic, NSGA-II, 5 verification runs;
* ``studies/drop_restitution_adaptive.yaml``: the adaptive stage (6 space-filling runs, then
  rounds of 2, at most 12), the same 5 verification runs.

Both run here from an empty results folder with ``--seeds`` master seeds each (the study's
seed and the next ones); printed: DEM runs per study, whether it verified, the chosen
restitution parameter and the verification's relative error.

    .venv/bin/python benchmarks/bench_adaptive_drop.py --seeds 3
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import pandas as pd  # noqa: E402

from calibrate.pipeline import run_study  # noqa: E402
from calibrate.study import load_study  # noqa: E402
from calibrate.summary import summary_document  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STUDIES = {"response surface": ROOT / "studies" / "drop_restitution.yaml",
           "adaptive": ROOT / "studies" / "drop_restitution_adaptive.yaml"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.workers < 1:
        ap.error("--seeds and --workers: 1 or more")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.seeds):
            for method, path in STUDIES.items():
                study = load_study(path)
                study = dataclasses.replace(study, seed=study.seed + k,
                                            output=Path(tmp) / f"{method.replace(' ', '_')}_{k}")
                t0 = time.perf_counter()
                out = run_study(study, workers=args.workers, progress="quiet")
                doc = summary_document(study, out)
                v = doc["verification"][0] if doc["verification"] else {}
                runs = sum(doc["runs"].values())
                rows.append({"method": method, "master seed": study.seed, "DEM runs": runs,
                             "design runs": runs - doc["runs"].get("verification", 0),
                             "verified": doc["verified"],
                             "e_sw": doc["chosen"].get("e_sw", {}).get("value"),
                             "rel. error %": v.get("relative_error_pct"),
                             "wall s": round(time.perf_counter() - t0, 1)})
                print(rows[-1], flush=True)
    df = pd.DataFrame(rows)
    print("\n# drop test (Study A's restitution 0.46), DEM runs to a verified calibration")
    print(df.to_string(index=False))
    print("\nmedians:")
    print(df.groupby("method", sort=False)[["DEM runs", "design runs", "rel. error %", "wall s"]]
          .median().to_string())


if __name__ == "__main__":
    main()
