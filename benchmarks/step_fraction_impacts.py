#!/usr/bin/env python3
"""How large a time step do the seed box's contacts take?  Single impacts at fractions of the
Rayleigh time, against a step of 2 % of it.

The step of a lab test is a fraction of the Rayleigh time of its smallest element (an end
sphere of the smallest seed).  A free sphere of that radius is the stiffest case; the seed box
has none: every element belongs to a rigid seed, whose contact carries the seed's mass (less
what its rotation takes).  This prints, for the seed box's own seed (its template at scale 1,
its materials and contact parameters, ``--preset``) and for a free sphere of its smallest
radius, on the plexiglass plane and against a second body of the same kind, at several
impact speeds and random orientations and spins:

- the reference rebound (normal speed of the centre of mass after / before, step 2 % of the
  Rayleigh time);
- for each fraction, the mean and largest difference of the rebound from the reference, and
  how many impacts ended with more kinetic energy than they began with (``gain``: the
  integration adding energy, a step too large for the contact).

The step is the Rayleigh time of the body in each simulation times the fraction, as in the
lab test, so the figures hold for any seed scale.  Command line::

    .venv/bin/python benchmarks/step_fraction_impacts.py --fractions 0.4,0.6,0.8,1.0
    .venv/bin/python benchmarks/step_fraction_impacts.py --fractions 0.4,0.8 --set n_spheres=4
    .venv/bin/python benchmarks/step_fraction_impacts.py --fractions 0.8,1.2,1.6

A fraction above a body's step limit (``Simulation.step_limit``: 1 for the free sphere) is
refused by the engine and printed as such.

The seed's volume over its smallest sphere's is printed: the seed box's default step is long
(80 %) where that ratio is at least ``seed_box.LONG_STEP_MIN_VOLUME_RATIO``.
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402

import dem  # noqa: E402
from dem.errors import DemInputError  # noqa: E402
from dem.labtests import SeedBox  # noqa: E402
from dem.labtests.seed_box import STEP_FRACTION_MAX  # noqa: E402
from dem.labtests.seeds import draw_orientations  # noqa: E402
from dem.labtests.settings import add_seed_and_wall  # noqa: E402
from seed_box_devices import parse_settings  # noqa: E402  (this folder is on the path as the script's)

REFERENCE_FRACTION = 0.02


def impact(s, template, body, target, q, v, spin, fraction):
    """One impact; returns (rebound, kinetic energy after / before)."""
    sim = dem.Simulation(gravity=(0.0, 0.0, 0.0), threads=1)
    seed, wall = add_seed_and_wall(sim, s, "plexiglass")
    if body == "seed":
        r = template.bounding_radius
        shift = (0.3 * r, 0.2 * r)          # off-centre, so the bodies also turn
        if target == "body":
            sim.add_clumps(template, seed, positions=[[0, 0, r + 1e-4], [shift[0], shift[1], -r - 1e-4]],
                           orientations=q, velocities=[[0, 0, -v], [0, 0, v]],
                           angular_velocities=[spin, -spin])
        else:
            sim.add_clumps(template, seed, positions=[[0, 0, r + 1e-4]], orientations=q[:1],
                           velocities=[[0, 0, -v]], angular_velocities=[spin])
    else:
        r = float(template.sphere_radii.min())
        if target == "body":
            sim.add_spheres(seed, positions=[[0, 0, r + 1e-5], [0.3 * r, 0.2 * r, -r - 1e-5]], radii=r,
                            velocities=[[0, 0, -v], [0, 0, v]], angular_velocities=[spin, -spin])
        else:
            sim.add_spheres(seed, positions=[[0, 0, r + 1e-5]], radii=r, velocities=[[0, 0, -v]],
                            angular_velocities=[spin])
    if target == "plane":
        sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), wall)
    sim.set_time_step(fraction)
    e0 = sim.kinetic_energy()
    sim.run(4.0 * r / v + 2e-3)
    vel = sim.clump_velocities if body == "seed" else sim.velocities
    return vel[0, 2] / v, sim.kinetic_energy() / e0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="full", help="seed box preset (its seed, materials, contacts)")
    ap.add_argument("--fractions", default="0.4,0.6,0.8,1.0", help="fractions of the Rayleigh time")
    ap.add_argument("--speeds", default="1,2,3", help="impact speeds (m/s)")
    ap.add_argument("--impacts", type=int, default=20, help="random orientations and spins per speed")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a seed box setting over the preset (SI), e.g. n_spheres=4; repeatable")
    a = ap.parse_args(argv)
    over = parse_settings(a.set)
    try:
        fractions = [float(x) for x in a.fractions.split(",")]
        speeds = [float(x) for x in a.speeds.split(",")]
    except ValueError:
        ap.exit(2, f"step_fraction_impacts: --fractions and --speeds take numbers separated by ',' "
                   f"(got {a.fractions!r}, {a.speeds!r})\n")
    if (not all(0.0 < f <= STEP_FRACTION_MAX for f in fractions) or not all(v > 0.0 for v in speeds)
            or a.impacts < 1):
        ap.exit(2, f"step_fraction_impacts: --fractions must lie in (0, {STEP_FRACTION_MAX:g}] (of "
                   f"the Rayleigh time), --speeds be > 0 (m/s) and --impacts >= 1\n")
    try:
        box = SeedBox(a.preset, **over)
    except (DemInputError, KeyError) as exc:
        ap.exit(2, f"step_fraction_impacts: --preset {a.preset!r} {a.set}: {exc}\n")
    s = box.settings
    template = box.seed_model.template(box.name)
    print(f"# seed box preset {a.preset}: {template.n_spheres}-sphere seed, radii "
          f"{', '.join(f'{x * 1e3:.3f}' for x in template.sphere_radii)} mm (the seed's volume "
          f"{template.volume / (4.0 / 3.0 * np.pi * template.sphere_radii.min() ** 3):.1f} times "
          f"its smallest sphere's); G = "
          f"{s['seed_shear_modulus'] * s['shear_modulus_scale']:.3g} Pa; reference step "
          f"{REFERENCE_FRACTION} of the Rayleigh time; {a.impacts} impacts a speed")
    print("# body   target  v m/s  ref rebound  " + "  ".join(
        f"[{f:g}] mean d / max |d| / gain" for f in fractions))
    rng = np.random.default_rng(a.seed)
    for body in ("seed", "sphere"):
        for target in ("plane", "body"):
            for v in speeds:
                Q = draw_orientations(2 * a.impacts, a.seed)
                ref = np.empty(a.impacts)
                got = np.full((a.impacts, len(fractions)), np.nan)
                gain = np.zeros(len(fractions), int)
                for k in range(a.impacts):
                    q = Q[2 * k:2 * k + 2]
                    spin = rng.normal(0.0, 30.0, 3)
                    ref[k] = impact(s, template, body, target, q, v, spin, REFERENCE_FRACTION)[0]
                    for j, f in enumerate(fractions):
                        try:
                            got[k, j], ke = impact(s, template, body, target, q, v, spin, f)
                        except DemInputError:   # above this body's step limit
                            continue
                        gain[j] += ke > 1.0
                d = got - ref[:, None]
                print(f"  {body:6s} {target:6s} {v:5.1f}  {ref.mean():11.3f}  " + "  ".join(
                    f"{d[:, j].mean():+.3f} / {np.abs(d[:, j]).max():.3f} / {gain[j]:2d}"
                    if np.isfinite(d[:, j]).all() else f"{'above its step limit':>20s}"
                    for j in range(len(fractions))), flush=True)


if __name__ == "__main__":
    main()
