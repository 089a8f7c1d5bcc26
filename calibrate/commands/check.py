"""``calibrate check STUDY.yaml``: validate a study file without running anything.

Every problem is reported as one line naming the file, the line, the key path and what is
allowed (exit status 2); a valid study prints a short summary of what it will do: the lab
test, parameters, stages and the number of DEM runs that are known before running.
"""
from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="validate a study file and summarise it (runs nothing)",
        description="Load a study file, check every key, unit, range and data file, build "
                    "the lab test from its settings, and print what the study will do.")
    p.add_argument("study", metavar="STUDY.yaml", help="the study file")
    p.add_argument("--json", action="store_true",
                   help="print the validated study (SI units) as one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from calibrate.study import load_study, summarize

    study = load_study(args.study)
    if args.json:
        print(json.dumps(study.to_dict(), indent=1, allow_nan=False))
    else:
        print("\n".join(summarize(study)))
        print(f"{args.study}: OK")
    return 0
