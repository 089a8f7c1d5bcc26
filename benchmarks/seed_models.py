"""Seed-model fidelity of the cylinder lift (Study A): the stacking angle against the rolling
friction's lever, the spheres per seed and the seed's volume, and at the source's published
design points.  Prints one row per run and appends it to a CSV, so an interrupted experiment
resumes without repeating a run (rows already in the CSV are skipped).

    .venv/bin/python benchmarks/seed_models.py levers  --seeds 1,2 --jobs 2
    .venv/bin/python benchmarks/seed_models.py bbd     --law constant_torque_member --jobs 2
    .venv/bin/python benchmarks/seed_models.py ascent  --law constant_torque_fixed --seeds 1
    .venv/bin/python benchmarks/seed_models.py spheres --law constant_torque_member --n 2,5,10
    .venv/bin/python benchmarks/seed_models.py volume  --law constant_torque_member
    .venv/bin/python benchmarks/seed_models.py table   # the tables of docs/validation/seed-models.md
    .venv/bin/python benchmarks/seed_models.py figures # its figures, beside the CSV

Each run is the full-scale test (100 g, ``CylinderLift(fidelity="full")``) on one thread; the
jobs run in parallel processes.  The published points (``studies/data/studyA_bbd_angle.csv``,
the steepest-ascent path and the optimum of docs/sources.md) vary A (seed-seed restitution),
B (sliding friction) and F (bond normal strength of the source's bonded seed, which a rigid
seed does not have: rows that differ only in F are the same run here).  The source gives no
rolling friction for those runs; its optimum's 0.195 (the middle of its range) is used.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CSV = ROOT / "docs" / "validation" / "seed-models" / "runs.csv"
BBD_CSV = ROOT / "studies" / "data" / "studyA_bbd_angle.csv"
FIELDS = ["experiment", "law", "n_spheres", "volume", "A", "B", "C", "seed", "stacking_angle",
          "stacking_angle_sd", "n_seeds", "settled", "wall_s", "source_angle"]
# the source's optimum and its DEM angle there (docs/sources.md, Study A)
OPTIMUM = (0.207, 0.388)
OPTIMUM_ANGLE = 25.1
# the source's steepest-ascent path on A, B (and F): (A, B, its DEM angle), docs/sources.md
ASCENT = [(0.1, 0.2, 18.92), (0.2, 0.3, 21.27), (0.3, 0.4, 26.09), (0.4, 0.5, 30.40),
          (0.5, 0.6, 36.18)]
C_DEFAULT = 0.195
# the source's seed volume formula against the ellipsoid of its axes (docs/sources.md)
L, W, T = 9.32e-3, 5.00e-3, 4.57e-3
V_FORMULA = 75.13e-9


def _ellipsoid_volume():
    return math.pi * L * W * T / 6.0


def bbd_points():
    """(A, B, source angle) of the source's Box-Behnken runs; rows equal in A and B averaged
    (they differ only in F, which a rigid seed lacks)."""
    rows = {}
    with open(BBD_CSV) as f:
        for r in csv.DictReader(line for line in f if not line.startswith("#")):
            rows.setdefault((float(r["A"]), float(r["B"])), []).append(float(r["angle"]))
    return [(a, b, sum(v) / len(v)) for (a, b), v in sorted(rows.items())]


def run_case(case: dict) -> dict:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from dem.labtests.cylinder_lift import CylinderLift   # before numba's threads: its layer
    import numba

    numba.set_num_threads(1)

    settings = {"n_spheres": int(case["n_spheres"]), "rolling_model": case["law"], "threads": 1}
    if case["volume"] == "formula":
        k = (V_FORMULA / _ellipsoid_volume()) ** (1.0 / 3.0)
        settings.update(seed_length=L * k, seed_width=W * k, seed_thickness=T * k)
    test = CylinderLift(fidelity="full", **settings)
    params = {"restitution_seed_seed": float(case["A"]), "friction_seed_seed": float(case["B"]),
              "rolling_friction_seed_seed": float(case["C"])}
    t0 = time.perf_counter()
    res = test.run(params, seed=int(case["seed"]))
    out = dict(case)
    out.update(stacking_angle=round(res.responses["stacking_angle"], 3),
               stacking_angle_sd=round(res.responses["stacking_angle_sd"], 3),
               n_seeds=int(res.info.get("n_seeds", 0)),
               settled=int(res.info.get("pile_settled", res.info.get("settled", 1))),
               wall_s=round(time.perf_counter() - t0, 1))
    return out


def _key(row):
    """A run is its case and seed: one asked for by two experiments is run once."""
    return tuple(str(row[k]) for k in ("law", "n_spheres", "volume", "A", "B", "C", "seed"))


def _done(path):
    if not path.exists():
        return {}
    with open(path) as f:
        return {_key(r): r for r in csv.DictReader(f)}


def cases(args):
    seeds = [int(s) for s in args.seeds.split(",")]
    out = []

    def add(exp, law, n, vol, a, b, c, src=""):
        for s in seeds:
            out.append(dict(experiment=exp, law=law, n_spheres=n, volume=vol, A=a, B=b, C=c,
                            seed=s, source_angle=src))

    if args.experiment == "levers":
        for law in args.laws.split(","):
            add("levers", law, 5, "ellipsoid", *OPTIMUM, C_DEFAULT, OPTIMUM_ANGLE)
    elif args.experiment == "bbd":
        for a, b, src in bbd_points():
            add("bbd", args.law, args.n_spheres, args.volume, a, b, C_DEFAULT, round(src, 3))
    elif args.experiment == "ascent":
        for a, b, src in ASCENT:
            add("ascent", args.law, args.n_spheres, args.volume, a, b, C_DEFAULT, src)
    elif args.experiment == "spheres":
        for n in [int(x) for x in args.n.split(",")]:
            add("spheres", args.law, n, "ellipsoid", *OPTIMUM, C_DEFAULT, OPTIMUM_ANGLE)
    elif args.experiment == "volume":
        for vol in ("ellipsoid", "formula"):
            add("volume", args.law, args.n_spheres, vol, *OPTIMUM, C_DEFAULT, OPTIMUM_ANGLE)
    elif args.experiment == "rolling":
        for c in [float(x) for x in args.c.split(",")]:
            add("rolling", args.law, args.n_spheres, "ellipsoid", *OPTIMUM, c, "")
    return out


def table(path):
    """Mean, sd and count of the stacking angle per case (seeds pooled; a case run by two
    experiments, e.g. the 5-sphere seed at the optimum, is one case), then each seed model
    against the source's DEM at its Box-Behnken and steepest-ascent points."""
    import statistics

    groups, sources, seen = {}, {}, set()
    for r in _done(path).values():
        k = (r["law"], r["n_spheres"], r["volume"], r["A"], r["B"], r["C"])
        if r["source_angle"]:
            sources.setdefault(k, set()).add(r["source_angle"])
        if (k, r["seed"]) in seen:   # the same run asked for by two experiments
            continue
        seen.add((k, r["seed"]))
        groups.setdefault(k, []).append((float(r["stacking_angle"]), float(r["wall_s"]),
                                         int(r["n_seeds"])))
    print("| rolling law | spheres | volume | A | B | C | stacking angle (deg) | sd | runs | "
          "source's DEM | seeds | s a run |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for k in sorted(groups, key=lambda k: (k[0], int(k[1]), k[2], float(k[3]), float(k[4]),
                                           float(k[5]))):
        v = [x for x, _, _ in groups[k]]
        sd = f"{statistics.stdev(v):.2f}" if len(v) > 1 else "-"
        t = statistics.median(w for _, w, _ in groups[k])
        n = statistics.mean(c for _, _, c in groups[k])
        src = ", ".join(sorted(sources.get(k, ()), key=float)) or "-"
        print(f"| {' | '.join(k)} | {statistics.mean(v):.2f} | {sd} | {len(v)} | "
              f"{src} | {n:.0f} | {t:.0f} |")
    sets = {"Box-Behnken": {(a, b): s for a, b, s in bbd_points()},
            "steepest-ascent": {(a, b): s for a, b, s in ASCENT}}
    _points_table(groups, sets)
    for name, points in sets.items():
        per = {}
        for k, vals in groups.items():
            ab = (float(k[3]), float(k[4]))
            if ab in points and float(k[5]) == C_DEFAULT:
                m = sum(x for x, _, _ in vals) / len(vals)
                per.setdefault(k[:3], []).append((points[ab], m))
        for k, pairs in sorted(per.items()):
            if len(pairs) < 3:
                continue
            d = [ours - src for src, ours in pairs]
            mean_d = sum(d) / len(d)
            rms = math.sqrt(sum(x * x for x in d) / len(d))
            # the part of the difference an offset does not explain, and how our angle
            # follows the source's from point to point (least-squares slope)
            centred = math.sqrt(sum((x - mean_d) ** 2 for x in d) / len(d))
            xs = [src for src, _ in pairs]
            ys = [ours for _, ours in pairs]
            mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
            slope = (sum((x - mx) * (y - my) for x, y in zip(xs, ys))
                     / sum((x - mx) ** 2 for x in xs))
            print(f"{name} points, {k[0]}, {k[1]} spheres, {k[2]} volume: RMS {rms:.2f} deg, "
                  f"mean difference {mean_d:+.2f} deg, RMS about it {centred:.2f} deg, slope "
                  f"{slope:.2f} over {len(d)} of {len(points)} points")


def _points_table(groups, sets, law="constant_torque_fixed"):
    """Our angle per published point and seed model (the ellipsoid's volume, C 0.195), then
    the paired differences between seed models over the points both were run at."""
    def ours(n, ab):
        k = (law, str(n), "ellipsoid", *(str(x) for x in ab), str(C_DEFAULT))
        vals = groups.get(k)
        return sum(x for x, _, _ in vals) / len(vals) if vals else None

    # the seed models run at one published point at least
    models = sorted({int(k[1]) for k in groups if k[0] == law and k[2] == "ellipsoid"
                     and any(ours(int(k[1]), ab) is not None
                             for points in sets.values() for ab in points)})

    print()
    print("| A | B | source's DEM | " + " | ".join(f"ours, {n} spheres" for n in models) + " |")
    print("|---|---|---|" + "---|" * len(models))
    for name, points in sets.items():
        for ab, src in points.items():
            cells = [ours(n, ab) for n in models]
            if not any(c is not None for c in cells):
                continue
            tag = " (ascent)" if name == "steepest-ascent" else ""
            print(f"| {ab[0]} | {ab[1]} | {src:.2f}{tag} | "
                  + " | ".join("-" if c is None else f"{c:.2f}" for c in cells) + " |")
    print()
    for name, points in sets.items():
        for i, n1 in enumerate(models):
            for n2 in models[i + 1:]:
                d = [ours(n2, ab) - ours(n1, ab) for ab in points
                     if ours(n1, ab) is not None and ours(n2, ab) is not None]
                if len(d) >= 2:
                    m = sum(d) / len(d)
                    sd = math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1))
                    print(f"{name} points, {n2} against {n1} spheres: {m:+.2f} +/- {sd:.2f} "
                          f"deg (mean / sd of the paired differences over {len(d)} points)")
    print()


def figures(path, out: Path):
    """Two PNGs beside the CSV: our angle against the source's DEM at its published points
    (one marker per seed model; the line is equality), and the angle at the source's optimum
    against the spheres per seed (the fixed lever), each run a dot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(_done(path).values())
    pts = {**{(a, b): s for a, b, s in bbd_points()}, **{(a, b): s for a, b, s in ASCENT}}
    fig, ax = plt.subplots(figsize=(5, 4.5))
    for n, marker in (("2", "s"), ("5", "o"), ("10", "^"), ("20", "D")):
        sel = {}
        for r in rows:
            ab = (float(r["A"]), float(r["B"]))
            if (r["law"] == "constant_torque_fixed" and r["n_spheres"] == n and ab in pts
                    and float(r["C"]) == C_DEFAULT and r["experiment"] in ("bbd", "ascent")):
                sel[ab] = float(r["stacking_angle"])
        if sel:
            ax.scatter([pts[k] for k in sel], list(sel.values()), marker=marker,
                       label=f"{n} spheres per seed")
    lo, hi = 17, 38
    ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="equal")
    ax.set(xlim=(lo, hi), ylim=(lo, hi), xlabel="source's DEM stacking angle (deg)",
           ylabel="our stacking angle (deg)",
           title="Study A's Box-Behnken and steepest-ascent points\n(fixed 0.35 mm lever, C = 0.195)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "source_points.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 4))
    for r in rows:
        if (r["law"] == "constant_torque_fixed" and (float(r["A"]), float(r["B"])) == OPTIMUM
                and r["volume"] == "ellipsoid"):
            ax.scatter(int(r["n_spheres"]), float(r["stacking_angle"]), color="C0")
    ax.axhline(OPTIMUM_ANGLE, color="C1", ls="--", label=f"source's DEM ({OPTIMUM_ANGLE})")
    ax.axhline(24.92, color="C2", ls=":", label="lab (24.92)")
    ax.set(xscale="log", xlabel="spheres per seed", ylabel="stacking angle (deg)",
           title="At the source's optimum (A 0.207, B 0.388, C 0.195)")
    ax.set_xticks([2, 5, 10, 20], labels=["2", "5", "10", "20"])
    ax.set_xticks([], minor=True)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "spheres_per_seed.png", dpi=120)
    plt.close(fig)
    print(f"figures: {out / 'source_points.png'}, {out / 'spheres_per_seed.png'}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("experiment", choices=("levers", "bbd", "ascent", "spheres", "volume", "rolling",
                                           "table", "figures"))
    p.add_argument("--seeds", default="1,2")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--law", default="constant_torque")
    p.add_argument("--laws", default="constant_torque,constant_torque_member,"
                   "constant_torque_effective,constant_torque_fixed")
    p.add_argument("--n-spheres", type=int, default=5)
    p.add_argument("--n", default="2,5,10")
    p.add_argument("--c", default="0.01,0.05,0.13,0.195,0.26")
    p.add_argument("--volume", default="ellipsoid", choices=("ellipsoid", "formula"))
    p.add_argument("--csv", type=Path, default=DEFAULT_CSV)
    args = p.parse_args(argv)
    if args.experiment == "table":
        table(args.csv)
        return 0
    if args.experiment == "figures":
        figures(args.csv, args.csv.parent)
        return 0
    done = _done(args.csv)
    todo = [c for c in cases(args) if _key(c) not in done]
    print(f"{len(todo)} runs to do ({args.csv})", flush=True)
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_case, c) for c in todo]
        for fut in as_completed(futures):
            row = fut.result()
            new = not args.csv.exists()
            with open(args.csv, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=FIELDS)
                if new:
                    w.writeheader()
                w.writerow({k: row.get(k, "") for k in FIELDS})
            print(", ".join(f"{k}={row.get(k, '')}" for k in FIELDS), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
