#!/usr/bin/env python3
"""Speed of the single-seed crush test at full resolution, and its result.

Runs :class:`dem.labtests.compression.CompressionTest` as Study A's source did: Study A's
seed (9.32 x 5.00 x 4.57 mm, lying flat) filled with 0.35 mm elements (459, fcc), the
platen at 1 mm/s to 2 mm, Study A's calibrated bond parameters (D = 1.25e9, E = 7.57e8,
H = 0.727 mm as the bonded-disk radius), one thread.  Prints the wall time of the run
(compilation excluded: a small warm-up run loads or compiles the kernels first), with real
masses and with the elements' density scaled by 100 (mass scaling, the standard speed-up of
quasi-static DEM, PFC's "density scaling": the step grows by sqrt(100) = 10; gravity is
divided by the factor so the seed keeps its weight; inertia at 1 mm/s and 100 times the
mass matters as much as at 10 mm/s with real masses, 25 times less than in the 50 mm/s
runs of crush_trends.py; the kinetic energy / work check is printed), the CPU time of this
process (the machine is shared: wall time includes the time other processes take), the
steps, the element-steps per second, the force at 2 mm beside the source's 70.8 N (its
DEM) and 71.1 N (the lab), and at the end the difference of every scaled run's curve from
the real-mass run's.

    .venv/bin/python benchmarks/bench_crush.py                    # the full benchmark
    .venv/bin/python benchmarks/bench_crush.py --speed 50         # 50 mm/s, 1/50 of the time
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from dem.labtests.compression import CompressionTest  # noqa: E402


def run_case(a, scaling):
    test = CompressionTest(element_radius=a.radius * 1e-3, packing=a.packing,
                           platen_speed=a.speed * 1e-3, final_displacement=a.final * 1e-3,
                           crush_displacement=min(2.0, a.final) * 1e-3,
                           density_scaling=scaling, rolling_model=a.rolling_model, threads=1)
    w0 = time.perf_counter()
    c0 = time.process_time()
    res = test.run({})
    wall = time.perf_counter() - w0
    cpu = time.process_time() - c0
    info, r = res.info, res.responses
    n, steps = info["n_elements"], info["steps"]
    print(f"\n== density scaling {scaling:g}" + (" (real masses)" if scaling == 1 else
                                                  " (mass scaling: a quasi-static speed-up)"))
    print(f"seed: {int(n)} elements, {int(info['n_bonds'])} bonds, model height "
          f"{1e3 * info['model_height']:.3f} mm; platen {a.speed:g} mm/s to {a.final:g} mm; "
          f"rolling {a.rolling_model}")
    print(f"steps {int(steps)} (dt {1e6 * info['time_step_final']:.3f} us at the end; critical "
          f"step of bonds + contacts down to {1e6 * info['critical_step_smallest']:.3f} us)")
    print(f"wall time {wall:.1f} s, CPU time {cpu:.1f} s (target: under 120 s on one core)")
    print(f"element-steps per second: {n * steps / wall:.3g} (wall), {n * steps / cpu:.3g} (CPU), "
          f"{info['element_steps_per_second']:.3g} (inside the time-step kernel)")
    print(f"force at 2 mm: {r['crushing_force']:.1f} N   (source: 70.8 N in its DEM, 71.1 N in "
          f"the lab); peak {r['peak_force']:.1f} N at {r['peak_displacement_mm']:.2f} mm; bonds "
          f"broken {int(r['bonds_broken_at_crush'])}; largest bond stress / strength "
          f"{info['max_bond_stress_ratio']:.3f}")
    print(f"quasi-static check: kinetic energy / platen work <= {r['kinetic_energy_ratio']:.2e}; "
          f"support / platen force at 2 mm {info['support_to_platen']:.4f}")
    c = res.curves["force_displacement"]
    print("force-displacement (mm, N): " + ", ".join(
        f"{d:.2f} {np.interp(d * 1e-3, c[:, 0], c[:, 1]):.1f}"
        for d in np.linspace(0.25, a.final, int(round(a.final / 0.25)))))
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speed", type=float, default=1.0, help="platen speed, mm/s (1)")
    ap.add_argument("--final", type=float, default=2.0, help="final displacement, mm (2)")
    ap.add_argument("--radius", type=float, default=0.35, help="element radius, mm (0.35)")
    ap.add_argument("--packing", default="fcc")
    ap.add_argument("--density-scaling", default="1,100",
                    help="comma-separated mass-scaling factors to run (1 = real masses)")
    ap.add_argument("--rolling-model", default="epsd")
    a = ap.parse_args(argv)

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; NUMBA_NUM_THREADS="
          f"{os.environ.get('NUMBA_NUM_THREADS')}")
    t0 = time.perf_counter()
    CompressionTest(element_radius=0.7e-3, platen_speed=0.2, final_displacement=0.5e-3,
                    crush_displacement=0.5e-3, rolling_model=a.rolling_model).run({})
    print(f"warm-up (kernel compile or cache load, 57 elements): {time.perf_counter() - t0:.1f} s")
    runs = {float(sc): run_case(a, float(sc)) for sc in a.density_scaling.split(",")}
    if 1.0 in runs:
        ref = runs[1.0]
        d = np.linspace(0.25, a.final, int(round(a.final / 0.25))) * 1e-3
        c0 = ref.curves["force_displacement"]
        f0 = np.interp(d, c0[:, 0], c0[:, 1])
        for sc, res in runs.items():
            if sc == 1.0:
                continue
            c = res.curves["force_displacement"]
            f = np.interp(d, c[:, 0], c[:, 1])
            print(f"\ndensity scaling {sc:g} against real masses: force at "
                  f"{min(2.0, a.final):g} mm {res.responses['crushing_force']:.2f} vs "
                  f"{ref.responses['crushing_force']:.2f} N "
                  f"({100 * (res.responses['crushing_force'] / ref.responses['crushing_force'] - 1):+.3f} %); "
                  f"largest curve difference every 0.25 mm {100 * np.max(np.abs(f / f0 - 1)):.3f} %; "
                  f"wall time {res.info['wall_seconds']:.1f} vs {ref.info['wall_seconds']:.1f} s")


if __name__ == "__main__":
    main()
