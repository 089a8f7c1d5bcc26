"""Clump overhead: the same number of spheres as free spheres and as 5-sphere seeds.

All systems use the physics of the engine benchmark (benchmarks/pour_problem.py: E = 1e7 Pa,
nu 0.3, 1063 kg/m^3, restitution 0.4, friction 0.5, rolling friction 0.05 (cdt), floor and
cylinder walls, dt = 1e-5 s, skin 0.5 mm).  The seeds are Study A's (9.32 x 5.00 x 4.57 mm,
5 spheres, volumes 75.13 +/- 9.56 mm^3); the free spheres have exactly the members' radii;
a third system has the free spheres again, each a one-sphere clump (the cost of the body
machinery alone: same contacts, same motion).  Each system is poured and settled first (not
timed), then --steps steps of the settled bed are timed, alternating the systems --reps
times (median).  Prints sphere-steps per second and the overheads (spheres' rate / other
rate - 1).

    .venv/bin/python benchmarks/bench_clumps.py --seeds 1000 --threads 1
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

import dem
from dem.templates import SeedTemplate

E, NU, RHO = 1.0e7, 0.3, 1063.0


def build(kind: str, n_seeds: int, threads: int, seed: int = 1) -> dem.Simulation:
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), skin=0.5e-3, threads=threads,
                         contact_model=dem.ContactModel("hertz", "history", "cdt"))
    m = sim.add_material("seed", density=RHO, shear_modulus=E / (2 * (1 + NU)), poisson=NU)
    sim.set_interaction(m, m, restitution=0.4, friction=0.5, rolling_friction=0.05)
    t = SeedTemplate.ellipsoid(9.32e-3, 5.00e-3, 4.57e-3, 5)
    S = dem.factory.seed_scales(n_seeds, 75.13e-9, 9.56e-9, seed=seed)
    rcyl = 0.025 * max(1.0, math.sqrt(n_seeds / 300.0))
    # random sequential placement fills about a fifth to a quarter of the volume with bounding spheres
    vb = (4 / 3 * math.pi * (S * t.bounding_radius) ** 3).sum()
    height = vb / (0.2 * math.pi * rcyl ** 2) + 0.02
    P = dem.factory.random_in_cylinder(n_seeds, S * t.bounding_radius, center=(0, 0),
                                       radius=rcyl, z0=0.0, z1=height, seed=seed)
    if kind == "clumps":
        Q = dem.factory.random_orientations(n_seeds, seed=seed)
        sim.add_clumps(t, m, positions=P, orientations=Q, scales=S)
    else:
        # the same spheres, free (the members' radii), placed without overlap
        rad = (S[:, None] * t.sphere_radii[None, :]).reshape(-1)
        pos = dem.factory.random_in_cylinder(len(rad), rad, center=(0, 0), radius=rcyl,
                                             z0=0.0, z1=2.5 * height, seed=seed)
        if kind == "spheres":
            sim.add_spheres(m, positions=pos, radii=rad)
        else:
            # the same spheres, each a one-sphere clump: identical contacts and motion (see
            # tests/dem/test_clumps.py), so the difference is the cost of the body machinery
            r0 = float(rad.mean())
            sim.add_clumps(SeedTemplate([[0.0, 0.0, 0.0]], [r0]), m, positions=pos, scales=rad / r0)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m, name="floor")
    sim.add_wall(dem.Cylinder(radius=rcyl, height=math.inf, base=(0, 0, -1.0)), m, name="cylinder")
    sim.set_time_step(seconds=1e-5)
    return sim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=1000, help="seeds (the spheres run 5x as many)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--settle", type=float, default=1.0, help="max settling time, s")
    a = ap.parse_args(argv)
    sims = {}
    for kind in ("spheres", "single", "clumps"):
        t0 = time.perf_counter()
        sim = build(kind, a.seeds, a.threads)
        sim.run_steps(10)                          # compile / load the kernels
        settled = sim.run_until_settled(max_time=a.settle, rms_speed=0.01)
        sims[kind] = sim
        print(f"{kind:8s}: {sim.n_particles} spheres, {sim.n_clumps} clumps; poured and "
              f"settled={settled} in {sim.time:.2f} s simulated ({time.perf_counter() - t0:.0f} s wall); "
              f"coordination {sim.coordination_number():.2f}", flush=True)
    rates = {k: [] for k in sims}
    for _ in range(a.reps):
        for kind, sim in sims.items():
            t0 = time.perf_counter()
            sim.run_steps(a.steps)
            dt = time.perf_counter() - t0
            rates[kind].append(sim.n_particles * a.steps / dt)
    rs, r1, rc = (statistics.median(rates[k]) for k in ("spheres", "single", "clumps"))
    print(f"threads {a.threads}, {a.steps} steps x {a.reps} reps (median):")
    print(f"  free spheres        {rs:.4g} sphere-steps/s")
    print(f"  one-sphere clumps   {r1:.4g} sphere-steps/s  (same spheres and contacts)")
    print(f"  5-sphere seeds      {rc:.4g} sphere-steps/s  (members of a seed never pair)")
    print(f"clump overhead, same sphere count as 5-sphere seeds: {100 * (rs / rc - 1):.1f} %")
    print(f"clump machinery overhead, one-sphere clumps: {100 * (rs / r1 - 1):.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
