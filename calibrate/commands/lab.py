"""``calibrate lab RAW.yaml``: raw lab data -> material inputs and calibration targets.

Prints a table of every derived quantity with its uncertainty, writes the ``material:`` and
``targets:`` sections a study file takes (format: :mod:`calibrate.lab`) and the plots a user
opens to check the reductions (volume histogram, fitted ellipses, angle fits).
"""
from __future__ import annotations

from pathlib import Path


def register(subparsers):
    p = subparsers.add_parser(
        "lab", help="reduce raw lab measurements to DEM inputs and calibration targets",
        description="Reduce the raw lab data named in RAW.yaml (axes, density, drop, tilt, "
                    "compression, pile photos) to material inputs and targets with uncertainty.")
    p.add_argument("raw", type=Path, help="the raw-data file (YAML naming the CSV files and photos)")
    p.add_argument("-o", "--out", "--output", dest="output", type=Path, default=None,
                   help="YAML to write (default: <raw stem>_derived.yaml next to RAW)")
    p.add_argument("--plots", type=Path, default=None,
                   help="folder for the plots (default: <raw stem>_plots next to RAW)")
    p.add_argument("--no-plots", action="store_true", help="write no plots")
    p.set_defaults(func=run)


def run(args) -> int:
    import yaml

    from calibrate.lab import format_table, run_lab

    raw = Path(args.raw)
    out = args.output or raw.with_name(f"{raw.stem}_derived.yaml")
    plots = None if args.no_plots else (args.plots or raw.with_name(f"{raw.stem}_plots"))
    result = run_lab(raw, plots_dir=plots)
    print(format_table(result.rows))
    for note in result.notes:
        print(f"note: {note}")
    doc = {"material": result.material, "targets": result.targets}
    header = (f"# Derived by `calibrate lab` from {raw.name}; units are in the key names.\n"
              "# mean/sd/n: sample mean, sample sd (ddof 1), count; ci95: Student-t 95 % interval of the mean.\n")
    out.write_text(header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100))
    print(f"\nwrote {out}")
    if result.plots:
        print(f"plots: {len(result.plots)} in {plots}")
    return 0
