"""``calibrate run STUDY.yaml``: the whole calibration, from design to verified report.

Runs (or resumes: completed runs are never repeated) every enabled stage of the study,
locally in worker processes or on a Dask cluster, writes the results store and the report
into the study's output folder, and prints the time per stage at the end.
"""
from __future__ import annotations

import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="run a study: designs, DEM runs, surrogates, NSGA-II, verification, report",
        description="Run every stage of a study file, resuming from the results store if it "
                    "was interrupted, and write report.html / report.md in its output folder.")
    p.add_argument("study", metavar="STUDY.yaml", help="the study file")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="local worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://host:8786)")
    p.add_argument("--progress", choices=("bar", "quiet", "json"), default="bar",
                   help="live bar on stderr (default), quiet, or JSON lines on stdout")
    p.add_argument("--fresh", action="store_true",
                   help="move the stored runs aside and start the study again (the runs "
                        "discarded by the --fresh before are deleted)")
    p.add_argument("-o", "--out", "--output", dest="out", metavar="DIR",
                   help="write the results store, report and summary to DIR instead of the "
                        "study's output folder")
    p.add_argument("--stage", metavar="STAGE",
                   help="run only the runs of this design stage (screening, steepest_ascent, "
                        "response_surface, ...) into the store and stop: for a cluster job "
                        "or a check; the report is left as it is")
    p.set_defaults(func=run)


def run(args) -> int:
    import dataclasses
    from pathlib import Path

    from calibrate.errors import UserError
    from calibrate.pipeline import format_timings, run_study
    from calibrate.study import load_study
    from calibrate.summary import verdict

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be >= 1")
    study = load_study(args.study)
    if args.out:
        out_dir = Path(args.out)
        if out_dir.exists() and not out_dir.is_dir():
            raise UserError(f"--out {args.out}: exists and is not a folder")
        study = dataclasses.replace(study, output=out_dir)
    if args.stage is not None:
        if args.fresh:
            raise UserError("--stage and --fresh: start the study again without --stage first")
        from calibrate.runner import run_one_stage

        return run_one_stage(study, args.stage, workers=args.workers, scheduler=args.scheduler,
                             progress=args.progress)
    out = run_study(study, workers=args.workers, scheduler=args.scheduler,
                    progress=args.progress, fresh=args.fresh)
    stream = sys.stderr if args.progress == "json" else sys.stdout
    if out.optimization is not None:
        ch = out.optimization.chosen
        print("chosen (" + out.optimization.rule + "): " + ", ".join(
            f"{k} = {float(ch[k]):.4g}" for k in out.rsm_factors), file=stream)
    for v in out.verification or []:
        for resp, row in v.table.iterrows():
            print(f"verification {resp}: DEM {row['mean']:.4g} +/- {row['sd']:.3g} (n {int(row['n'])}) "
                  f"vs lab {row['lab_mean']:.4g}; {row['rel_error_pct']:.2f} % off "
                  f"(tolerance {row['tolerance_pct']:g} %), p = {row['p']:.3g}, TOST p = "
                  f"{row['tost_p']:.3g} -> {row['verdict']}", file=stream)
    from calibrate.summary import final_reachability
    reach = final_reachability(out)
    for w in list(out.warnings) + (list(reach.warnings) if reach is not None else []):
        print(f"warning: {w}", file=stream)
    failed = sum(len(f) for f in out.failures.values())
    if failed:
        print(f"{failed} run(s) failed and were left out (listed in the report)", file=stream)
    ok, sentence = verdict(study, out)
    print(sentence, file=stream)
    print(f"report: {out.report[0]}", file=stream)
    print(f"summary: {out.summary[0]}; calibrated parameters: {out.summary[1]}", file=stream)
    print(format_timings(out), file=stream)
    return 0
