#!/usr/bin/env python3
"""What one neighbour-list rebuild of Study B's full-scale seed box costs, part by part.

The seed box (preset ``full``, seed 1) is run through its fill and ``--flow`` seconds past the
pull; on that state each part of a rebuild is timed (mean over ``--reps`` calls, after one
untimed call): the pair list (:func:`dem.kernels.neighbours.build_pair_list_skins`, with the
half skins the run takes at a build, and inside it the grid, the binning, the cell-ordered
copy and the cell sweep), the carried contact history, the wall list and the threads' work
split.  It also prints how many spheres the sweep tries per sphere against the pairs it
finds, and the pair list with every sphere at half the skin.  Command line::

    .venv/bin/python benchmarks/bench_list_build.py --threads 1
    .venv/bin/python benchmarks/bench_list_build.py --threads 2 --flow 0.3
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

import dem  # noqa: E402
from dem.kernels import neighbours  # noqa: E402
from dem.labtests import SeedBox  # noqa: E402


class _Pulled(Exception):
    pass


def seed_box_state(threads: int, flow: float, seed: int):
    """The seed box's simulation ``flow`` s after the pull (its second run_until_settled)."""
    real = dem.Simulation.run_until_settled
    calls = []

    def stop_at_the_flow(sim, *a, **k):
        calls.append(sim)
        if len(calls) == 1:
            return real(sim, *a, **k)        # the fill
        raise _Pulled

    dem.Simulation.run_until_settled = stop_at_the_flow
    try:
        SeedBox("full", threads=threads).run(None, seed=seed)
    except _Pulled:
        pass
    finally:
        dem.Simulation.run_until_settled = real
    sim = calls[-1]
    sim.run(flow)
    return sim


@njit(cache=True)
def _candidates(cell_of, cstart, dims):
    """Spheres the half-stencil sweep tries, summed over all spheres."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    total = 0
    for m in range(cell_of.shape[0]):
        c = cell_of[m]
        cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
        x0 = cx - 1 if cx > 0 else 0
        x1 = cx + 1 if cx + 1 < nx else nx - 1
        total += cstart[(cz * ny + cy) * nx + x1 + 1] - m - 1
        for r in range(1, 5):
            y = cy + 1 if r == 1 or r == 4 else (cy - 1 if r == 2 else cy)
            z = cz if r == 1 else cz + 1
            if y < 0 or y >= ny or z >= nz:
                continue
            row = (z * ny + y) * nx
            total += cstart[row + x1 + 1] - cstart[row + x0]
    return total


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--flow", type=float, default=0.3, help="simulated seconds after the pull")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--reps", type=int, default=20)
    a = ap.parse_args(argv)
    if a.threads < 1 or a.flow < 0 or a.reps < 1:
        ap.error("--threads and --reps must be >= 1, --flow >= 0 (s)")
    numba.set_num_threads(a.threads)
    t0 = time.perf_counter()
    sim = seed_box_state(a.threads, a.flow, a.seed)
    pos, rad, body, skin = sim._pos, sim._rad, sim._body, sim.skin
    rmax = float(rad.max())
    n = pos.shape[0]
    print(f"# seed box full, seed {a.seed}, {a.flow:g} s after the pull ({time.perf_counter() - t0:.0f} s "
          f"to get there): {n} spheres, skin {skin * 1e3:.3f} mm, {a.threads} thread(s)")

    def timed(f, *args):
        out = f(*args)
        t = time.perf_counter()
        for _ in range(a.reps):
            out = f(*args)
        return (time.perf_counter() - t) / a.reps * 1e3, out

    # the half skins the run itself takes at a build (Simulation.skin_steps), and the same
    # build with every sphere at half the skin, for comparison
    half = np.full(n, 0.5 * skin)
    if sim.skin_steps > 0:
        neighbours.set_half_skins(sim._vel, skin, sim.skin_steps * sim.time_step, half)
    nfast = int((half > 0.5 * skin).sum())
    ms_uniform, (_, nbr0) = timed(neighbours.build_pair_list, pos, rad, skin, rmax, body)
    ms_list, (start, nbr) = timed(neighbours.build_pair_list_skins, pos, rad, half, skin, rmax,
                                  body)
    hist = np.zeros((nbr.shape[0], 3))
    ms_hist, _ = timed(neighbours.carry_history, start, nbr, hist, start, nbr, np.zeros_like(hist))
    ms_wall, (wstart, _) = timed(neighbours.build_wall_list_skins, pos, rad, half, sim._etype,
                                 sim._eparam, sim._ewall, sim._wstate)
    ms_split, _ = timed(neighbours.work_chunks, pos, rad, start, nbr, wstart, a.threads)
    size, lo, dims = neighbours._grid(pos, 2.0 * rmax + skin)
    ms_grid, _ = timed(neighbours._grid, pos, 2.0 * rmax + skin)
    ms_bin, (cell, cstart, order) = timed(neighbours._bin, pos, size, lo, dims)
    ms_sort, (xs, ys, zs, rs, hs, bs, cell_of) = timed(neighbours._cell_sorted, pos, rad, half,
                                                       body, cell, order)
    hits = np.empty((n, neighbours.ROW_CAPACITY + 1), np.int64)   # one spare column
    nhit = np.empty(n, np.int64)
    ms_sweep, _ = timed(neighbours._scan_half, xs, ys, zs, rs, hs, bs, skin, size, rmax,
                        half.max(), dims, cell_of, cstart, hits, nhit)
    tried = _candidates(cell_of, cstart, dims) / n
    total = ms_list + ms_hist + ms_wall + ms_split
    print(f"rebuild {total:.2f} ms: pair list {ms_list:.2f} ms, history {ms_hist:.2f}, wall list "
          f"{ms_wall:.2f} ({sim._etype.shape[0]} elements), work split {ms_split:.2f}")
    print(f"  pair list: grid {ms_grid:.2f} ms, binning {ms_bin:.2f}, cell-ordered copy "
          f"{ms_sort:.2f}, cell sweep {ms_sweep:.2f} ({tried:.1f} spheres tried a sphere by the "
          f"half stencil, {nbr.shape[0] / n:.2f} pairs found), the rest "
          f"{ms_list - ms_grid - ms_bin - ms_sort - ms_sweep:.2f}")
    print(f"  {nfast} spheres with a half skin of their own (skin_steps {sim.skin_steps:g}); "
          f"every sphere at half the skin: pair list {ms_uniform:.2f} ms, "
          f"{nbr0.shape[0] / n:.2f} pairs")


if __name__ == "__main__":
    main()
