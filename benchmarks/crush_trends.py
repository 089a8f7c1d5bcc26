#!/usr/bin/env python3
"""Trends of the crushing force (at 2 mm) with bond radius and normal stiffness.

One-factor sweeps over Study A's ranges about the centre of its Box-Behnken design
(D = 1.05e9 N/m^3, E = 7.5e8 N/m^3, H = 0.6 mm), critical stresses F = 4.5e6 Pa and
G = 3e6 Pa, contact parameters of SPEC.  Beside each of our forces: the source's, from the
full quadratic fitted (coded units) to its corrected Box-Behnken crushing table
(studies/data/studyA_bbd_crush_corrected.csv; the published response surface).

Two readings of H are swept (see dem/labtests/compression.py): H as the bonded-disk radius
(bonds between touching elements; the reading this project takes) and H as a contact
radius (bonds between elements whose centres are closer than 2H, R_B = the element radius).

    .venv/bin/python benchmarks/crush_trends.py                   # full resolution, 50 mm/s
    .venv/bin/python benchmarks/crush_trends.py --radius 0.5 --speed 100   # quicker

The platen runs at --speed mm/s (default 50, faster than the source's 1 mm/s): every row
prints the quasi-static check (kinetic energy / platen work), and the test of
tests/dem/test_compression.py shows 1 and 20 mm/s agree within 1 % at reduced resolution.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from dem.labtests.compression import CompressionTest  # noqa: E402

CENTRE = {"D": 1.05e9, "E": 7.5e8, "H": 0.6e-3}
HALF = {"D": 0.35e9, "E": 2.5e8, "H": 0.2e-3}


def source_model():
    """The full quadratic in coded units fitted to the corrected Box-Behnken table."""
    path = Path(__file__).resolve().parents[1] / "studies" / "data" / "studyA_bbd_crush_corrected.csv"
    rows = [line.split(",") for line in path.read_text().splitlines()
            if line and not line.startswith("#") and not line.startswith("run")]
    X = np.array([[float(r[1]), float(r[2]), float(r[3]) * 1e-3] for r in rows])
    y = np.array([float(r[4]) for r in rows])

    def design(x):
        c = (np.atleast_2d(x) - [CENTRE["D"], CENTRE["E"], CENTRE["H"]]) / [HALF["D"], HALF["E"], HALF["H"]]
        a, b, h = c.T
        return np.column_stack([np.ones(len(a)), a, b, h, a * b, a * h, b * h, a * a, b * b, h * h])

    beta = np.linalg.lstsq(design(X), y, rcond=None)[0]
    return lambda D, E, H: float((design([[D, E, H]]) @ beta)[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--radius", type=float, default=0.35, help="element radius, mm (0.35)")
    ap.add_argument("--speed", type=float, default=50.0, help="platen speed, mm/s (50)")
    ap.add_argument("--no-contact-reading", action="store_true",
                    help="skip the sweep with H read as a contact radius")
    a = ap.parse_args(argv)
    src = source_model()
    test = CompressionTest(element_radius=a.radius * 1e-3, platen_speed=a.speed * 1e-3,
                           final_displacement=2.0e-3, threads=1)
    bs = test.bonded_seed(2 * 1.05 * a.radius * 1e-3)
    print(f"seed: {bs.summary()}")
    print(f"platen {a.speed:g} mm/s to 2 mm; E = {CENTRE['E']:.3g} N/m^3, F = 4.5e6 Pa, "
          f"G = 3e6 Pa unless swept; load average {os.getloadavg()[0]:.2f}\n")
    rows = []

    def run(label, value, params, D, E, H):
        t0 = time.perf_counter()
        res = test.run(params)
        r, info = res.responses, res.info
        rows.append((label, value, r["crushing_force"], src(D, E, H), r["kinetic_energy_ratio"],
                     int(info["n_bonds"]), int(r["bonds_broken_at_crush"]),
                     time.perf_counter() - t0))
        print_row(rows[-1])

    head = (f"{'sweep':<34} {'value':>9} {'ours F(2mm) N':>14} {'source N':>9} {'KE/work':>9} "
            f"{'bonds':>6} {'broken':>6} {'wall s':>7}")

    def print_row(row):
        print(f"{row[0]:<34} {row[1]:>9} {row[2]:>14.1f} {row[3]:>9.1f} {row[4]:>9.1e} "
              f"{row[5]:>6d} {row[6]:>6d} {row[7]:>7.1f}", flush=True)

    print(head)
    base = {"bond_shear_stiffness": CENTRE["E"], "bond_normal_stiffness": CENTRE["D"]}
    for H in (0.4e-3, 0.6e-3, 0.8e-3):
        run("H = bond radius R_B (mm)", f"{1e3 * H:g}", {**base, "bond_radius": H},
            CENTRE["D"], CENTRE["E"], H)
    for D in (7e8, 1.05e9, 1.4e9):
        run("D = normal stiffness (N/m^3), H 0.6", f"{D:.3g}",
            {**base, "bond_normal_stiffness": D, "bond_radius": CENTRE["H"]}, D, CENTRE["E"],
            CENTRE["H"])
    if not a.no_contact_reading:
        for H in (0.4e-3, 0.6e-3, 0.8e-3):
            run("H = contact radius (mm), R_B = r", f"{1e3 * H:g}",
                {**base, "bond_contact_radius": H, "bond_radius": a.radius * 1e-3},
                CENTRE["D"], CENTRE["E"], H)
    print()
    for label in dict.fromkeys(r[0] for r in rows):
        f = [r[2] for r in rows if r[0] == label]
        trend = "grows" if all(np.diff(f) > 0) else "does NOT grow monotonically"
        print(f"{label}: force {trend} ({' -> '.join(f'{x:.1f}' for x in f)} N); source "
              f"{' -> '.join(f'{r[3]:.1f}' for r in rows if r[0] == label)} N")


if __name__ == "__main__":
    main()
