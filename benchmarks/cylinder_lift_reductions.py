"""Stacking angles of Study A's cylinder lift under the reductions the quickstart may take
(seed mass, stiffness, spheres per seed), seed by seed at one parameter point.

Starts from the ``reduced`` preset with the quickstart's seed and rolling law (5 spheres,
type-A torque with the 0.35 mm lever) and Study A's material; ``--set`` changes a setting
over it (SI, as the lab test names it), ``--param`` a contact parameter.  Prints a line a
seed (angle, its sd over the side views, wall seconds) and the mean and sd over the seeds.

Command lines of docs/validation/quickstart-device.md (one thread a run)::

    P="--param friction_seed_seed=0.2633 --param restitution_seed_seed=0.2694 --param rolling_friction_seed_seed=0.212"
    .venv/bin/python benchmarks/cylinder_lift_reductions.py $P --seeds 1,2,3
    .venv/bin/python benchmarks/cylinder_lift_reductions.py $P --seeds 1,2,3 --set mass_scale=1
    .venv/bin/python benchmarks/cylinder_lift_reductions.py $P --seeds 1,2,3 --set shear_modulus_scale=1
"""
from __future__ import annotations

import argparse
import statistics
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated run seeds")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a setting over the reduced preset (SI); repeatable")
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="a contact parameter of the point (SI); repeatable")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    from dem.labtests.cylinder_lift import CylinderLift

    def pairs(items, what):
        out = {}
        for item in items:
            if "=" not in item:
                ap.error(f"--{what} {item!r}: expected KEY=VALUE")
            k, v = item.split("=", 1)
            out[k.strip()] = float(v)
        return out

    settings = dict(n_spheres=5, rolling_model="constant_torque_fixed", rolling_lever=0.35e-3,
                    seed_length=9.32e-3, seed_width=5.0e-3, seed_thickness=4.57e-3,
                    seed_volume_mean=75.13e-9, seed_volume_sd=9.56e-9, volume_truncate=3,
                    seed_density=954.0, seed_shear_modulus=13.2e6, seed_poisson=0.19,
                    threads=args.threads)
    settings.update(pairs(args.set, "set"))
    if "n_spheres" in settings:
        settings["n_spheres"] = int(settings["n_spheres"])
    # the quickstart's fixed parameters; --param overrides
    params = dict(restitution_seed_seed=0.2694, rolling_friction_seed_seed=0.212,
                  friction_seed_seed=0.345, restitution_seed_wall=0.46, friction_seed_wall=0.51,
                  rolling_friction_seed_wall=0.21)
    params.update(pairs(args.param, "param"))
    test = CylinderLift(fidelity="reduced", **settings)
    s = test.settings
    print(f"cylinder lift, reduced preset with: n_spheres {s['n_spheres']}, mass_scale "
          f"{s['mass_scale']:g}, shear_modulus_scale {s['shear_modulus_scale']:g}, "
          f"time_step_fraction {s['time_step_fraction']:g}; point "
          + ", ".join(f"{k} {v:g}" for k, v in sorted(params.items())))
    angles = []
    for seed in [int(x) for x in args.seeds.split(",") if x.strip()]:
        t0 = time.perf_counter()
        r = test.run(params, seed=seed)
        a = r.responses["stacking_angle"]
        angles.append(a)
        print(f"seed {seed}: stacking angle {a:.2f} deg (sd over views "
              f"{r.responses['stacking_angle_sd']:.2f}), {int(r.info['n_seeds'])} seeds, "
              f"{time.perf_counter() - t0:.1f} s", flush=True)
    if len(angles) > 1:
        print(f"mean {statistics.mean(angles):.2f} deg, sd {statistics.stdev(angles):.2f} "
              f"over {len(angles)} seeds")


if __name__ == "__main__":
    main()
