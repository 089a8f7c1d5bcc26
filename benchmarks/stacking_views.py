"""Re-measure the stacking-angle piles a study stored (cylinder lift) with other side views:
does the run-to-run spread come from the four views, or from the piles themselves?

Reads every stored run of OUTDIR (``--stage`` to pick one stage) whose snapshot holds the
cylinder lift's spheres (``positions``/``radii``, or ``cylinder_lift.positions`` in a study of
several lab tests), and measures each pile as the lab test does (a cone about the cylinder
axis, flank windows without 15 % at apex and toe) with 4 views at the test's pixel, 36 views,
and 36 views at half the pixel.  Prints a line a run and the mean and sd over the runs of a
stage for each way.

    .venv/bin/python benchmarks/stacking_views.py results/quickstart
    .venv/bin/python benchmarks/stacking_views.py results/quickstart/runs/.discarded/STAGE-STAMP --flat
"""
from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import h5py
import numpy as np

WAYS = (("4 views", (0.0, 45.0, 90.0, 135.0), 1.0), ("36 views", tuple(np.arange(0.0, 180.0, 5.0)), 1.0),
        ("36 views, half pixel", tuple(np.arange(0.0, 180.0, 5.0)), 0.5))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("outdir", help="a study's output folder (or, with --flat, a folder of run files)")
    ap.add_argument("--stage", help="only this stage's runs")
    ap.add_argument("--flat", action="store_true", help="OUTDIR holds the .h5 run files itself")
    ap.add_argument("--pixel", type=float, default=3.0e-4, help="the test's pixel size, m")
    args = ap.parse_args(argv)

    from dem.labtests.measure import measure_pile_angle

    root = Path(args.outdir)
    files = sorted(root.glob("*.h5")) if args.flat else sorted((root / "runs").glob("*/*.h5"))
    by_stage: dict = {}
    for f in files:
        stage = root.name if args.flat else f.parent.name
        if args.stage and stage != args.stage:
            continue
        with h5py.File(f, "r") as h:
            if "snapshot" not in h:
                continue
            snap = h["snapshot"]
            key = "cylinder_lift.positions" if "cylinder_lift.positions" in snap else "positions"
            if key not in snap:
                continue
            P = snap[key][()]
            R = snap[key.replace("positions", "radii")][()]
        angles = []
        for _, az, px in WAYS:
            r = measure_pile_angle(P, R, pixel_size=args.pixel * px, azimuths=az,
                                   axis_center=(0.0, 0.0), apex_exclude=0.15, toe_exclude=0.15,
                                   floor_z=0.0, kind="cone")
            angles.append(float(r.angle))
        by_stage.setdefault(stage, []).append(angles)
        print(f"{stage} {f.name[:7]}: " + ", ".join(f"{w[0]} {a:.2f}" for w, a in zip(WAYS, angles)),
              flush=True)
    for stage, rows in by_stage.items():
        if len(rows) < 2:
            continue
        cols = list(zip(*rows))
        print(f"{stage}, {len(rows)} runs: " + "; ".join(
            f"{w[0]} mean {statistics.mean(c):.2f} sd {statistics.stdev(c):.2f}"
            for w, c in zip(WAYS, cols)))


if __name__ == "__main__":
    main()
