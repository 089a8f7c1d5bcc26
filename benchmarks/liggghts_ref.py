#!/usr/bin/env python3
"""LIGGGHTS half of the pour-and-settle benchmark (inputs in benchmarks/liggghts/).

Importable by ``benchmarks/bench_pour.py`` (which times our engine and LIGGGHTS in the same
run, alternating) and usable as a small CLI::

    python benchmarks/liggghts_ref.py --n 5000 --procs 1 --steps 20000 [--rf cdt] [--dist mono]

Functions
---------
make_pack(n, dist, workdir, rcyl=0.025) -> (data_path, csv_path)   start state (same for both codes)
have_liggghts()                      -> bool
run_liggghts(data_path, nsteps, procs, rf, workdir, ...) -> dict  one timed run + parsed figures
parse_log(text)                      -> dict                    the figures from a LIGGGHTS log
read_dump(path)                      -> (ids, positions, radii, velocities)
bed_height(positions, radii, ...)    -> float                    shared bed-height definition
volume_quantile_height(positions, radii, q) -> float             alternative, even simpler

What the two coordination-number computes of in.pour count (LIGGGHTS-PUBLIC 3.8.0 source,
src/compute_contact_atom.cpp and src/compute_contact_atom_gran.cpp; checked in the Debian
3.8.0 source tarball):

* ``contact/atom`` (-> ``CN_contact_atom``, the value we report as ``cn``): per particle, the
  number of OTHER PARTICLES j with |x_i - x_j| <= r_i + r_j (skin 0 by default), from its own
  occasional neighbour list, evaluated at the final positions. WALL CONTACTS ARE NOT COUNTED
  (fix wall/gran contacts never enter it). The mean over all particles is what in.pour prints,
  so an engine should compare its mean number of particle-particle contacts per particle,
  excluding floor/cylinder contacts. (Each pair counts once for i and once for j, i.e.
  CN = 2 * n_pp_contacts / N.)
* ``contact/atom/gran`` (-> ``CN_contact_atom_gran``): same geometric test, but on the pair
  style's neighbour list, and additionally counts a pair if its granular contact flag is set.
  In 3.8.0 that flag is set whenever the pair touched during any force evaluation since the
  last neighbour-list build and is never cleared in between, so it can exceed contact/atom by
  pairs that touched recently and have since separated. Also particle-particle only.

Bed height: see :func:`bed_height` (median, over a square grid of columns inside the cylinder,
of the top surface height max(z + r) of each column). It ignores a few bouncing particles and,
unlike ztop = max z, does not follow single outliers. It is computed here from a post-run dump.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

BENCH_DIR = Path(os.environ.get("DEM_BENCH_DIR", Path(__file__).resolve().parent / "liggghts"))
DEFAULT_WORKDIR = Path(__file__).resolve().parent / "_work"
LIGGGHTS_EXE = os.environ.get("LIGGGHTS_EXE", "liggghts")
CYL_RADIUS = 0.025  # in.pour: zcylinder 0.025 0.0 0.0

POLY_ARGS = ["--dist", "normal", "--a", "2.7e-3", "--jit", "0.02e-3"]

__all__ = ["make_pack", "have_liggghts", "have_mpirun", "run_liggghts", "parse_log",
           "read_dump", "bed_height", "volume_quantile_height", "format_result",
           "BENCH_DIR", "DEFAULT_WORKDIR"]


# ----------------------------------------------------------------------------- start state
def _rcyl_tag(rcyl: float) -> str:
    """File-name tag of a cylinder radius: '' for the README's 25 mm, else e.g. '_R112mm'
    (whole millimetres) or '_R111p803mm' (micrometre resolution, 'p' for the decimal point,
    so no two radii that gen_pack treats differently share a file)."""
    um = int(round(float(rcyl) * 1e6))
    if um == int(round(CYL_RADIUS * 1e6)):
        return ""
    mm, frac = divmod(um, 1000)
    return f"_R{mm}mm" if frac == 0 else f"_R{mm}p{frac:03d}".rstrip("0") + "mm"


def make_pack(n: int, dist: str = "mono", workdir: str | os.PathLike | None = None,
              force: bool = False, rcyl: float = CYL_RADIUS) -> tuple[Path, Path]:
    """Write (or reuse) the deterministic start pack of the README into ``workdir``.

    mono: ``gen_pack.py --n N`` (spacing 2.2 mm); poly: ``--dist normal --a 2.7e-3
    --jit 0.02e-3``.  ``rcyl`` [m] is gen_pack's ``--Rcyl`` (cylinder inner radius; same
    lattice spacing and wall clearance, so a wider cylinder holds more spheres per layer).
    Returns ``(data_path, csv_path)``: the LIGGGHTS data file (id type diameter density x y z)
    and the CSV (x, y, z, r in metres, row k = atom id k+1) with the same positions, named
    ``pack_<dist>_<n>.{data,csv}`` for the default 25 mm and ``pack_<dist>_<n>_R<mm>mm...``
    otherwise (see ``_rcyl_tag``; e.g. ``pack_mono_100000_R111p803mm.csv``).  Note that
    in.pour's cylinder is fixed at 25 mm, so only a default-radius pack suits LIGGGHTS.
    Existing files are reused unless ``force``.
    """
    if dist not in ("mono", "poly"):
        raise ValueError(f"dist must be 'mono' or 'poly', got {dist!r}")
    if not (float(rcyl) > 0):
        raise ValueError(f"rcyl must be > 0, got {rcyl!r}")
    wd = Path(workdir) if workdir is not None else DEFAULT_WORKDIR
    wd.mkdir(parents=True, exist_ok=True)
    tag = _rcyl_tag(rcyl)
    name = f"pack_{dist}_{int(n)}{tag}"
    stem = wd / name
    data, csv = wd / (name + ".data"), wd / (name + ".csv")
    if force or not (data.exists() and csv.exists()):
        cmd = [sys.executable, str(BENCH_DIR / "gen_pack.py"), "--n", str(int(n)), "--out", str(stem)]
        if tag:
            cmd += ["--Rcyl", repr(float(rcyl))]
        if dist == "poly":
            cmd += POLY_ARGS
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return data, csv


# ----------------------------------------------------------------------------- availability
def have_liggghts() -> bool:
    """True if the ``liggghts`` executable (Debian package ``liggghts``) is on PATH."""
    return shutil.which(LIGGGHTS_EXE) is not None


def have_mpirun() -> bool:
    return shutil.which("mpirun") is not None


# ----------------------------------------------------------------------------- input / log
def _write_input(workdir: Path, dump_file: Path | None, tag: str = "run") -> Path:
    """Copy of in.pour with (optionally) a post-run ``write_dump`` appended.

    The timed part is byte-identical to benchmarks/liggghts/in.pour: the original text comes
    first, unchanged; only untimed commands follow it.
    """
    src = (BENCH_DIR / "in.pour").read_text()
    text = src
    if dump_file is not None:
        text = src.rstrip("\n") + "\n\n# ---- added by benchmarks/liggghts_ref.py (after the timed run) ----\n" \
            f"write_dump all custom {dump_file} id type x y z radius vx vy vz omegax omegay omegaz" \
            f" modify sort id format \"%d %d{' %.12g' * 10}\"\n"
    path = workdir / (f"in.pour.{tag}" if dump_file is not None else "in.pour")
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    assert path.read_text().startswith(src)
    return path


_LOOP_RE = re.compile(r"Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_PART_RE = re.compile(r"^(Pair|Neigh|Comm|Outpt|Modify|Other)\s+time \(%\) = ([\d.eE+-]+) \(([\d.eE+-]+)\)",
                      re.M)
_NB_RE = re.compile(r"Neighbor list builds = (\d+)")
_RES_RE = re.compile(r"^RESULT (.*)$", re.M)


def parse_log(text: str) -> dict:
    """Parse a LIGGGHTS log of in.pour.

    Uses the first 'Loop time' block with steps > 0 (the timed run): loop time, procs, steps,
    atoms, the timing breakdown, 'Neighbor list builds', the thermo rows (step -> cpu) of the
    timed run, and the RESULT line (ke, zmean, ztop, CN_contact_atom, CN_contact_atom_gran).
    """
    m = next((m for m in _LOOP_RE.finditer(text) if int(m.group(3)) > 0), None)
    if m is None:
        raise ValueError("no 'Loop time ... for S>0 steps' line in log")
    d: dict = dict(loop_s=float(m.group(1)), procs=int(m.group(2)), steps=int(m.group(3)),
                   n=int(m.group(4)))
    tail = text[m.end():]
    nxt = _LOOP_RE.search(tail)
    blk = tail[: nxt.start()] if nxt else tail
    d["parts"] = {k: float(t) for k, t, _ in _PART_RE.findall(blk)}
    d["parts_pct"] = {k: float(p) for k, _, p in _PART_RE.findall(blk)}
    nb = _NB_RE.search(blk)
    d["nbuilds"] = int(nb.group(1)) if nb else -1
    # thermo rows of the timed run: header line "Step Atoms KinEng rke ztop CPU"
    head = text.rfind("Step", 0, m.start())
    rows = {}
    if head >= 0:
        cols = text[head: text.index("\n", head)].split()
        icpu = [c.lower() for c in cols].index("cpu") if "cpu" in [c.lower() for c in cols] else len(cols) - 1
        for line in text[head: m.start()].splitlines()[1:]:
            f = line.split()
            if len(f) == len(cols) and f[0].isdigit():
                rows[int(f[0])] = (float(f[icpu]), [float(x) for x in f])
    d["thermo_cols"] = cols if head >= 0 else []
    d["thermo"] = {s: v[1] for s, v in sorted(rows.items())}
    d["cpu"] = {s: v[0] for s, v in sorted(rows.items())}
    r = _RES_RE.search(text)
    if r:
        for kv in r.group(1).split():
            k, _, v = kv.partition("=")
            try:
                d[k] = float(v)
            except ValueError:
                d[k] = v
    return d


def _settled_half(d: dict) -> tuple[float, int, int]:
    """N * (s1 - s0) / (cpu(s1) - cpu(s0)) with s0 = steps/2 (or the nearest thermo row at or
    below it) and s1 = last thermo row (= steps)."""
    cpu = d["cpu"]
    if not cpu:
        return float("nan"), -1, -1
    steps = sorted(cpu)
    s1 = steps[-1]
    below = [s for s in steps if s <= d["steps"] // 2]
    s0 = below[-1] if below else steps[0]
    dt = cpu[s1] - cpu[s0]
    if s1 <= s0 or dt <= 0:
        return float("nan"), s0, s1
    return d["n"] * (s1 - s0) / dt, s0, s1


# ----------------------------------------------------------------------------- dump / bed
def read_dump(path: str | os.PathLike):
    """Read a LAMMPS/LIGGGHTS custom dump (one snapshot). Returns (ids, pos[N,3], radii[N],
    vel[N,3] or None, omega[N,3] or None), sorted by atom id (row k = atom id k+1 = CSV row k)."""
    lines = Path(path).read_text().splitlines()
    i = next(k for k, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    cols = lines[i].split()[2:]
    a = np.loadtxt(lines[i + 1:], ndmin=2)
    a = a[np.argsort(a[:, cols.index("id")])]
    c = {name: a[:, k] for k, name in enumerate(cols)}
    ids = c["id"].astype(np.int64)
    pos = np.column_stack([c["x"], c["y"], c["z"]])
    rad = c["radius"]
    vel = np.column_stack([c["vx"], c["vy"], c["vz"]]) if "vx" in c else None
    om = np.column_stack([c["omegax"], c["omegay"], c["omegaz"]]) if "omegax" in c else None
    return ids, pos, rad, vel, om


def bed_height(positions, radii, cell: float | None = None, center=(0.0, 0.0),
               r_container: float | None = None, stat: str = "median") -> float:
    """Bed height [m] shared by both codes: the median top-surface height over a column grid.

    The cylinder cross-section is covered by a square grid of columns of side ``cell``
    (default 5 * mean radius, i.e. 2.5 diameters = 5 mm here); only columns lying entirely
    inside the container (corner distance from ``center`` <= ``r_container``; default
    r_container = max_i(hypot(x_i, y_i) + r_i), which is the cylinder radius for a bed that
    touches the wall) are used. A particle belongs to the column containing its centre. Each
    column's surface height is max(z_i + r_i) over its particles (0 for an empty column: bare
    floor). The result is the median (``stat='median'``) or mean (``stat='mean'``) over the
    columns. For 5000 mono spheres in the 50 mm cylinder that is ~58 columns of ~10 particles
    each; a few bouncing particles change at most a few column maxima and so not the median,
    and a single outlier does not move it the way ztop = max z does. On a flat settled bed it
    reads the top surface (~ ztop of the quiet bed); on a pile it reads the median height of the
    free surface over the floor area.
    """
    p = np.asarray(positions, dtype=float)
    r = np.broadcast_to(np.asarray(radii, dtype=float), (len(p),))
    if len(p) == 0:
        return 0.0
    cx, cy = center
    x, y = p[:, 0] - cx, p[:, 1] - cy
    if cell is None:
        cell = 5.0 * float(r.mean())
    if r_container is None:
        r_container = float(np.max(np.hypot(x, y) + r))
    m = int(np.ceil(r_container / cell))
    ix = np.floor(x / cell).astype(np.int64)
    iy = np.floor(y / cell).astype(np.int64)
    top = p[:, 2] + r
    # columns [i*cell, (i+1)*cell) x [j*cell, (j+1)*cell), i, j in [-m, m)
    n = 2 * m
    grid = np.zeros((n, n))
    ok = (ix >= -m) & (ix < m) & (iy >= -m) & (iy < m)
    np.maximum.at(grid, (ix[ok] + m, iy[ok] + m), top[ok])
    lo = (np.arange(n) - m) * cell
    hi = lo + cell
    fx = np.maximum(np.abs(lo), np.abs(hi))  # farthest corner coordinate of each column
    inside = (fx[:, None] ** 2 + fx[None, :] ** 2) <= r_container ** 2 * (1 + 1e-12)
    vals = grid[inside]
    if vals.size == 0:
        return float(np.median(top))
    return float(np.median(vals) if stat == "median" else np.mean(vals))


def volume_quantile_height(positions, radii, q: float = 0.95) -> float:
    """Height below which a fraction ``q`` of the particle volume lies (each sphere's volume
    placed at its centre height). A simple, outlier-robust alternative to :func:`bed_height`;
    it is NOT the bed top: on a uniform flat bed of height H (centres spread over [r, H - r])
    it reads about r + q*(H - 2r), i.e. ~1.6 mm below H for H = 21 mm, r = 1 mm, q = 0.95."""
    p = np.asarray(positions, dtype=float)
    r = np.broadcast_to(np.asarray(radii, dtype=float), (len(p),))
    o = np.argsort(p[:, 2])
    w = np.cumsum(r[o] ** 3)
    k = int(np.searchsorted(w, q * w[-1]))
    return float(p[o[min(k, len(o) - 1)], 2])


# ----------------------------------------------------------------------------- run
def run_liggghts(data_path, nsteps: int = 20000, procs: int = 1, rf: str = "cdt",
                 workdir: str | os.PathLike | None = None, tag: str | None = None,
                 dump: bool = True, bind: bool = True, timeout: float | None = None,
                 keep_positions: bool = True) -> dict:
    """Run in.pour once under LIGGGHTS on ``data_path`` and return the figures.

    Command: ``liggghts -in <workdir>/in.pour.<tag> -var data D -var nsteps S -var rf RF
    -var tag T -log L -screen none``; with procs > 1 prefixed by ``mpirun --allow-run-as-root
    -np P --bind-to core`` (if that fails at start-up it is retried without ``--bind-to core``
    and ``note`` says so). The input is in.pour verbatim plus, when ``dump``, a post-run
    ``write_dump`` (untimed).

    Returned dict (SI units):
      n, procs, steps, rf, loop_s (LIGGGHTS 'Loop time'), throughput = n*steps/loop_s
      [sphere-steps/s], settled_half_throughput = n*(s1-s0)/(cpu(s1)-cpu(s0)) with s0 = steps/2,
      s1 = steps from the thermo CPU column, nbuilds (neighbour-list builds in the timed run),
      parts (Pair/Neigh/Comm/Modify/Output/Other seconds), ke, zmean, ztop (= max z of the
      centres), cn (= CN_contact_atom: mean particle-particle contacts per particle, no
      walls), cn_gran (= CN_contact_atom_gran), bed_height (see bed_height(); from the dump),
      bed_h95 (volume_quantile_height 0.95), positions/radii/velocities/omega (sorted by id,
      row k = CSV row k) if dump and keep_positions, wall_s (Python-measured process time),
      log, dump, cmd, note.
    """
    if not have_liggghts():
        raise RuntimeError("liggghts not found: apt-get install -y liggghts")
    data_path = Path(data_path).resolve()
    wd = Path(workdir) if workdir is not None else DEFAULT_WORKDIR
    wd = wd.resolve()
    wd.mkdir(parents=True, exist_ok=True)
    tag = tag or f"{data_path.stem}_{rf}_np{procs}_s{nsteps}"
    log = wd / f"log.{tag}"
    dump_file = wd / f"dump.{tag}.final" if dump else None
    if dump_file is not None and dump_file.exists():
        dump_file.unlink()
    inp = _write_input(wd, dump_file, tag)
    base = [LIGGGHTS_EXE, "-in", str(inp), "-var", "data", str(data_path), "-var", "nsteps",
            str(int(nsteps)), "-var", "rf", rf, "-var", "tag", tag, "-log", str(log),
            "-screen", "none"]
    note = ""
    attempts = []
    if procs > 1:
        if not have_mpirun():
            raise RuntimeError("mpirun not found: apt-get install -y openmpi-bin")
        mp = ["mpirun", "--allow-run-as-root", "-np", str(int(procs))]
        attempts = [mp + ["--bind-to", "core"] + base] if bind else []
        attempts.append(mp + base)
    else:
        attempts = [base]
    res = None
    for k, cmd in enumerate(attempts):
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=wd, capture_output=True, text=True, timeout=timeout)
        wall = time.perf_counter() - t0
        if res.returncode == 0:
            break
        started = log.exists() and _LOOP_RE.search(log.read_text() or "") is not None
        if k + 1 < len(attempts) and not started:
            note = (f"'--bind-to core' failed (rc={res.returncode}: "
                    f"{(res.stderr or res.stdout).strip().splitlines()[-1:]}); ran without binding")
            continue
        raise RuntimeError(f"LIGGGHTS failed rc={res.returncode}: {' '.join(cmd)}\n"
                           f"{(res.stderr or '')[-2000:]}\n{(res.stdout or '')[-2000:]}")
    d = parse_log(log.read_text())
    d["throughput"] = d["n"] * d["steps"] / d["loop_s"]
    d["settled_half_throughput"], d["settled_s0"], d["settled_s1"] = _settled_half(d)
    d["cn"] = d.get("CN_contact_atom", float("nan"))
    d["cn_gran"] = d.get("CN_contact_atom_gran", float("nan"))
    d.update(rf=rf, wall_s=wall, log=str(log), cmd=" ".join(cmd), note=note,
             data=str(data_path), dump=str(dump_file) if dump_file else None)
    d["procs_requested"] = procs
    if dump_file is not None and dump_file.exists():
        ids, pos, rad, vel, om = read_dump(dump_file)
        d["bed_height"] = bed_height(pos, rad, r_container=CYL_RADIUS)
        d["bed_h95"] = volume_quantile_height(pos, rad, 0.95)
        if keep_positions:
            d.update(ids=ids, positions=pos, radii=rad, velocities=vel, omega=om)
    else:
        d["bed_height"] = d["bed_h95"] = float("nan")
    return d


def format_result(d: dict) -> str:
    """One line with the figures of a run_liggghts() result."""
    return (f"LIGGGHTS N={d['n']} rf={d['rf']} procs={d['procs']} steps={d['steps']} "
            f"loop={d['loop_s']:.2f}s throughput={d['throughput']:.3e} "
            f"settled_half({d['settled_s0']}-{d['settled_s1']})={d['settled_half_throughput']:.3e} "
            f"sphere-steps/s nbuilds={d['nbuilds']} CN={d['cn']:.3f} CN_gran={d['cn_gran']:.3f} "
            f"ztop={1e3 * d.get('ztop', float('nan')):.2f}mm bed_height={1e3 * d['bed_height']:.2f}mm "
            f"bed_h95={1e3 * d['bed_h95']:.2f}mm zmean={1e3 * d.get('zmean', float('nan')):.3f}mm "
            f"ke={d.get('ke', float('nan')):.3e}J wall={d['wall_s']:.2f}s"
            + (f" NOTE: {d['note']}" if d.get("note") else ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--dist", choices=["mono", "poly"], default="mono")
    ap.add_argument("--procs", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--rf", default="cdt", help="rolling friction: cdt | epsd2 | epsd | off")
    ap.add_argument("--workdir", default=str(DEFAULT_WORKDIR))
    ap.add_argument("--no-dump", action="store_true", help="skip the post-run write_dump")
    ap.add_argument("--no-bind", action="store_true", help="mpirun without --bind-to core")
    ap.add_argument("--json", action="store_true", help="also print the scalar figures as JSON")
    a = ap.parse_args(argv)
    if not have_liggghts():
        print("liggghts not found (apt-get install -y liggghts)", file=sys.stderr)
        return 2
    data, _ = make_pack(a.n, a.dist, a.workdir)
    d = run_liggghts(data, nsteps=a.steps, procs=a.procs, rf=a.rf, workdir=a.workdir,
                     dump=not a.no_dump, bind=not a.no_bind, keep_positions=False)
    print(format_result(d), flush=True)
    if a.json:
        keep = {k: v for k, v in d.items() if isinstance(v, (int, float, str)) or v is None}
        keep["parts"] = d["parts"]
        print(json.dumps(keep))
    return 0


if __name__ == "__main__":
    sys.exit(main())
