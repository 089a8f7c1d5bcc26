#!/usr/bin/env python3
"""Where a step of Study B's full-scale seed box goes, kernel by kernel.

The seed box (preset ``full``, seed ``--seed``) is run through its fill and ``--flow`` seconds
past the pull (as ``bench_list_build.py`` does).  On the state reached, each kernel of a step
is called on its own (copies of the state, so that nothing of the run is changed; the pair
loop from the state's own contact history each time), in ``--reps`` rounds; each round also
runs the flow on for a block of whole steps (``--steps`` in all), which gives the time a
whole step takes and how often the lists are rebuilt.  Every figure is the median over the
rounds, the kernels alternating within a round:

* ``pair_forces``: the pair sweep and the contact laws; and the same call with every radius
  halved, where no pair touches and no entry touched before: the sweep alone;
* ``particle_update``: the per-sphere pass (the pair loads summed, the wall contacts); and
  the same with an empty wall list: the pass without its wall contacts;
* ``body_update``: the clumps (the seeds) summed and moved;
* one list rebuild (pair list, history carry, wall list, work split), and its share of a
  step at the run's own rebuild interval.

The rest of a whole step (the walls' motion, the wall loads' sum, the rebuild test) is the
difference.  Command line::

    .venv/bin/python benchmarks/bench_step_phases.py --threads 2
    .venv/bin/python benchmarks/bench_step_phases.py --threads 1 --flow 1.5
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numba  # noqa: E402
import numpy as np  # noqa: E402

from bench_list_build import seed_box_state  # noqa: E402
from dem.kernels import neighbours  # noqa: E402
from dem.kernels.contact_loops import BLOCK_SHIFT, MAX_WALL_CONTACTS  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--flow", type=float, default=0.6, help="simulated seconds after the pull")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=2000,
                    help="whole steps timed, in one block a round")
    ap.add_argument("--reps", type=int, default=60)
    a = ap.parse_args(argv)
    if a.threads < 1 or a.flow < 0 or a.reps < 1 or a.steps < 1:
        ap.error("--threads, --steps and --reps must be >= 1, --flow >= 0 (s)")
    numba.set_num_threads(a.threads)
    t0 = time.perf_counter()
    sim = seed_box_state(a.threads, a.flow, a.seed)
    setup = time.perf_counter() - t0
    sim.run_steps(50)                       # the step's kernels loaded, the lists in use
    kern = sim._prepare()

    n, nt = sim.n_particles, a.threads
    S = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(sim).items()}
    dt, skin, grav = sim.time_step, sim.skin, np.asarray(sim.gravity, float)
    start, nbr, hist0 = S["_start"], S["_nbr"], S["_hist"]
    hist = hist0.copy()
    hroll = np.zeros((0, 3))
    whroll = np.zeros((0, S["_whist"].shape[1], 3))
    nw = S["_wstate"].shape[0]
    ftbuf = np.zeros((nt, n, 8))
    dirty = np.zeros((nt, (n >> BLOCK_SHIFT) + 1), np.uint8)
    wfb, wtb = np.zeros((nt, nw, 3)), np.zeros((nt, nw, 3))
    counts, maxdisp = np.zeros((nt, 2), np.int64), np.zeros(nt)
    cand = np.zeros((nt, 4 * MAX_WALL_CONTACTS, 3), np.int64)
    cand_f = np.zeros((nt, 4 * MAX_WALL_CONTACTS, 7))
    m = nbr.shape[0]
    cidx, crow, cgeo = np.empty(m, np.int32), np.empty(m, np.int32), np.empty((m, 4))
    touched = np.ones(m, np.uint8)
    # the sweep alone keeps a touched byte of its own, all zero: with the run's bytes every
    # touching entry would count as a contact that ended in each call with halved radii, and
    # clearing their histories (a mispredicted branch each) would be timed as the sweep
    untouched = np.zeros(m, np.uint8)
    chunks = kern.work_chunks(S["_pos"], S["_rad"], start, nbr, S["_wstart"], nt)
    bS, bK, bD, bM, bflag = kern.body_soa(S["_bpos"], S["_bvel"], S["_bang"], S["_bquat"],
                                          S["_bmass"], S["_binert"], S["_bforce"],
                                          S["_btorque"], S["_broll"], nt)
    bchunks = kern.body_chunks(S["_brange"], chunks)
    bmaxdisp = np.zeros(max(S["_bpos"].shape[0], 1))
    no_walls = np.zeros_like(S["_wstart"])
    half_radii = 0.5 * S["_rad"]

    def pair(rad, touched=touched):
        hist[:] = hist0                 # the history as the run left it, every call
        t = time.perf_counter()
        kern.pair_forces(S["_pos"], S["_vel"], S["_omg"], rad, S["_mass"], S["_mat"], start,
                         nbr, hist, hroll, chunks, S["_table"], dt, ftbuf, counts, cidx, crow,
                         cgeo, S["_roff"], dirty, touched)
        return time.perf_counter() - t

    def per_sphere(wstart):
        pair(S["_rad"])                 # the pair loads and their blocks as a step leaves them
        t = time.perf_counter()
        kern.particle_update(0, S["_pos"], S["_vel"], S["_omg"], S["_rad"], S["_mass"],
                             S["_inertia"], S["_mat"], S["_force"], S["_torque"], S["_rollm"],
                             ftbuf, grav, dt, wstart, S["_welem"], S["_etype"], S["_eparam"],
                             S["_ewall"], S["_wstate"], S["_wmat"], S["_table"], S["_wslot"],
                             S["_wnslot"], S["_whist"], whroll, wfb, wtb, chunks, counts,
                             S["_pos_build"], maxdisp, cand, cand_f, S["_body"], S["_roff"],
                             dirty)
        return time.perf_counter() - t

    def bodies():
        kern.body_update(bchunks, 0, dt, grav, S["_brange"], bS, bK, bD, bM, bflag, S["_rel"],
                         S["_roff"], S["_pos"], S["_vel"], S["_omg"], S["_force"],
                         S["_torque"], S["_rollm"], S["_pos_build"], bmaxdisp)

    half = np.full(n, 0.5 * skin)

    def rebuild():
        if sim.skin_steps > 0:
            neighbours.set_half_skins(S["_vel"], skin, sim.skin_steps * dt, half)
        s2, n2 = neighbours.build_pair_list_skins(S["_pos"], S["_rad"], half, skin,
                                                  float(S["_rad"].max()), S["_body"])
        neighbours.carry_history(start, nbr, hist0, s2, n2, np.zeros((n2.shape[0], 3)))
        ws, _ = neighbours.build_wall_list_skins(S["_pos"], S["_rad"], half, S["_etype"],
                                                 S["_eparam"], S["_ewall"], S["_wstate"])
        neighbours.work_chunks(S["_pos"], S["_rad"], s2, n2, ws, nt)

    calls = {"pair_forces": lambda: pair(S["_rad"]),
             "  of it the sweep (radii halved)": lambda: pair(half_radii, untouched),
             "particle_update": lambda: per_sphere(S["_wstart"]),
             "  without its wall contacts": lambda: per_sphere(no_walls),
             "body_update": bodies,
             "list rebuild": rebuild}
    for f in calls.values():
        f()
    pair(S["_rad"])                     # the touching count of the run's own radii
    contacts, wall_entries = int(counts[:, 0].sum()), int(S["_wstart"][-1])
    # The host's speed drifts within minutes, so each round times a block of whole steps
    # (the run going on from the state copied above) beside one call of each kernel, and
    # every figure is a median over the rounds
    times = {k: [] for k in calls}
    block = max(a.steps // a.reps, 1)
    whole, r0 = [], sim.stats.rebuilds
    for r in range(a.reps):
        t = time.perf_counter()
        sim.run_steps(block)
        whole.append((time.perf_counter() - t) / block)
        for k, f in (calls.items() if r % 2 == 0 else reversed(calls.items())):
            t = time.perf_counter()
            own = f()                   # pair(), per_sphere() time themselves, not their set-up
            times[k].append(own if own is not None else time.perf_counter() - t)
    ms = {k: float(np.median(v)) * 1e3 for k, v in times.items()}
    ms_step = float(np.median(whole)) * 1e3
    every = block * a.reps / max(sim.stats.rebuilds - r0, 1)
    print(f"# seed box full, seed {a.seed}, {sim.time:.2f} s simulated ({a.flow:g} s after the "
          f"pull, {setup:.0f} s to get there): {n} spheres, {m} list entries, {contacts} "
          f"touching, {wall_entries} wall-list entries; {a.threads} thread(s)")
    print(f"whole step {ms_step:.3f} ms (median of {a.reps} blocks of {block} steps; a list "
          f"rebuild every {every:.1f} steps)")
    shares = {"pair_forces": ms["pair_forces"], "particle_update": ms["particle_update"],
              "body_update": ms["body_update"], "list rebuild": ms["list rebuild"] / every}
    for k, v in ms.items():
        per_step = shares.get(k)
        tail = (f"  {per_step:.3f} ms a step, {per_step / ms_step:5.1%}"
                if per_step is not None else "")
        print(f"{k:34s} {v:7.3f} ms{tail}")
    rest = ms_step - sum(shares.values())
    print(f"{'the rest of the step':34s}          {rest:.3f} ms a step, {rest / ms_step:5.1%}")


if __name__ == "__main__":
    main()
