#!/usr/bin/env python3
"""Pour-and-settle benchmark: our engine against LIGGGHTS on the identical problem, same run.

The reference problem is benchmarks/liggghts/ (README.md there): monodisperse 1 mm spheres
poured into a 50 mm cylinder, Hertz normal, tangential history, CDT-like rolling friction,
dt = 1e-5 s, 20,000 steps from rest, N = 5,000 and 20,000.  Both codes start from the same
positions (``gen_pack.py`` writes them as CSV and as a LIGGGHTS data file; see
``liggghts_ref.make_pack``).  Our physics set-up is ``pour_problem.build``; the LIGGGHTS half
is ``liggghts_ref.run_liggghts`` (in.pour verbatim).

What it measures, per (N, thread count), each rep alternating ours / LIGGGHTS (median of
``--reps``):

* ours: a fresh simulation from the start pack, ``run_steps(steps//2)`` then
  ``run_steps(steps - steps//2)``, each timed with ``time.perf_counter``.  Throughput =
  N * steps / (both halves) sphere-steps/s; settled-half throughput = N * (second half
  steps) / second-half time.  Compilation is NOT in the timed region: a separate 200-sphere
  simulation is run for one step first ("first call (compile or cache load)").
* LIGGGHTS (where the ``liggghts`` binary is installed; ``mpirun -np P`` for P > 1):
  throughput = N * steps / 'Loop time'; settled half from the thermo CPU column.
* end state of both: coordination number (particle-particle contacts per particle, walls
  excluded: ``sim.coordination_number()`` against ``compute contact/atom``) and bed height
  (``liggghts_ref.bed_height`` on the final positions of each code); they must agree within
  5 % or the comparison is not of the same physics ('MISMATCH').
* N = ``--big`` (100,000), ours only, the same regime at more spheres: the pack is
  generated (``gen_pack.py --Rcyl``) and simulated in a cylinder of radius
  1.2 mm + 23.8 mm * sqrt(N_big / 5,000) (107.6 mm for 100,000; gen_pack keeps lattice
  points 1.2 mm inside the wall; the scaling is always from the reference N = 5,000,
  whatever ``--n`` is), so the lattice spacing, the number of layers, the start column
  height and the bed depth match the N = 5,000 pack in the 25 mm cylinder.  It runs
  ``--big-steps`` steps (default 10,000: the collapse and part of the settling), per thread
  count, and is compared per sphere-step with N = 5,000 in the 25 mm cylinder run for the
  same number of steps on the same thread count: the cost per sphere-step must stay within
  25 % (linear cost).  Both end states (CN; bed height, each with its own cylinder radius)
  are printed with it so that one can see that the regimes match.
* the cold-compile cost: a subprocess with fresh ``SEEDCAL_KERNEL_DIR`` and
  ``NUMBA_CACHE_DIR`` builds a tiny simulation and times its first ``run_steps(1)``
  (compiles everything), then a second subprocess times the same call loading that cache.

Output: a header (machine, numba threading layer), a table with one row per case, the
end-state comparison, ``ratio N=... threads=... R=...`` lines and, as the very last line,
``ratio R`` with R = our throughput / LIGGGHTS throughput at N = 20,000 on 1 core.  Without
LIGGGHTS (or with ``--no-liggghts``) that last line compares against the README's published
LIGGGHTS figure and says so.

Command lines (from the repository root)::

    # full benchmark (quiet machine; on 2 cores with LIGGGHTS: about 2 min of LIGGGHTS,
    # 1.5 min of ours, 1 min compile timing, plus N = 100,000 (10,000 colliding steps at 1
    # and 2 threads: several minutes, from the smoke throughput roughly 5-10 min))
    .venv/bin/python benchmarks/bench_pour.py --json results/bench_pour.json
    # more repetitions
    .venv/bin/python benchmarks/bench_pour.py --reps 3
    # quick smoke run (about a minute)
    .venv/bin/python benchmarks/bench_pour.py --n 2000 --steps 2000 --threads 1 --big 0 --no-compile-timing
    # ours only, compared to the README's published LIGGGHTS figures
    .venv/bin/python benchmarks/bench_pour.py --no-liggghts
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
for _p in (str(REPO), str(HERE)):
    if _p not in sys.path:
        sys.path.insert(0, _p)

import numpy as np  # noqa: E402

import liggghts_ref as lr  # noqa: E402
import pour_problem as pp  # noqa: E402

# rolling-friction names: --rolling value -> (our engine's name, LIGGGHTS' rf variable)
ROLLING = {"cdt": ("cdt", "cdt"), "off": ("none", "off"), "none": ("none", "off"),
           "epsd": ("epsd", "epsd"), "epsd2": ("epsd", "epsd2")}

# benchmarks/liggghts/README.md: what LIGGGHTS reached on a 2-core machine of this kind
# (mono, cdt, 20,000 steps, median of 3): (N, procs) -> (throughput, settled-half throughput)
PUBLISHED = {(5000, 1): (7.27e6, None), (5000, 2): (13.48e6, None),
             (20000, 1): (6.58e6, 5.03e6), (20000, 2): (12.60e6, 9.71e6)}
PUBLISHED_STEPS = 20000
PUBLISHED_END = "CN about 4.2-4.4, bed top about 21 mm (mono 5,000)"

TOL_END = 0.05      # end-state agreement
TOL_LINEAR = 0.25   # N = 100,000 cost per sphere-step against N = 5,000
REF_N = 5000        # the linear-cost reference: N = 5,000 in the 25 mm cylinder
WARM_N = 200


# ----------------------------------------------------------------------------- helpers
def _ints(s: str) -> list[int]:
    return [int(float(x)) for x in s.split(",") if x.strip()]


def _median(xs):
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(statistics.median(xs)) if xs else float("nan")


def _rel(a, b):
    if a == b:
        return 0.0       # includes 0 == 0 (no contacts yet in a very short run)
    return (a - b) / b if b else float("inf")


def machine_info() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = dict(nproc=os.cpu_count(), cpu=model or platform.processor(),
                python=platform.python_version(), host=platform.node())
    try:
        info["loadavg"] = os.getloadavg()
    except OSError:
        info["loadavg"] = None
    try:
        import numba
        info["numba"] = numba.__version__
        info["numba_num_threads"] = numba.config.NUMBA_NUM_THREADS
    except ImportError:
        pass
    if lr.have_liggghts():
        try:
            v = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "liggghts"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            v = ""
        info["liggghts"] = f"{shutil.which(lr.LIGGGHTS_EXE)}" + (f" (Debian package {v})" if v else "")
    return info


# ----------------------------------------------------------------------------- compile cost
_COMPILE_SNIPPET = r"""
import json, sys, time
t0 = time.perf_counter()
sys.path[:0] = [{repo!r}, {here!r}]
import numpy as np
import pour_problem as pp
t1 = time.perf_counter()
P, R = pp.load_pack({csv!r})
sim = pp.build(P[:{n}], R[:{n}], rolling={rolling!r}, threads=1)
t2 = time.perf_counter()
sim.run_steps(1)
t3 = time.perf_counter()
sim.coordination_number(); sim.kinetic_energy()
t4 = time.perf_counter()
print("COMPILE_JSON " + json.dumps(dict(import_s=t1 - t0, build_s=t2 - t1, first_call_s=t3 - t2,
                                        state_s=t4 - t3)))
"""


def compile_timing(csv: Path, rolling: str) -> dict:
    """First run_steps(1) of a tiny simulation in a new process with empty kernel and Numba
    caches (cold compile), then again in a second process reusing those caches."""
    tmp = Path(tempfile.mkdtemp(prefix="bench_pour_cache_"))
    env = dict(os.environ, SEEDCAL_KERNEL_DIR=str(tmp / "kernels"), NUMBA_CACHE_DIR=str(tmp / "numba"))
    code = _COMPILE_SNIPPET.format(repo=str(REPO), here=str(HERE), csv=str(csv), n=WARM_N,
                                   rolling=rolling)
    out = {}
    try:
        for key in ("cold", "cached"):
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                               text=True, cwd=str(REPO))
            wall = time.perf_counter() - t0
            line = next((l for l in r.stdout.splitlines() if l.startswith("COMPILE_JSON ")), None)
            if r.returncode != 0 or line is None:
                out[key] = dict(error=(r.stderr or r.stdout).strip()[-500:])
                continue
            d = json.loads(line.split(" ", 1)[1])
            d["process_s"] = wall
            out[key] = d
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


# ----------------------------------------------------------------------------- our engine
def warm_up(positions, radii, rolling: str, threads: int) -> float:
    """Compile (or load from the cache) everything a timed run uses, on a small separate
    simulation, so that the timed simulation starts from the pack untouched.  Returns the
    seconds of its first run_steps(1)."""
    import numba
    numba.set_num_threads(threads)
    sim = pp.build(positions[:WARM_N], radii[:WARM_N], rolling=rolling, threads=threads)
    t0 = time.perf_counter()
    sim.run_steps(1)
    first = time.perf_counter() - t0
    sim.run_steps(2)
    sim.coordination_number()
    sim.kinetic_energy()
    return first


WALL_CLEARANCE = 1.2e-3   # gen_pack: lattice points stay r_max + 0.2 mm inside the wall


def big_radius(n_big: int) -> float:
    """Cylinder radius [m] of the large-N case: the usable radius (inside gen_pack's 1.2 mm
    wall clearance) scaled by sqrt(n_big / REF_N), so that the same lattice gives the same
    number of layers, column height and bed depth as the N = REF_N pack in 25 mm."""
    return WALL_CLEARANCE + (pp.CYL_RADIUS - WALL_CLEARANCE) * float(np.sqrt(n_big / REF_N))


def run_ours(positions, radii, steps: int, threads: int, rolling: str,
             cyl_radius: float = pp.CYL_RADIUS) -> dict:
    import numba
    numba.set_num_threads(threads)
    n = len(positions)
    sim = pp.build(positions, radii, rolling=rolling, threads=threads, cyl_radius=cyl_radius)
    adv = sim.contact_model.kernels().advance   # to detect a compilation inside the timing
    nsig = len(adv.signatures)
    h1 = steps // 2
    h2 = steps - h1
    gc.collect()
    gc_was = gc.isenabled()
    gc.disable()
    try:
        t0 = time.perf_counter()
        sim.run_steps(h1)
        t1 = time.perf_counter()
        sim.run_steps(h2)
        t2 = time.perf_counter()
    finally:
        if gc_was:
            gc.enable()
    loop = t2 - t0
    pos = sim.positions
    d = dict(code="ours", n=n, threads=threads, steps=steps, loop_s=loop,
             first_half_s=t1 - t0, second_half_s=t2 - t1,
             throughput=n * steps / loop,
             settled_half_throughput=(n * h2 / (t2 - t1)) if h2 > 0 and t2 > t1 else float("nan"),
             cn=sim.coordination_number(),
             bed_height=lr.bed_height(pos, sim.radii, r_container=cyl_radius),
             cyl_radius=float(cyl_radius),
             ztop=float(pos[:, 2].max()) if n else float("nan"),
             rebuilds=int(sim.stats.rebuilds), ke=float(sim.kinetic_energy()),
             n_wall_contacts=int(sim.n_wall_contacts))
    if len(adv.signatures) != nsig:
        d["warning"] = "the step kernel compiled inside the timed region"
    del sim
    gc.collect()
    return d


def run_lig(data: Path, steps: int, procs: int, rf: str, n: int, rep: int) -> dict:
    tag = f"bench_pour_{data.stem}_{rf}_np{procs}_s{steps}_r{rep}"
    try:
        r = lr.run_liggghts(data, nsteps=steps, procs=procs, rf=rf, tag=tag, keep_positions=False)
    except Exception as e:  # noqa: BLE001 - report and go on with the other cases
        return dict(code="LIGGGHTS", n=n, threads=procs, steps=steps, error=str(e).strip()[:500])
    keep = {k: v for k, v in r.items() if isinstance(v, (int, float, str)) or v is None}
    keep.update(code="LIGGGHTS", threads=procs, rebuilds=r.get("nbuilds", -1))
    return keep


# ----------------------------------------------------------------------------- aggregation
_NUM_KEYS = ("loop_s", "throughput", "settled_half_throughput", "cn", "bed_height", "rebuilds",
             "first_half_s", "second_half_s", "ztop", "ke")


def aggregate(runs: list[dict]) -> dict | None:
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return dict(runs[0], reps=len(runs)) if runs else None
    agg = dict(ok[-1])  # end state: last rep (1-thread runs of both codes are repeatable)
    for k in ("loop_s", "throughput", "settled_half_throughput", "first_half_s", "second_half_s"):
        if k in ok[0]:
            agg[k] = _median([r.get(k) for r in ok])
    agg["reps"] = len(ok)
    warn = sorted({r["warning"] for r in ok if r.get("warning")})
    if warn:
        agg["warning"] = "; ".join(warn)
    agg["throughput_reps"] = [r["throughput"] for r in ok]
    return agg


def fmt_row(code, n, threads, d) -> str:
    head = f"{code:<9} {n:>7d} {threads:>3d}"
    if d is None:
        return head + "  not run"
    if d.get("not_installed"):
        return head + "  not installed"
    if "error" in d:
        return head + f"  FAILED: {d['error'].splitlines()[-1][:80] if d['error'] else ''}"
    sh = d.get("settled_half_throughput", float("nan"))
    return (head + f" {d['loop_s']:>9.2f} {d['throughput']:>12.3e} {sh:>12.3e}"
            f" {d.get('cn', float('nan')):>6.3f} {1e3 * d.get('bed_height', float('nan')):>8.2f}"
            f" {int(d.get('rebuilds', -1)):>8d}" + (f"  steps={d['steps']}" if d.get("note_steps") else "")
            + (f" R={1e3 * d['cyl_radius']:.1f}mm" if d.get("note_steps") and "cyl_radius" in d else ""))


# ----------------------------------------------------------------------------- main
def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="5000,20000", help="particle counts, comma separated")
    ap.add_argument("--threads", default="1,2", help="thread / process counts, comma separated")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--reps", type=int, default=1, help="repetitions (alternating codes; median)")
    ap.add_argument("--big", type=int, default=100000, help="large N for the linear-cost check (0: skip)")
    ap.add_argument("--big-steps", type=int, default=10000,
                    help="steps of the large-N runs (and of their N=5000 reference)")
    ap.add_argument("--rolling", default="cdt", choices=sorted(ROLLING))
    ap.add_argument("--no-liggghts", action="store_true", help="do not run LIGGGHTS")
    ap.add_argument("--no-compile-timing", action="store_true", help="skip the cold-compile subprocesses")
    ap.add_argument("--json", metavar="OUT", help="write all figures to this JSON file")
    return ap


class _Packs:
    """Start packs by (N, cylinder radius), generated once: (data file, CSV, positions, radii)."""

    def __init__(self):
        self.packs = {}

    def __call__(self, n, rcyl=pp.CYL_RADIUS):
        key = (n, round(rcyl * 1e6))
        if key not in self.packs:
            data, csv = lr.make_pack(n, "mono", rcyl=rcyl)
            self.packs[key] = (data, csv) + pp.load_pack(csv)
        return self.packs[key]


def _print_header(a, info, lig_status):
    print("# bench_pour: pour-and-settle in a 50 mm cylinder (benchmarks/liggghts), "
          f"rolling={a.rolling}, dt=1e-5 s, {a.steps} steps, reps={a.reps}", flush=True)
    print(f"# machine: {info['nproc']} cores, {info['cpu']}, host {info['host']}, load average "
          f"{' '.join(f'{x:.2f}' for x in info['loadavg']) if info['loadavg'] else '?'}")
    print(f"# python {info['python']}, numba {info.get('numba')} (NUMBA_NUM_THREADS="
          f"{info.get('numba_num_threads')}); LIGGGHTS: {info.get('liggghts', 'not installed')} -> {lig_status}",
          flush=True)


def _compile_cost(csv0, ours_rf):
    """The cold-compile cost, in fresh processes (before anything compiles here), printed."""
    comp = compile_timing(csv0, ours_rf)
    for key, label in (("cold", "empty caches (compiles)"), ("cached", "cache load, new process")):
        d = comp.get(key, {})
        if "error" in d:
            print(f"# first call, {label}: FAILED {d['error'][-200:]}")
        else:
            print(f"# first run_steps(1), {label}: {d['first_call_s']:.2f} s "
                  f"(import {d['import_s']:.2f} s, process {d['process_s']:.2f} s)")
    return comp


def _progress(d):
    if d.get("warning"):
        print(f"  !! {d['code']} N={d['n']} threads={d['threads']}: {d['warning']}", flush=True)
    if "error" in d:
        print(f"  .. {d['code']} N={d['n']} threads={d['threads']}: FAILED", flush=True)
    else:
        print(f"  .. {d['code']} N={d['n']} threads={d['threads']} steps={d['steps']}: "
              f"{d['loop_s']:.2f} s, {d['throughput']:.3e} sphere-steps/s", flush=True)


def _measure(a, ns, ths, pack, ours_rf, lig_rf, use_lig):
    """(N, threads) -> (ours, LIGGGHTS) medians, each rep alternating the codes."""
    results = {}
    for n in ns:
        data, csv, P, R = pack(n)
        for t in ths:
            ours_runs, lig_runs = [], []
            for rep in range(a.reps):
                order = ("ours", "lig") if rep % 2 == 0 else ("lig", "ours")
                for code in order:
                    if code == "ours":
                        d = run_ours(P, R, a.steps, t, ours_rf)
                        ours_runs.append(d)
                        _progress(d)
                    elif use_lig:
                        d = run_lig(data, a.steps, t, lig_rf, n, rep)
                        lig_runs.append(d)
                        _progress(d)
            o = aggregate(ours_runs)
            g = aggregate(lig_runs) if use_lig else dict(code="LIGGGHTS", n=n, threads=t, not_installed=True)
            results[(n, t)] = (o, g)
    return results


def _measure_big(a, ths, pack, ours_rf, r_big, results):
    """threads -> (N = --big run, its N = REF_N reference of the same steps)."""
    big = {}
    _, _, PB, RB = pack(a.big, r_big)
    for t in ths:
        d = run_ours(PB, RB, a.big_steps, t, ours_rf, cyl_radius=r_big)
        _progress(d)
        if a.big_steps == a.steps and (REF_N, t) in results:
            ref = results[(REF_N, t)][0]
        else:
            _, _, P5, R5 = pack(REF_N)
            ref = run_ours(P5, R5, a.big_steps, t, ours_rf)
            _progress(ref)
        big[t] = (d, ref)
    return big


def _published(a, n, t):
    """The README's LIGGGHTS figure of (N, threads), where this run's settings match it."""
    return PUBLISHED.get((n, t)) if (a.steps == PUBLISHED_STEPS and a.rolling == "cdt") else None


def _print_table(a, results, big, use_lig):
    print()
    print(f"{'code':<9} {'N':>7} {'thr':>3} {'loop s':>9} {'sph-steps/s':>12} {'settled/s':>12}"
          f" {'CN':>6} {'bed mm':>8} {'rebuilds':>8}")
    for (n, t), (o, g) in results.items():
        print(fmt_row("ours", n, t, o))
        print(fmt_row("LIGGGHTS", n, t, g))
        pub = _published(a, n, t)
        if not use_lig and pub:
            sh = f"{pub[1]:>12.3e}" if pub[1] else f"{'-':>12}"
            print(f"{'(README)':<9} {n:>7d} {t:>3d} {n * a.steps / pub[0]:>9.2f} {pub[0]:>12.3e} {sh}"
                  f"  published LIGGGHTS figure, not measured here")
    for t, (d, ref) in big.items():
        d["note_steps"] = True
        print(fmt_row("ours", d["n"], t, d))
        if ref is not results.get((REF_N, t), (None,))[0]:
            ref["note_steps"] = True
            print(fmt_row("ours", ref["n"], t, ref))
    print("(settled/s: second half of the run; bed mm: liggghts_ref.bed_height; rebuilds: "
          "neighbour-list builds, LIGGGHTS 'Neighbor list builds')")
    for (n, t), (o, g) in results.items():
        if g and "settled_s0" in g and g["settled_s0"] != a.steps // 2:
            print(f"(LIGGGHTS N={n} threads={t}: settled half measured over steps {g['settled_s0']}-"
                  f"{g['settled_s1']}, the thermo rows of in.pour being every 2000 steps)")


def _print_end_states(results) -> dict:
    """Both codes' end states compared; (N, threads) -> within the tolerance."""
    print()
    print(f"end state (tolerance {TOL_END:.0%}):")
    end_ok = {}
    for (n, t), (o, g) in results.items():
        if g is None or g.get("not_installed") or "error" in g or "error" in o:
            extra = f"; README: {PUBLISHED_END}" if n == 5000 else ""
            print(f"  N={n} threads={t}: ours CN {o.get('cn', float('nan')):.3f}, bed "
                  f"{1e3 * o.get('bed_height', float('nan')):.2f} mm; LIGGGHTS not measured{extra}")
            continue
        dcn = _rel(o["cn"], g["cn"])
        dbh = _rel(o["bed_height"], g["bed_height"])
        ok = abs(dcn) <= TOL_END and abs(dbh) <= TOL_END
        end_ok[(n, t)] = ok
        print(f"  N={n} threads={t}: CN ours {o['cn']:.3f} LIGGGHTS {g['cn']:.3f} ({dcn:+.1%}); "
              f"bed height ours {1e3 * o['bed_height']:.2f} mm LIGGGHTS {1e3 * g['bed_height']:.2f} mm "
              f"({dbh:+.1%}) -> {'OK' if ok else f'MISMATCH (>{TOL_END:.0%})'}")
    return end_ok


def _print_linear_cost(a, big, r_big, results):
    print()
    print(f"linear cost (N={a.big} in a {1e3 * r_big:.1f} mm cylinder = 1.2 mm + 23.8 mm * sqrt({a.big}/{REF_N}), "
          f"against N={REF_N} in 25 mm, {a.big_steps} steps each, tolerance "
          f"{TOL_LINEAR:.0%} in cost per sphere-step):")
    for t, (d, ref) in big.items():
        c = ref["throughput"] / d["throughput"]  # cost ratio big / 5000
        ok = c <= 1 + TOL_LINEAR
        line = (f"  threads={t}: N={a.big} {d['throughput']:.3e} sphere-steps/s, N={REF_N} "
                f"{ref['throughput']:.3e}; cost per sphere-step x{c:.2f} -> "
                f"{'OK (linear)' if ok else f'NOT LINEAR (>{TOL_LINEAR:.0%})'}")
        main5 = results.get((REF_N, t), (None,))[0]
        if main5 is not None and main5 is not ref:
            line += f"; against the {a.steps}-step N={REF_N} figure x{main5['throughput'] / d['throughput']:.2f}"
        print(line)
        print(f"    same regime? N={a.big} (R {1e3 * r_big:.1f} mm): CN {d['cn']:.3f}, bed "
              f"{1e3 * d['bed_height']:.2f} mm; N={REF_N} (R 25.0 mm): CN {ref['cn']:.3f}, bed "
              f"{1e3 * ref['bed_height']:.2f} mm (CN {_rel(d['cn'], ref['cn']):+.1%}, bed "
              f"{_rel(d['bed_height'], ref['bed_height']):+.1%})")


def _print_load_and_warnings(results, big):
    warned = [d for o, _ in results.values() for d in [o] if d.get("warning")] + \
        [d for pair in big.values() for d in pair if d.get("warning")]
    try:
        la = os.getloadavg()
    except OSError:
        la = None
    print()
    if la:
        print(f"# load average at the end: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} (a figure well above "
              f"the threads used means the timings shared the cores)")
    for d in warned:
        print(f"# WARNING: ours N={d['n']} threads={d['threads']}: {d['warning']}; rerun")


def _print_ratios(a, results, use_lig) -> dict:
    """Our throughput over LIGGGHTS' (measured, else the README's); (N, threads) -> (R, kind)."""
    print()
    ratios = {}
    for (n, t), (o, g) in results.items():
        if use_lig and g is not None and "error" not in g and "error" not in o:
            R = o["throughput"] / g["throughput"]
            Rs = o["settled_half_throughput"] / g["settled_half_throughput"]
            ratios[(n, t)] = (R, "measured")
            print(f"ratio N={n} threads={t} R={R:.2f} (ours {o['throughput']:.3e} / LIGGGHTS "
                  f"{g['throughput']:.3e}; settled half R={Rs:.2f})")
        else:
            pub = _published(a, n, t)
            if pub and "error" not in o:
                R = o["throughput"] / pub[0]
                ratios[(n, t)] = (R, "published")
                s = (f"; settled half R={o['settled_half_throughput'] / pub[1]:.2f}" if pub[1] else "")
                print(f"ratio N={n} threads={t} R={R:.2f} (ours {o['throughput']:.3e} / README's "
                      f"published LIGGGHTS {pub[0]:.3e}{s}; not measured here)")
            else:
                print(f"ratio N={n} threads={t} R=n/a (LIGGGHTS {'failed' if use_lig else 'not measured'}"
                      f", no published figure for this case)")
    return ratios


def _write_json(path, a, info, layer, first_call, comp, lig_status, results, big, end_ok, ratios):
    def clean(d):
        if d is None:
            return None
        return {k: v for k, v in d.items() if isinstance(v, (int, float, str, list, bool)) or v is None}
    out = dict(args=vars(a), machine=info, threading_layer=layer, first_call_s=first_call,
               compile=comp, liggghts=lig_status,
               cases=[dict(n=n, threads=t, ours=clean(o), liggghts=clean(g),
                           end_state_ok=end_ok.get((n, t)),
                           ratio=ratios.get((n, t), (None, None))[0],
                           ratio_kind=ratios.get((n, t), (None, None))[1])
                      for (n, t), (o, g) in results.items()],
               big=[dict(threads=t, big=clean(d), ref=clean(ref)) for t, (d, ref) in big.items()])
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(out, indent=1, default=float))


def _print_last_ratio(ratios):
    """The last line: N = 20,000 on 1 core (else the largest N on the fewest threads, labelled)."""
    key = (20000, 1)
    label = ""
    if key not in ratios:
        cand = sorted((k for k in ratios), key=lambda k: (k[1], -k[0]))
        if cand:
            key = cand[0]
            label = f"N={key[0]}, threads={key[1]}; N=20000 on 1 thread not in this run"
    if key in ratios:
        R, kind = ratios[key]
        if kind == "published":
            label = "against the README's published LIGGGHTS figure, not measured here" + \
                (f"; {label}" if label else "")
        print(f"ratio {R:.2f}" + (f" ({label})" if label else ""))
    else:
        print("ratio nan (no LIGGGHTS figure, measured or published, for the cases run)")


def main(argv=None) -> int:
    ap = _parser()
    a = ap.parse_args(argv)

    import numba
    ns, ths = _ints(a.n), _ints(a.threads)
    if not ns or not ths or a.steps < 2 or a.reps < 1:
        ap.error("need at least one N, one thread count, steps >= 2 and reps >= 1")
    maxth = numba.config.NUMBA_NUM_THREADS
    if max(ths) > maxth:
        ap.error(f"--threads {max(ths)} exceeds NUMBA_NUM_THREADS = {maxth}")
    ours_rf, lig_rf = ROLLING[a.rolling]
    use_lig = (not a.no_liggghts) and lr.have_liggghts()
    lig_status = "measured here" if use_lig else ("disabled (--no-liggghts)" if a.no_liggghts
                                                  else "not installed (apt-get install -y liggghts)")
    info = machine_info()
    _print_header(a, info, lig_status)

    pack = _Packs()
    _, csv0, P0, R0 = pack(ns[0])
    comp = None if a.no_compile_timing else _compile_cost(csv0, ours_rf)

    # warm-up in this process, outside every timed region
    first_call = warm_up(P0, R0, ours_rf, ths[0])
    for t in ths[1:]:
        warm_up(P0, R0, ours_rf, t)
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = "?"
    print(f"# first call in this process (compile or cache load): {first_call:.2f} s; "
          f"numba threading layer: {layer}", flush=True)
    if info["loadavg"] and info["loadavg"][0] > 0.5:
        print(f"# WARNING: load average {info['loadavg'][0]:.2f} at start: other processes are "
              "running; timings (above all multi-threaded ones) are not reliable", flush=True)

    results = _measure(a, ns, ths, pack, ours_rf, lig_rf, use_lig)
    r_big = big_radius(a.big) if a.big > 0 else None
    big = _measure_big(a, ths, pack, ours_rf, r_big, results) if a.big > 0 else {}

    _print_table(a, results, big, use_lig)
    end_ok = _print_end_states(results)
    if big:
        _print_linear_cost(a, big, r_big, results)
    _print_load_and_warnings(results, big)
    ratios = _print_ratios(a, results, use_lig)
    if a.json:
        _write_json(a.json, a, info, layer, first_call, comp, lig_status, results, big, end_ok, ratios)
    _print_last_ratio(ratios)
    return 0

if __name__ == "__main__":
    sys.exit(main())
