"""The reference pour-and-settle problem of benchmarks/liggghts/ on our engine.

Spheres of density 1063 kg/m^3, E = 1e7 Pa, Poisson 0.3 (G = E / (2 (1 + nu))),
restitution 0.4, sliding friction 0.5, rolling friction 0.05 (particle-particle and
particle-wall alike); floor plane z = 0 and an infinitely tall cylinder of inner radius
25 mm (``build(cyl_radius=...)`` for other radii); gravity 9.81 m/s^2 in -z; dt = 1e-5 s;
skin 0.5 mm; start from the CSV written by gen_pack.py (x, y, z, r in metres), at rest.
"""
from __future__ import annotations

import math

import numpy as np

import dem

E, NU, RHO = 1.0e7, 0.3, 1063.0
CYL_RADIUS = 0.025


def load_pack(csv_path) -> tuple[np.ndarray, np.ndarray]:
    a = np.loadtxt(csv_path, delimiter=",", comments="#")
    return a[:, :3].copy(), a[:, 3].copy()


def build(positions, radii, rolling="cdt", threads=None, dt=1e-5, skin=0.5e-3,
          cyl_radius=CYL_RADIUS) -> dem.Simulation:
    """The benchmark simulation (LIGGGHTS in.pour's physics) from a start state.

    ``cyl_radius`` [m]: inner radius of the cylinder wall (in.pour: 25 mm; larger for the
    same-regime scaled packs of ``liggghts_ref.make_pack(..., rcyl=...)``)."""
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), skin=skin, threads=threads,
                         contact_model=dem.ContactModel("hertz", "history", rolling))
    m = sim.add_material("bead", density=RHO, shear_modulus=E / (2 * (1 + NU)), poisson=NU)
    sim.set_interaction(m, m, restitution=0.4, friction=0.5, rolling_friction=0.05)
    sim.add_spheres(m, positions=positions, radii=radii)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m, name="floor")
    sim.add_wall(dem.Cylinder(radius=cyl_radius, height=math.inf, base=(0, 0, -1.0)), m, name="cylinder")
    sim.set_time_step(seconds=dt)
    return sim
