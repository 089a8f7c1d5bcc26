"""``calibrate export OUTDIR [--csv FILE] [--stage STAGE]``: the results store as CSV.

One row per stored run: stage, row, replicate, key, seed, status (ok/failed), reason, the
design values (units as typed in the study), the responses (empty for a failed run), the
lab-test parameters in SI (``si_<name>``), attempts, wall seconds, start and end times
(Unix s), worker and software version.  ``--csv -`` writes to stdout.
"""
from __future__ import annotations

import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export", help="write a study's results store to CSV",
        description="Read the HDF5 results store in a study's output folder and write one CSV "
                    "row per run.")
    p.add_argument("outdir", metavar="OUTDIR", help="the study's output folder")
    p.add_argument("--csv", metavar="FILE", help="output file (default OUTDIR/runs.csv; - for stdout)")
    p.add_argument("--stage", help="only this stage")
    p.set_defaults(func=run)


def run(args) -> int:
    from calibrate.errors import UserError
    from calibrate.store import ResultStore

    store = ResultStore(args.outdir, mode="r")
    stages = store.stages()
    if args.stage is not None and args.stage not in stages:
        raise UserError(f"folder {args.outdir}: no stage {args.stage!r} in the store; stages: "
                        + (", ".join(stages) or "none"))
    target = args.csv or str(Path(args.outdir) / "runs.csv")
    n = store.export_csv(target, args.stage)
    if target != "-":
        print(f"wrote {n} runs to {target}", file=sys.stderr)
    return 0
