#!/usr/bin/env python3
"""Which reduced seed box can stand in for Study B's?  Both angles, run by run, per device.

Each device is a seed-box preset with overrides (the box, the fill, the disk and its rim,
the drop); every run uses the reduced seed box's fixed parameters (restitution seed-seed and
seed-wall 0.40, rolling friction seed-wall 0.25, static friction seed-wall 0.50 unless a
point gives it) and prints the repose angle, the accumulation angle (with its sd over the
side views), where the seeds ended (box, disk, spilled), whether the flow stopped and when,
and the wall time.  One thread per run: two of these side by side share 2 cores.

Points are ``X7,X8`` or ``X7,X8,X4`` (static friction seed-seed, rolling friction
seed-seed, static friction seed-wall), separated by ``;``.

Command lines (from the repository root), as docs/validation/quickstart-device.md used them::

    .venv/bin/python benchmarks/seed_box_devices.py --device small_disk62 \
        --points "0.1,0.09;0.3,0.01;0.2,0.05;0.3,0.09;0.5,0.09"
    .venv/bin/python benchmarks/seed_box_devices.py --device medium \
        --points "0.35,0.09,0.25" --seeds 1,2,3,4,5
    .venv/bin/python benchmarks/seed_box_devices.py --device medium --set n_spheres=5 \
        --set rolling_model=constant_torque_fixed --points "0.1,0.09" --seeds 1,2
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402

from dem.errors import DemInputError  # noqa: E402
from dem.labtests import SeedBox  # noqa: E402
from dem.labtests.seed_box import PRESETS  # noqa: E402

FIXED = {"restitution_seed_seed": 0.40, "restitution_seed_wall": 0.40,
         "friction_seed_wall": 0.50, "rolling_friction_seed_wall": 0.25}
# (preset, overrides): the source's disk is 62 mm with a 20 mm rim; ours are the reductions
DEVICES = {
    "reduced": ("reduced", {}),
    "small": ("small", {}),
    "small_disk62": ("small", {"disk_diameter": 0.062, "rim_height": 0.020}),
    "small_disk62_drop45": ("small", {"disk_diameter": 0.062, "rim_height": 0.020,
                                      "drop_height": 0.045}),
    "small_disk50": ("small", {"disk_diameter": 0.050, "rim_height": 0.020}),
    "small_disk40": ("small", {"disk_diameter": 0.040, "rim_height": 0.020}),
    "medium": ("small", {"disk_diameter": 0.062, "rim_height": 0.020, "box_length": 0.100,
                         "fill_height": 0.080}),
    "full_device": ("full_device", {}),
}


def parse_points(text):
    pts = []
    for chunk in text.split(";"):
        vals = [float(v) for v in chunk.split(",") if v.strip()]
        if len(vals) not in (2, 3):
            raise SystemExit(f"--points: {chunk!r} is not X7,X8 or X7,X8,X4")
        pts.append(vals)
    return pts


def parse_settings(items):
    """``KEY=VALUE`` pairs; a value is a number where it reads as one."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set: {item!r} is not KEY=VALUE")
        try:
            out[key] = int(value)
        except ValueError:
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="medium", choices=sorted(DEVICES))
    ap.add_argument("--points", default="0.1,0.09;0.3,0.09")
    ap.add_argument("--seeds", default="1", help="comma-separated replicate seeds")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a seed-box setting over the device's, e.g. n_spheres=5 or "
                    "rolling_model=constant_torque_fixed (repeatable)")
    args = ap.parse_args(argv)
    preset, over = DEVICES[args.device]
    over = {**over, **parse_settings(args.set)}
    try:
        box = SeedBox(fidelity={**PRESETS[preset], **over, "threads": args.threads})
    except DemInputError as exc:
        raise SystemExit(f"seed_box_devices: {exc}") from None
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"# seed_box_devices: device {args.device} = preset {preset} + {over}; "
          f"{box.n_seeds} seeds; fixed {FIXED}")
    print(f"{'X7':>5} {'X8':>5} {'X4':>5} {'seed':>4} {'repose':>7} {'accum':>7} {'acc_sd':>6} "
          f"{'box':>5} {'disk':>5} {'spill':>5} {'stop':>4} {'t_flow':>6} {'wall_s':>6}")
    for p in parse_points(args.points):
        x7, x8 = p[:2]
        x4 = p[2] if len(p) > 2 else FIXED["friction_seed_wall"]
        rep, acc = [], []
        for sd in seeds:
            t = time.perf_counter()
            res = box.run({**FIXED, "friction_seed_wall": x4, "friction_seed_seed": x7,
                           "rolling_friction_seed_seed": x8}, seed=sd)
            r, i = res.responses, res.info
            rep.append(r["repose_angle"])
            acc.append(r["accumulation_angle"])
            print(f"{x7:>5.3f} {x8:>5.3f} {x4:>5.2f} {sd:>4d} {r['repose_angle']:>7.2f} "
                  f"{r['accumulation_angle']:>7.2f} {r['accumulation_angle_sd']:>6.2f} "
                  f"{i['seeds_in_box']:>5.0f} {i['seeds_on_disk']:>5.0f} {i['seeds_spilled']:>5.0f} "
                  f"{i['flow_stopped']:>4.0f} {i['flow_time']:>6.2f} {time.perf_counter() - t:>6.1f}",
                  flush=True)
            if res.failure:
                print(f"#   FAILED (not data): {res.failure}", flush=True)
        if len(seeds) > 1:
            print(f"# mean / sd over {len(seeds)} seeds: repose {np.mean(rep):.2f} / "
                  f"{np.std(rep, ddof=1):.2f}, accumulation {np.mean(acc):.2f} / "
                  f"{np.std(acc, ddof=1):.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
