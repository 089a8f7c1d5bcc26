#!/usr/bin/env python3
"""Cold-compile cost of the engine's kernels: what a first run pays on an empty cache.

Two figures, each in a fresh process with its own empty kernel and Numba caches:

* ``cold``: the first ``run_steps(1)`` of a small simulation (spheres, a plane wall, the
  contact laws of ``--laws``) compiles every kernel a step needs;
* ``one more combination``: then the same for another combination of contact laws
  (``--then``) in a new process on that cache, so that only that combination's step kernels
  compile (what a test suite or a study pays for each further combination).

For each, the functions that took the longest to compile, exclusive of the functions they
compiled in turn (Numba's ``numba:compile`` events), are printed.  ``--tree DIR`` compiles
the ``dem`` package of another source tree (a checkout of another commit) with this script,
so that two trees can be compared side by side in one run::

    .venv/bin/python benchmarks/bench_compile.py
    git worktree add /tmp/before HEAD~1
    .venv/bin/python benchmarks/bench_compile.py --tree /tmp/before --tree .
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

_CHILD = r"""
import collections, json, sys, time
from numba.core import event
excl, stack = collections.Counter(), []

class Timer(event.Listener):
    def on_start(self, e):
        stack.append([e.data["dispatcher"].py_func.__qualname__, time.perf_counter(), 0.0])

    def on_end(self, e):
        name, t0, inner = stack.pop()
        dt = time.perf_counter() - t0
        excl[name] += dt - inner
        if stack:
            stack[-1][2] += dt

event.register("numba:compile", Timer())
import dem
tangential, rolling = sys.argv[1].split(",")
sim = dem.Simulation(gravity=(0, 0, -9.81),
                     contact_model=dem.ContactModel(tangential=tangential, rolling=rolling))
m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
sim.set_interaction(m, m, restitution=0.5, friction=0.3, rolling_friction=0.1,
                    rolling_lever=0.35e-3)     # read by constant_torque_fixed only
sim.add_spheres(m, positions=dem.factory.random_in_cylinder(50, 1e-3, (0, 0), 0.01, 0.0, 0.02,
                                                             seed=1), radii=1e-3)
sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
sim.set_time_step(0.2)
t = time.perf_counter()
sim.run_steps(1)
print(json.dumps({"seconds": time.perf_counter() - t, "dem": dem.__file__,
                  "top": excl.most_common(int(sys.argv[2]))}))
"""


def _run(tree: Path, cache: Path, laws: str, top: int) -> dict:
    env = dict(os.environ, XDG_CACHE_HOME=str(cache), PYTHONPATH=str(tree))
    for key in ("NUMBA_CACHE_DIR", "SEEDCAL_KERNEL_DIR"):
        env.pop(key, None)
    p = subprocess.run([sys.executable, "-c", _CHILD, laws, str(top)], env=env, cwd=tree,
                       capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"bench_compile: the run in {tree} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", type=Path,
                    help="source tree whose dem/ to compile (repeat to compare; default: this one)")
    ap.add_argument("--laws", default="history,constant_torque",
                    help="tangential,rolling laws of the cold run (default: %(default)s)")
    ap.add_argument("--then", default="history,epsd",
                    help="tangential,rolling laws of the further combination (default: %(default)s)")
    ap.add_argument("--top", type=int, default=6, help="functions listed per run")
    a = ap.parse_args(argv)
    if a.laws == a.then:
        ap.error("--laws and --then must name two different combinations")
    for tree in a.tree or [REPO]:
        tree = tree.resolve()
        if not (tree / "dem" / "__init__.py").is_file():
            ap.error(f"--tree {tree}: no dem/__init__.py there")
        with tempfile.TemporaryDirectory() as cache:
            cold = _run(tree, Path(cache), a.laws, a.top)
            more = _run(tree, Path(cache), a.then, a.top)
        print(f"# {tree} (dem from {cold['dem']})")
        for what, laws, r in (("cold", a.laws, cold), ("one more combination", a.then, more)):
            print(f"{what:22s} {laws:26s} {r['seconds']:7.1f} s   longest to compile: "
                  + ", ".join(f"{n} {s:.1f}" for n, s in r["top"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
