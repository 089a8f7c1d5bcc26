"""``calibrate report OUTDIR``: rebuild report.html / report.md from a study's saved report
content (no run, no refit)."""
from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="rebuild a study's HTML and Markdown report",
                              description="Rebuild OUTDIR/report.html and report.md from "
                                          "OUTDIR/report/ (written by calibrate run).")
    p.add_argument("outdir", metavar="OUTDIR", help="the study's output folder")
    p.set_defaults(func=run)


def run(args) -> int:
    from calibrate.report import build_report

    h, m = build_report(args.outdir)
    print(f"wrote {h} and {m}")
    return 0
