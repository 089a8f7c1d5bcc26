"""Shape effect: a cylinder-lift pile of 5-sphere seeds against one of spheres of equal volume.

Same material and contact parameters for both (sliding friction --friction, rolling
friction --rolling, restitution 0.3), the same number of grains, Study A's seed (9.32 x 5.00 x
4.57 mm, 5 spheres, volumes 75.13 +/- 9.56 mm^3) and spheres of each seed's volume.  A
cylinder of inner radius 25 mm is filled, the grains settle, the cylinder is lifted at
0.05 m/s, the pile settles and its angle is measured from side silhouettes
(dem.measure_pile_angle, 8 azimuths).  Shear modulus reduced to 1 MPa to keep it short (the
angle of a pile hardly depends on the stiffness).  A qualitative check of the shape effect:

    .venv/bin/python benchmarks/clump_pile_shape.py --grains 300
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

import dem
from dem.templates import SeedTemplate


def pile(kind: str, n: int, friction: float, rolling: float, seed: int) -> tuple[float, float, float]:
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81))
    m = sim.add_material("seed", density=1063.0, shear_modulus=1.0e6, poisson=0.3)
    steel = sim.add_material("steel", density=7800.0, shear_modulus=7.9e10, poisson=0.3)
    for other in (m, steel):
        sim.set_interaction(m, other, restitution=0.3, friction=friction, rolling_friction=rolling,
                            rolling_model="constant_torque")
    t = SeedTemplate.ellipsoid(9.32e-3, 5.00e-3, 4.57e-3, 5)
    S = dem.factory.seed_scales(n, 75.13e-9, 9.56e-9, seed=seed)
    rc = 0.025
    vb = (4 / 3 * math.pi * (S * t.bounding_radius) ** 3).sum()
    P = dem.factory.random_in_cylinder(n, S * t.bounding_radius, center=(0, 0), radius=rc,
                                       z0=0.002, z1=0.002 + vb / (0.2 * math.pi * rc ** 2), seed=seed)
    if kind == "seeds":
        sim.add_clumps(t, m, positions=P, orientations=dem.factory.random_orientations(n, seed),
                       scales=S, keep_seed_mass=True)
    else:
        r_eq = np.cbrt(3 * 75.13e-9 * S ** 3 / (4 * math.pi))
        sim.add_spheres(m, positions=P, radii=r_eq)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), steel, name="plate")
    tube = sim.add_wall(dem.Cylinder(radius=rc, height=0.3, base=(0, 0, 0)), steel, name="tube")
    sim.set_time_step(0.25)
    sim.run_until_settled(max_time=2.0, rms_speed=0.005, min_time=0.2)
    top = float((sim.positions[:, 2] + sim.radii).max())
    tube.set_velocity((0, 0, 0.05), start=sim.time)
    sim.run((top + 0.01) / 0.05)                          # until the tube clears the grains
    tube.remove_at(sim.time)
    sim.run_until_settled(max_time=2.0, rms_speed=0.002, min_time=0.1)
    a = dem.measure_pile_angle(sim.positions, sim.radii, azimuths=list(np.arange(0.0, 180.0, 22.5)))
    return float(a["angle"]), float(a["sd"]), sim.time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grains", type=int, default=300)
    ap.add_argument("--friction", type=float, default=0.4)
    ap.add_argument("--rolling", type=float, default=0.02)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    print(f"{a.grains} grains, sliding friction {a.friction}, rolling friction {a.rolling}")
    print(f"{'grains':16s} {'angle deg':>10s} {'sd deg':>7s} {'sim s':>6s} {'wall s':>7s}")
    for kind in ("spheres", "seeds"):
        t0 = time.perf_counter()
        ang, sd, ts = pile(kind, a.grains, a.friction, a.rolling, a.seed)
        label = "equal-vol spheres" if kind == "spheres" else "5-sphere seeds"
        print(f"{label:16s} {ang:10.2f} {sd:7.2f} {ts:6.2f} {time.perf_counter() - t0:7.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
